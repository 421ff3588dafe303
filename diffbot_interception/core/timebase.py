"""The one time base of the simulator, the nodes and the reports: integer nanoseconds.

Every time the graph exchanges is a whole number of nanoseconds (a ROS stamp), and the
offline simulator forms its sample times the same way, ``t_k = (k dt_c [ns]) 1e-9``, so
both see bit-identical times.  A scenario starts at t = 0: in lockstep that is sim time
0, in realtime the epoch time ``ros.start_time`` bringup sets a few seconds ahead (or,
for a node started alone, the moment it starts).

Reference: DESIGN.md section 4 ("Time and the two run modes").
"""
from __future__ import annotations

from dataclasses import dataclass

NS_PER_S = 1_000_000_000


def ns(seconds: float) -> int:
    """Seconds [s] to integer nanoseconds [ns], rounded to the nearest."""
    return int(round(seconds * 1e9))


def seconds(t_ns: int) -> float:
    """Integer nanoseconds [ns] to seconds [s], exactly as the simulator forms its times."""
    return t_ns * 1e-9


@dataclass(frozen=True)
class Timing:
    """The control and plant steps of a scenario, in nanoseconds.

    ``n_steps`` control periods of ``dtc_ns`` cover the duration (samples t_0..t_N);
    each period is ``n_sub`` plant steps of ``dtp_ns``.
    """

    n_steps: int
    n_sub: int
    dtc_ns: int
    dtp_ns: int

    @classmethod
    def of(cls, scenario) -> 'Timing':
        """The timing of ``cfg.scenario`` (dt_control a whole multiple of dt_plant)."""
        dtc, dtp = ns(scenario.dt_control), ns(scenario.dt_plant)
        return cls(int(round(ns(scenario.duration) / dtc)), dtc // dtp, dtc, dtp)

    @property
    def end_ns(self) -> int:
        """Scenario time of the last sample t_N [ns]."""
        return self.n_steps * self.dtc_ns

    def step_time(self, k: int) -> float:
        """Sample time t_k [s] of control step k."""
        return seconds(k * self.dtc_ns)


def scenario_start_ns(ros, now_ns: int | None = None) -> int:
    """Stamp [ns] of scenario t = 0 under ``cfg.ros``.

    lockstep: 0 (sim time); realtime: ``ros.start_time`` when set, else ``now_ns`` (the
    moment a node started alone, or the first stamp of a recording).
    """
    if ros.mode == 'lockstep':
        return 0
    if ros.start_time > 0.0:
        return ns(ros.start_time)
    if now_ns is None:
        raise ValueError('realtime without ros.start_time needs the time of scenario t = 0')
    return int(now_ns)
