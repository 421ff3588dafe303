"""The plant node's robot, stepped command by command: state, history, odometry and end.

:mod:`diffbot_interception.nodes.plant_node` hands :class:`PlantRun` each command with the
number of plant steps it holds for; this writes the command into the driver's history
(``hist``, the ring buffer of the last control steps that the delays read, :mod:`.driver`),
runs the driver's kernel :func:`.driver.drive_interval` over the interval and keeps the
state and the scenario time.  What the odometry reports is the true state, or with noise or
a hold (``sensing.*``) the sensed pose, refreshed every ``sensing.odom_every`` control steps
and held between.  The run ends at ``scenario.duration``, or earlier once the reference of
the latched plan holds a path's end and the robot is within ``path.goal_tolerance`` of it
(:func:`.trajectories.goal_reached`, as the offline simulator ends it).  In realtime the
command in force is :class:`CommandHold`'s: the latest finite one, until it is too old.
"""
import numpy as np

from diffbot_interception.core.driver import drive_interval, history_length, ideal_sensing, pack_driver, sensed_pose
from diffbot_interception.core.dynamics import pack_perturbation, pack_robot, wheel_speeds
from diffbot_interception.core.timebase import Timing, seconds
from diffbot_interception.core.trajectories import goal_reached, reference_end


class PlantRun:
    """One run of the plant of ``cfg`` (sections robot, plant, sensing, scenario, path,
    perturbation) whose scenario t = 0 is stamp ``t0_ns`` [ns].  The dynamic controller's
    packed vector ``dp`` (:func:`.dynamics.pack_dynamics`) is the node's, given with each
    interval: its ``dynamics.*`` can change at run time.

    Attributes
    ----------
    s : ndarray, shape (7,)
        The true state x [m], y [m], theta [rad], v [m/s], w [rad/s], phi_R, phi_L [rad].
    t_ns : int
        Scenario time of ``s`` [ns].
    goal : tuple or None
        (end of :func:`.trajectories.reference_end`, epoch [ns]) of the plan's path.
    """

    def __init__(self, cfg, t0_ns: int, dp):
        sc = cfg.scenario
        self.rp_nom = pack_robot(cfg.robot)
        self.rp_true = pack_robot(cfg.robot, cfg.plant.mass_scale, cfg.plant.inertia_scale)
        self.qp = pack_perturbation(cfg.perturbation)
        self.s = np.array([sc.x0, sc.y0, sc.theta0, 0.0, 0.0, 0.0, 0.0])
        self.timing = Timing.of(sc)
        self.dtc, self.dtp, self.end_ns = self.timing.dtc_ns, self.timing.dtp_ns, self.timing.end_ns
        self.t_ns, self.t0_ns = 0, t0_ns
        self.odom_every, self.tolerance = cfg.sensing.odom_every, cfg.path.goal_tolerance
        self.pp = pack_driver(cfg.plant, cfg.sensing, sc.dt_plant)
        self.hist = np.zeros((history_length(self.pp, self.timing.n_sub), 2))
        self.hist_k = -1  # last control step written into hist
        self.meas, self.meas_block = self.s[:5].copy(), -1  # odometry held between refreshes
        self.goal = None
        self._drive(0.0, 0.0, 0, 0, dp)  # load the compiled kernels now, not at t = 0
        sensed_pose(0.0, 0.0, 0.0, 0, self.pp)

    def _drive(self, v, w, t0, n_sub, dp):
        """The driver over n_sub plant steps from t0 [ns] (core.driver.drive_interval)."""
        return drive_interval(*self.s, v, w, self.hist, t0 // self.dtp, n_sub, self.timing.n_sub,
                              t0, self.dtp, self.rp_nom, self.rp_true, dp, self.qp, self.pp)

    def advance(self, v, w, n_sub, dp) -> tuple:
        """Advance n_sub plant steps under the command (v [m/s], w [rad/s]) and ``dp``.

        The command is written into the driver's history for every control step from the
        last one written to the current one (lockstep: exactly the current one).  Returns
        the wheels at the interval's start ((angles [rad]), (speeds [rad/s])) and the
        interval's (tau_R, tau_L [N m], dv [m/s], dw [rad/s]) (those of its first step).
        """
        t0 = self.t_ns
        wheels = ((float(self.s[5]), float(self.s[6])),
                  tuple(float(s) for s in wheel_speeds(self.s[3], self.s[4], self.rp_true)))
        k = t0 // self.dtc
        for kk in range(max(self.hist_k + 1, k - len(self.hist) + 1), k + 1):
            self.hist[kk % len(self.hist)] = v, w
        self.hist_k = max(self.hist_k, k)
        out = self._drive(v, w, t0, n_sub, dp)
        self.s[:] = out[:7]
        self.t_ns += n_sub * self.dtp
        return wheels, out[7:11]

    def steps_to(self, target_ns: int) -> int:
        """realtime: the plant steps from ``t_ns`` to ``target_ns`` [ns], none past the end."""
        return min((target_ns - self.t_ns) // self.dtp, (self.end_ns - self.t_ns) // self.dtp)

    @property
    def over(self) -> bool:
        """True once the scenario's duration is reached."""
        return self.t_ns >= self.end_ns

    def odometry(self, t_ns: int):
        """What /odom reports at t_ns: the true state, or noisy and held (core.driver)."""
        if ideal_sensing(self.pp):
            return self.s[:5]
        k = t_ns // self.dtc
        block = k // self.odom_every
        if block != self.meas_block:
            self.meas[:3] = sensed_pose(*self.s[:3], k, self.pp)
            self.meas[3:] = self.s[3:5]
            self.meas_block = block
        return self.meas

    def set_plan(self, tp, epoch_ns: int) -> None:
        """The reference's plan (trajectory ``tp``, its t = 0 at stamp ``epoch_ns``): a
        path's end becomes the goal; a curve, which never ends, has none."""
        end = reference_end(tp)
        self.goal = None if end is None else (end, epoch_ns)

    def at_goal(self) -> bool:
        """The reference holds a path's end and the robot is within path.goal_tolerance."""
        if self.goal is None:
            return False
        end, epoch = self.goal
        t = seconds(self.t_ns + self.t0_ns - epoch)
        return goal_reached(end, t, self.s[0], self.s[1], self.tolerance)


class CommandHold:
    """realtime: the command in force, the latest one taken until it is older than
    ``timeout`` [s] (``ros.cmd_vel_timeout``), then zero (the driver brakes)."""

    def __init__(self, timeout: float):
        self.timeout = timeout
        self.cmd = (0.0, 0.0, None)  # v, w, receive time [ns]

    def take(self, v: float, w: float, now_ns: int) -> None:
        self.cmd = (v, w, now_ns)

    def command(self, now_ns: int) -> tuple:
        """(v [m/s], w [rad/s], timed out): zero before the first command and after a
        timeout, which is True only for a command that came and grew too old."""
        v, w, recv = self.cmd
        if recv is None or seconds(now_ns - recv) > self.timeout:
            return 0.0, 0.0, recv is not None
        return v, w, False
