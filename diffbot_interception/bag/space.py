"""Disk space for a recording: a filesystem's free space, and a reserve kept beside a bag.

When the disk fills up, the bag still has to be ended (a footer) and described
(``metadata.yaml``, written by :func:`.repair.repair_bag`); on a full filesystem not
even that fits. A recorder therefore allocates :data:`RESERVE_BYTES` in the file
:data:`RESERVE_NAME` inside the bag directory when it starts and removes it when the
bag is ended (normally or by an error), which gives those last writes their room.
A reserve left behind by a killed recorder is removed by the repair.
"""
import os

RESERVE_NAME = '.recorder_reserve'
#: [bytes]: a footer (50 B) and a metadata.yaml of ~100 split files, twice (temporary copy).
RESERVE_BYTES = 64 * 1024


def free_bytes(path):
    """Return the space an unprivileged writer may still use on ``path``'s filesystem [bytes]."""
    stat = os.statvfs(path)
    return stat.f_bavail * stat.f_frsize


class SpaceReserve:
    """``size`` bytes allocated (``posix_fallocate``) in ``directory``/:data:`RESERVE_NAME`.

    Parameters
    ----------
    directory : str
        Existing directory on the filesystem to reserve space on.
    size : int
        Bytes to allocate [bytes].

    Raises
    ------
    OSError
        If the space cannot be allocated (e.g. the disk is full already).
    """

    def __init__(self, directory, size=RESERVE_BYTES):
        self.path = os.path.join(os.fspath(directory), RESERVE_NAME)
        fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        try:
            os.posix_fallocate(fd, 0, int(size))
        except OSError:
            os.close(fd)
            self.release()
            raise
        os.close(fd)

    def release(self):
        """Give the space back (remove the file); idempotent."""
        try:
            os.remove(self.path)
        except FileNotFoundError:
            pass


def remove_leftover_reserve(directory):
    """Remove a reserve a killed recorder left in ``directory``; True if there was one."""
    path = os.path.join(os.fspath(directory), RESERVE_NAME)
    if os.path.isfile(path):
        os.remove(path)
        return True
    return False
