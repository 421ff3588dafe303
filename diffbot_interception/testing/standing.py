"""A standing session for graph tests: bringup --no-plant --standing beside this test process.

:func:`standing_graph` starts what test_standing and test_driver_restart start alike: a
:class:`~diffbot_interception.testing.listener.Listener` in a domain of its own, the test's
stand-ins on its node (a driver, a planner, a localization), bringup in its own processes,
and the stand-in navigator (:class:`.navigator.Navigator`, which waits for ``follow_path``);
at the end it stops bringup with SIGINT and checks that it exited as a session ended by the
user does (130).
"""
from __future__ import annotations

import signal
from contextlib import contextmanager
from types import SimpleNamespace

from diffbot_interception.testing.domains import next_domain
from diffbot_interception.testing.navigator import Navigator
from diffbot_interception.testing.rosgraph import Listener, start_bringup

# per-axis clipping: with the curvature kept (the default), Kanayama slowed through the
# second plan's corner, the reference reached the end and held it at zero speed, and a law
# that cannot correct a lateral error at v_r = 0 left the robot short of the goal tolerance
# (the held-robot time scaling, scenario.lag_slow, would keep the reference beside the robot);
# these tests are about the navigation protocol, not the envelope
STANDING = ('--no-plant', '--standing', '--startup-delay', '1', '--controller', 'kanayama',
            '--strategy', 'reference', '--set', 'scenario.trajectory=path',
            'scenario.dt_control=0.02', 'limits.v_max=0.8', 'limits.w_max=2.5',
            'limits.a_max=2.0', 'limits.alpha_max=8.0', 'limits.saturation=per_axis')


def stop(proc, lis):
    """SIGINT to bringup (if still running), its (stdout, stderr); closes the listener."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    lis.close()
    return out, err


@contextmanager
def standing_graph(tmp_path, stand_ins, *settings, node_name='stand_in_navigator'):
    """bringup ``STANDING`` + ``settings`` (more ``--set`` values) with the test's stand-ins.

    ``stand_ins(node)`` makes them on the listener's node before bringup starts. Yields a
    namespace: ``lis``, ``stand_ins`` (what ``stand_ins`` returned), ``nav`` (the
    navigator), ``run`` (bringup's output directory); ``out`` and ``err`` (bringup's
    output) are filled in when the block ends.
    """
    domain = next_domain()
    lis = Listener(domain, node_name)
    graph = SimpleNamespace(lis=lis, run=tmp_path / 'run', out='', err='')
    graph.stand_ins = stand_ins(lis.node)
    proc = start_bringup(graph.run, *STANDING, *settings, domain=domain)
    try:
        graph.nav = Navigator(lis)
        yield graph
    finally:
        graph.out, graph.err = stop(proc, lis)
    assert proc.returncode == 130, graph.err + graph.out
