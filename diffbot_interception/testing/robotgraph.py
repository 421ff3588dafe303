"""Helpers of the robot-workflow graph tests: a quiet domain, the stand-in driver process
(standin.py), the diffbot CLI as a subprocess, and what a bag holds (read by mcap_ros2,
an independent decoder)."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages

from diffbot_interception.core.paths.timed import path_error
from diffbot_interception.testing.graph import run_diffbot
from diffbot_interception.testing.rosgraph import Listener, claim, graph_env

HERE = Path(__file__).resolve().parent


def busy(lis) -> bool:
    """Whether anything but the listener itself is on the listener's domain."""
    return any(name not in ('/rosout', '/parameter_events')
               for name, _ in lis.node.get_topic_names_and_types())


#: the README's excitation (step 1 of "On your robot"), the arguments after ``bringup``: run
#: once per test session by test/graph/conftest.py's ``excitation`` (test_identify_graph.py
#: fits it; test_readme_commands.py takes it as that README line's run)
README_EXCITE = ('--no-plant', '--excite', '--v-max', '0.5', '--w-max', '1.5', '--duration', '20',
                 '--out', 'runs/excite')
#: step 2, ``diffbot identify`` of that excitation's bag (the arguments after ``diffbot``):
#: run once per session on it (test/graph/conftest.py ``identification``)
README_IDENTIFY = ('identify', 'runs/excite/bag', '--out', 'robot.yaml', '--cmd-timeout', '0.5')


def quiet_domain() -> int:
    """A ROS domain on which nothing publishes: the stand-in's /odom must be the only one
    (a graph left running by someone else on the same domain would be recorded).  The
    domain is claimed (testing.domains), so no test process of ours shares it; the probe
    guards against graphs that are not ours, once per process (the tests before have
    stopped every process they started: the leaks plugin fails them otherwise)."""
    if _QUIET:
        return _QUIET[0]
    for _ in range(20):
        domain = claim()[0]
        lis = Listener(domain)
        try:
            lis.spin_for(1.0, until=lambda: busy(lis))  # noqa: B023 (called within this iteration)
            if not busy(lis):
                _QUIET.append(domain)
                return domain
        finally:
            lis.close()
    pytest.fail('20 claimed ROS domains all have publishers on them')


_QUIET: list[int] = []


def start_standin(run_dir, domain, *args):
    """(Popen, log file) of standin.py in ``domain``, its output to run_dir/standin.log."""
    log = open(run_dir / 'standin.log', 'w')
    proc = subprocess.Popen([sys.executable, str(HERE / 'standin.py'), *args],
                            env=graph_env(domain), stdout=log, stderr=subprocess.STDOUT)
    return proc, log


def stop(proc, log):
    """SIGINT the stand-in (killed after 10 s) and close its log."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    log.close()


def diffbot(*args):
    """(CompletedProcess, wall time [s]) of ``diffbot ARGS...`` as a subprocess."""
    start = time.perf_counter()
    proc = run_diffbot(*args, timeout=120)
    return proc, time.perf_counter() - start


def decoded(bag, topic):
    """[(log time [ns], message)] of one topic, decoded by mcap_ros2."""
    return [(m.log_time_ns, m.ros_msg) for m in read_ros2_messages(str(bag / 'bag_0.mcap'))
            if m.channel.topic == topic]


def poses(bag, topic) -> np.ndarray:
    """(n, 3) of (header stamp [s], x [m], y [m]) of a nav_msgs/Odometry topic."""
    return np.array([(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec,
                      m.pose.pose.position.x, m.pose.pose.position.y)
                     for _, m in decoded(bag, topic)]).reshape(-1, 3)


def path_error_after(bag, settle: float) -> np.ndarray:
    """Distance [m] of each /odom position from ``settle`` [s] after the first /reference on
    to the last one, to the path the /reference positions trace (core.path.path_error)."""
    ref, odom = poses(bag, '/reference'), poses(bag, '/odom')
    sel = (odom[:, 0] >= ref[0, 0] + settle) & (odom[:, 0] <= ref[-1, 0])
    assert np.count_nonzero(sel) > 100, (len(ref), len(odom))
    return path_error(ref[:, 1:], odom[sel, 1:])
