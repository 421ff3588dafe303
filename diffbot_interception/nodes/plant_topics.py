"""The plant's outputs, sent as CDR bytes (:mod:`..wire.cdr`: no message objects).

``/odom`` (nav_msgs/Odometry, ``ros.odom_frame`` -> ``ros.base_frame``) and, in lockstep,
``/clock`` after it (the graph's critical path starts with /odom); ``/tf`` odom ->
base_link where tf2_msgs is installed (:class:`.viz.OdomTf`); ``/wheel_states``
(sensor_msgs/JointState of :data:`WHEELS`: angles, speeds and torques as effort) and
``/perturbation`` (TwistStamped, eq. 30), each stamped at the start of the interval whose
torques and perturbation they carry.
"""
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from diffbot_interception.nodes.topics import DATA_QOS
from diffbot_interception.nodes.viz import OdomTf
from diffbot_interception.wire import cdr

WHEELS = ('right_wheel_joint', 'left_wheel_joint')  # /wheel_states joint names


class PlantTopics:
    """The publishers of the plant ``node`` (its ``publisher``, counted); ``tf`` is None
    without tf2_msgs (or at ``ros.viz_rate`` 0), ``clock`` None in realtime."""

    def __init__(self, node, lockstep: bool):
        self.node = node
        self.odom = node.publisher(Odometry, 'odom', DATA_QOS)
        self.wheels = node.publisher(JointState, 'wheel_states', DATA_QOS)
        self.perturbation = node.publisher(TwistStamped, 'perturbation', DATA_QOS)
        self.tf = OdomTf.create(node)
        self.clock = node.publisher(Clock, 'clock', DATA_QOS) if lockstep else None

    def state(self, stamp: int, x, y, th, v, w) -> None:
        """/odom of the pose (x [m], y [m], theta [rad]) and twist (v [m/s], w [rad/s]) at
        ``stamp`` [ns], /tf (throttled) and /clock (lockstep)."""
        ros = self.node.cfg.ros
        self.odom.publish(cdr.odometry(stamp, ros.odom_frame, ros.base_frame, x, y, th, v, w),
                          stamp_ns=stamp)
        if self.tf is not None:
            self.tf.publish(stamp, x, y, th)
        if self.clock is not None:  # after /odom: the graph's critical path starts with /odom
            self.clock.publish(cdr.clock(stamp), stamp_ns=stamp)

    def inputs(self, stamp: int, wheels, tau_r, tau_l, dv, dw) -> None:
        """/wheel_states (wheel angles and speeds at ``stamp`` [ns], the torques [N m] of the
        interval from it) and /perturbation (dv [m/s], dw [rad/s])."""
        frame = self.node.cfg.ros.base_frame
        self.wheels.publish(cdr.joint_state(stamp, frame, WHEELS, *wheels, (tau_r, tau_l)),
                            stamp_ns=stamp)
        self.perturbation.publish(cdr.twist(dv, dw, stamp, frame), stamp_ns=stamp)
