"""reference_node: the reference the robot follows (a built-in curve or a path), on /reference.

Publishes ``/reference`` (nav_msgs/Odometry: pose and twist of the reference in ``odom``) and,
latched, ``/reference_path`` (nav_msgs/Path) and ``/reference_plan`` (the packed trajectory it
follows, :mod:`.reference_paths`), which the error transform (``strategy.prediction:
trajectory``), the controller (HPTC's time) and the plant (the goal check) evaluate with the
same core function.
Sources (core.reference): eq. (29) and the other curves; ``scenario.trajectory: path`` from
``path.file`` or a nav_msgs/Path on ``path.topic`` (:class:`.reference_paths.PlannerPaths`; a
new one replans from the point nearest the robot's /odom without a jump in speed, in realtime
prepared on a worker thread while the old one is followed (:mod:`.replanner`); a bad one is
refused with a warning and the current reference goes on).
``scenario.anchor: robot``: the scenario's initial pose in lockstep, the /odom pose at t = 0
in realtime (the reference starts then).  realtime, a path: once it holds its end and /odom is
within ``path.goal_tolerance`` of it the node exits 0, which ends bringup's run (lockstep: the
plant ends it, at a step the simulator agrees on), or, standing, idles (:mod:`.navigations`).
realtime, ``scenario.lag_slow`` > 0: the reference's time is scaled by the robot's lag
(:mod:`..core.time_scaling`), the plan latched again with its moved epoch.
lockstep: on each /clock tick the reference of that step and, ahead of need, of the next
(:class:`.lockstep_steps.TickSchedule`); with ``scenario.lag_slow`` > 0 each step's on its
/odom instead, scaled as the simulator does (:mod:`.lockstep_scaling`).  realtime: a wall
timer at ``ros.odom_rate``.
"""
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64MultiArray

from diffbot_interception.core.params import ConfigError
from diffbot_interception.core.paths.timed import PathError
from diffbot_interception.core.reference import build_reference, offline_anchor
from diffbot_interception.core.timebase import ns, seconds
from diffbot_interception.core.trajectories import goal_reached, reference_end, reference_state
from diffbot_interception.nodes.inputs import all_finite
from diffbot_interception.nodes.lockstep_scaling import LockstepScaling
from diffbot_interception.nodes.lockstep_steps import TickSchedule
from diffbot_interception.nodes.managed import ManagedNode
from diffbot_interception.nodes.navigations import Standing
from diffbot_interception.nodes.process import run_node
from diffbot_interception.nodes.reference_paths import PlannerPaths, path_message
from diffbot_interception.nodes.reference_time import ReferenceTime
from diffbot_interception.nodes.replanner import Replanner, prepare
from diffbot_interception.nodes.topics import DATA_QOS, LATCHED_QOS
from diffbot_interception.wire import cdr
from diffbot_interception.wire.messages import plan_bytes, pose_twist, stamp_ns


class ReferenceNode(ManagedNode):  # realtime: a lifecycle node (README "With Nav2")
    SECTIONS = ('scenario', 'path', 'navigation')
    HELD = {'odom': None}   # what cleanup forgets (a path taken stays: the planner's to replace)

    def __init__(self, node_name: str = 'reference', **kwargs):
        super().__init__(node_name, **kwargs)
        cfg, sc = self.cfg, self.cfg.scenario
        self.lockstep = cfg.ros.mode == 'lockstep'
        self.ref, self.odom = None, None
        self.time = ReferenceTime(self, self.t0_ns, self.lockstep)  # epoch, realtime time scaling
        self.ticks = TickSchedule(ns(sc.dt_control))  # lockstep: what each /clock tick publishes
        self.stepped = LockstepScaling(sc) if self.lockstep and sc.lag_slow > 0 else None
        self.pub = self.publisher(Odometry, 'reference', DATA_QOS)
        self.path_pub = self.publisher(Path, 'reference_path', LATCHED_QOS)
        self.plan_pub = self.publisher(Float64MultiArray, 'reference_plan', LATCHED_QOS)
        self.from_topic = sc.trajectory == 'path' and not cfg.path.file
        self.replanner = None
        if self.from_topic:
            if not self.lockstep:   # a big plan is prepared while the old one is followed
                self.replanner = Replanner(lambda job: prepare(*job))
            self.planner = PlannerPaths(self, self._on_path)
            if sc.anchor == 'robot':
                self.get_logger().warn(f'scenario.anchor robot: a path on {cfg.path.topic} is in '
                                       f'{cfg.ros.odom_frame} already and is followed as it is')
        self.finished = False  # realtime: a path's goal reached (run_node then exits 0)
        # standing (README "Standing controller"): a goal reached or ended idles until the next plan
        standing = cfg.navigation.standing and self.from_topic and not self.lockstep
        self.standing = Standing(self) if standing else None
        if self.from_topic or self.stepped or (not self.lockstep and (
                sc.anchor == 'robot' or sc.trajectory == 'path' or self.time.scaling.on)):
            self.subscription(Odometry, 'odom', self._on_odom, DATA_QOS)
        if not self.from_topic:  # realtime anchored at the robot: built once /odom is in
            try:
                ref = build_reference(cfg, anchor_pose=offline_anchor(cfg) if self.lockstep else None)
            except PathError as exc:
                raise ConfigError(f'path.file: {exc}') from None
            if self.lockstep or sc.anchor == 'world':
                self._follow(ref)
            else:  # anchored at t = 0: load its kernels now (0.2-0.3 s), not after t = 0
                build_reference(cfg, anchor_pose=(0.0, 0.0, 0.0))
        if self.lockstep:
            self.subscription(ClockMsg, 'clock', self._on_clock, DATA_QOS)
        else:
            self.create_timer(self.publish_period(), self._on_timer)

    def _follow(self, ref, plan=None, path=None, plan_epoch=None) -> None:
        """Follow ``ref`` from now on: latch its plan and path (``plan``, ``path``: their
        messages, if prepared already, ``plan`` with epoch ``plan_epoch``), log what was done."""
        self.ref = ref
        self.time.scaling.restart()
        if self.stepped:
            self.stepped.restart()
        epoch = self.time.plan_epoch() if plan is None else plan_epoch
        self.plan_pub.publish(plan or plan_bytes(ref.tp, epoch))
        self.time.latched(epoch)  # a scaling that moved since: latched again at the next tick
        self.path_pub.publish(path or path_message(ref, self.cfg.scenario.duration, self.time.epoch_ns,
                                                   self.cfg.ros.odom_frame))
        for warning in ref.warnings:
            self.get_logger().warn(f'path: {warning}')
        if ref.timed is not None:
            t = ref.timed
            self.get_logger().info(f'following a path of {t.length:.3g} m from t = {t.t0:.3f} s, '
                                   f'its end held from t = {t.t_end:.3f} s')

    def _on_odom(self, msg: Odometry) -> None:
        pose = pose_twist(msg)[:3]
        if all_finite(*pose):
            self.odom = (stamp_ns(msg.header.stamp), pose)
            if self.stepped:
                self.stepped.answer_latest(self)

    def _on_path(self, points) -> None:
        """A new path's waypoints (n, 2) [m] (:class:`.reference_paths.PlannerPaths`): replan."""
        now = self.ticks.now_ns() if self.lockstep else self.get_clock().now().nanoseconds
        t_now = max(0.0, self.time.of(now)) if not self.lockstep else (
            self.stepped.tau if self.stepped and self.stepped.step >= 0 else seconds(now))
        robot_xy = None if self.odom is None else self.odom[1][:2]
        job = (points, t_now, robot_xy, self.time.plan_epoch(), self.time.elapsed(now))
        if self.replanner is not None:  # realtime: prepared off the control path (.replanner)
            return self.replanner.submit(self, *job)
        try:
            self._replanned(prepare(self, *job))
        except PathError as exc:
            self._replanned(exc)

    def _replanned(self, out) -> None:
        """Follow a prepared replan (:func:`.replanner.prepare`), or log why it was refused."""
        if isinstance(out, PathError):
            return self.get_logger().warn(str(out))
        if isinstance(out, BaseException):
            raise out
        ref, plan, path, plan_epoch, elapsed, poses = out
        self._follow(ref, plan, path, plan_epoch)
        if self.standing:
            self.standing.log.plan(elapsed, poses)
        if self.stepped:  # lockstep, scaled: the step whose odometry waited for a reference
            self.stepped.answer_latest(self)
        elif self.ticks.pending_ns is not None:  # lockstep: the tick that waited for a reference
            self._on_clock_ns(self.ticks.pending_ns)

    def _on_clock(self, msg: ClockMsg) -> None:
        self._on_clock_ns(stamp_ns(msg.clock))

    def _on_clock_ns(self, t_ns: int) -> None:
        if self.stepped:  # each step is answered on its /odom (:mod:`.lockstep_scaling`)
            self.ticks.sent_ns = max(self.ticks.sent_ns, t_ns)
            return
        for stamp in self.ticks.stamps(t_ns, ready=self.ref is not None):
            self.publish(stamp)

    def _on_timer(self) -> None:
        if self.replanner is not None and (out := self.replanner.take()) is not None:
            self._replanned(out)
        now = self.get_clock().now().nanoseconds
        if now < self.t0_ns:
            return
        if self.ref is None and self.odom is not None and not self.from_topic:
            self.time.epoch_ns = max(self.t0_ns, self.odom[0])  # anchor: the reference starts now
            self.get_logger().info('anchored at the robot: (%.3f, %.3f, %.3f)' % self.odom[1])
            self._follow(build_reference(self.cfg, anchor_pose=self.odom[1]))
        if self.ref is not None:
            replan, state = self.time.step(now, self.odom, self.ref.tp)
            if replan:
                self.plan_pub.publish(plan_bytes(self.ref.tp, self.time.plan_epoch()))
            self.publish(now, state)
            if self.standing and self._at_goal(now):
                self.standing.reached(now)
            elif not self.standing and self._at_goal(now):
                self.get_logger().info('goal reached: robot within path.goal_tolerance of the end')
                self.finished = True

    def _at_goal(self, now: int) -> bool:
        """realtime: the reference holds a path's end and the last /odom is within
        path.goal_tolerance of it: the run is over (with a real robot nobody else ends it)."""
        end = reference_end(self.ref.tp)
        return self.odom is not None and goal_reached(end, self.time.of(now), *self.odom[1][:2],
                                                      self.cfg.path.goal_tolerance)

    def publish(self, t_ns: int, state=None) -> None:
        """The reference at stamp ``t_ns``; ``state``: its reference_state there, if known."""
        x, y, th, v, w, _, _ = reference_state(self.ref.tp, self.time.of(t_ns)) if state is None else state
        self.send(t_ns, x, y, th, *self.time.twist(v, w))

    def send(self, t_ns: int, x, y, th, v, w) -> None:
        """/reference of stamp ``t_ns`` [ns] (a non-finite one is refused with an error)."""
        if not all_finite(x, y, th, v, w):
            self.get_logger().error('non-finite reference not published', throttle_duration_sec=2.0)
            return
        self.pub.publish(cdr.odometry(t_ns, self.cfg.ros.odom_frame, 'reference', x, y, th, v, w),
                         stamp_ns=t_ns)
        if self.standing and self.odom is not None:
            self.standing.log.sample(self.odom[1][:2], (x, y))


def main(argv=None):
    raise SystemExit(run_node(ReferenceNode, argv))


if __name__ == '__main__':
    main()
