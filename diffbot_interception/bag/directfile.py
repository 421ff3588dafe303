"""The file under the bag writer: unbuffered, cut back to a whole record on a failed write.

:class:`DirectFile` hands every write to the OS before returning (so a SIGKILL loses
only what the MCAP writer has not written yet) and, when a write fails (full disk),
truncates the file to where that write started: the file then always ends at a whole
record. :func:`seal_bytes` is what ends such a file as a valid MCAP without a summary.
"""
import os

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.writer import MCAP0_MAGIC


def seal_bytes():
    """Return the end of an MCAP file without a summary: DataEnd, Footer and magic [50 bytes]."""
    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + MCAP0_MAGIC


class DirectFile:
    """Write-through binary file: each ``write`` reaches the OS before it returns.

    A write that fails is cut back (``ftruncate``) to where it started, so the file
    always ends at a whole record of the MCAP writer.
    """

    def __init__(self, path, fsync=False):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0
        self._fsync = fsync

    def write(self, data):
        view, start = memoryview(data), self._pos
        try:
            while view:
                written = os.write(self._fd, view)
                self._pos += written
                view = view[written:]
            if self._fsync and data:
                os.fsync(self._fd)
        except OSError:
            self.cut(start)
            raise
        return len(data)

    def cut(self, pos):
        """Drop everything from byte ``pos`` on (best effort: errors are ignored)."""
        try:
            os.ftruncate(self._fd, pos)
            os.lseek(self._fd, pos, os.SEEK_SET)
            self._pos = pos
        except OSError:
            pass

    def tell(self):
        return self._pos

    def flush(self):
        pass

    def close(self):
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1
