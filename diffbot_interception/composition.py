"""bringup's composed mode: the whole graph (and the recorder) as one supervised process.

:class:`ComposedProcess` is the :class:`.supervisor.NodeProcess` of
``python -m diffbot_interception.nodes.composed``: the same params file and ROS
arguments as each process of ``--processes`` gets, one log (``logs/composed.log``), and
an exit message that names the node that failed inside it.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from diffbot_interception.supervisor import NodeProcess

MODULE = 'diffbot_interception.nodes.composed'
NAME = 'composed'


@dataclass
class ComposedProcess(NodeProcess):
    """The composed graph process; ``members`` are the node names it runs."""

    members: list = field(default_factory=list)

    @property
    def records(self) -> bool:
        return '--record' in self.args

    def exit_message(self, code: int) -> str:
        """Name the failed node (from the runner's last line), not just the process."""
        from diffbot_interception.nodes.composed import END_MARK  # only on failure: rclpy stays out of bringup
        why = ''
        try:
            lines = self.log_path.read_text(errors='replace').splitlines()
            why = next((ln[len(END_MARK):] for ln in reversed(lines)
                        if ln.startswith(END_MARK)), '')
        except OSError:
            pass
        head = why or (f'the composed process ({", ".join(self.members)}) exited with code '
                       f'{code}')
        return f'{head} (exit {code}); its last log lines ({self.log_path}):\n{self.tail()}'


def composed_process(names, record: Path | None, sim_time: bool, params: Path, run_dir: Path,
                     extra=(), topics=None) -> ComposedProcess:
    """The process that runs ``names`` (and the recorder into ``record``) on one executor.

    ``extra``: further ROS arguments (remaps, namespace), as every process gets them;
    ``topics``: the topics the recorder records (a namespaced or remapped graph's own), all
    it discovers when None.
    """
    args = ['--nodes', ','.join(names)]
    args += ['--record', str(record)] if record is not None else []
    args += ['--topics', ','.join(topics)] if record is not None and topics else []
    args += ['--sim-time'] if sim_time else []
    members = (['recorder'] if record is not None else []) + list(names)
    return ComposedProcess(NAME, MODULE, list(extra), params, run_dir, False, args=args,
                           members=members)
