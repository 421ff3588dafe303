"""What a viewer needs beside the data topics: /markers and, where it exists, /tf.

``/markers`` (visualization_msgs/MarkerArray, frame ``ros.odom_frame``), published by the
error transform from what the core's :func:`..core.transform.tracking_error_aim`
returns for the sample: the virtual reference point p_vr (a sphere), the desired heading
theta_d (an arrow from the robot) and the robot's footprint (a box of ``ros.footprint``
at the odom pose).  ``/tf`` (tf2_msgs/TFMessage): odom -> base_link at the odom pose,
published by the plant, where tf2_msgs can be imported (a full ROS 2 install; it is not
among the PyPI wheels this package installs from, see the README).  Both at most
``ros.viz_rate`` times a second of message time (sim time in lockstep).
"""
from __future__ import annotations

from geometry_msgs.msg import TransformStamped
from visualization_msgs.msg import Marker, MarkerArray

from diffbot_interception.core.timebase import ns
from diffbot_interception.nodes.topics import DATA_QOS
from diffbot_interception.wire.messages import quaternion_from_yaw, set_stamp

NAMESPACE = 'diffbot_interception'
P_VR, THETA_D, FOOTPRINT = range(3)  # marker ids
#: drawing sizes [m] and colours (r, g, b, a): appearance only
SPHERE_DIAMETER, ARROW_LENGTH, ARROW_SHAFT, ARROW_HEAD, BOX_HEIGHT = 0.15, 0.6, 0.04, 0.08, 0.05
COLOURS = {P_VR: (1.0, 0.3, 0.0, 1.0), THETA_D: (0.1, 0.4, 1.0, 1.0), FOOTPRINT: (0.2, 0.8, 0.2, 0.6)}


class RateGate:
    """True at most once per ``1 / rate`` of message time; never when ``rate`` is 0."""

    def __init__(self, rate: float):
        self.period_ns = ns(1.0 / rate) if rate > 0.0 else None
        self.last_ns = None

    def due(self, t_ns: int) -> bool:
        if self.period_ns is None or (self.last_ns is not None and
                                      self.last_ns <= t_ns < self.last_ns + self.period_ns):
            return False
        self.last_ns = t_ns
        return True


def _marker(kind: int, ident: int, stamp_ns: int, frame: str, x: float, y: float, yaw: float,
            scale) -> Marker:
    m = Marker(ns=NAMESPACE, id=ident, type=kind, action=Marker.ADD)
    set_stamp(m.header, stamp_ns, frame)
    m.pose.position.x, m.pose.position.y = float(x), float(y)
    quaternion_from_yaw(float(yaw), m.pose.orientation)
    m.scale.x, m.scale.y, m.scale.z = (float(s) for s in scale)
    m.color.r, m.color.g, m.color.b, m.color.a = COLOURS[ident]
    return m


def marker_array(stamp_ns: int, frame: str, pose, aim, footprint) -> MarkerArray:
    """The three markers of one sample.

    Parameters
    ----------
    stamp_ns : int
        Sample stamp [ns].
    frame : str
        Fixed frame of the poses (``ros.odom_frame``).
    pose : tuple
        Robot (x [m], y [m], theta [rad]).
    aim : tuple
        (x_vr [m], y_vr [m], theta_d [rad]) of the strategy, from the core.
    footprint : tuple
        (length [m], width [m]) of the robot's box.
    """
    x, y, th = pose
    x_vr, y_vr, th_d = aim
    length, width = footprint
    return MarkerArray(markers=[
        _marker(Marker.SPHERE, P_VR, stamp_ns, frame, x_vr, y_vr, 0.0, (SPHERE_DIAMETER,) * 3),
        _marker(Marker.ARROW, THETA_D, stamp_ns, frame, x, y, th_d,
                (ARROW_LENGTH, ARROW_SHAFT, ARROW_HEAD)),
        _marker(Marker.CUBE, FOOTPRINT, stamp_ns, frame, x, y, th, (length, width, BOX_HEIGHT)),
    ])


class AimMarkers:
    """The error transform's /markers (:func:`marker_array`), throttled by :class:`RateGate`."""

    def __init__(self, node):
        self.node = node
        self.pub = node.publisher(MarkerArray, 'markers', DATA_QOS)
        self.gate = RateGate(node.cfg.ros.viz_rate)

    def publish(self, stamp_ns: int, pose, aim) -> None:
        """The markers of the sample at ``stamp_ns`` [ns] (robot ``pose``, the strategy's
        ``aim``: see :func:`marker_array`), if one is due."""
        if self.gate.due(stamp_ns):
            ros = self.node.cfg.ros
            self.pub.publish(marker_array(stamp_ns, ros.odom_frame, pose, aim, ros.footprint))


def tf_message_class():
    """tf2_msgs/TFMessage, or None where tf2_msgs is not installed (the PyPI wheels)."""
    try:
        from tf2_msgs.msg import TFMessage
    except ImportError:
        return None
    return TFMessage


def odom_transform(stamp_ns: int, parent: str, child: str, x: float, y: float,
                   th: float) -> TransformStamped:
    """The planar pose (x [m], y [m], theta [rad]) as the transform parent -> child."""
    tf = TransformStamped(child_frame_id=child)
    set_stamp(tf.header, stamp_ns, parent)
    tf.transform.translation.x, tf.transform.translation.y = float(x), float(y)
    quaternion_from_yaw(float(th), tf.transform.rotation)
    return tf


class OdomTf:
    """The plant's odom -> base_link on /tf, throttled by :class:`RateGate`.

    ``OdomTf.create(node)`` is None (and says why in the log) without tf2_msgs.
    """

    def __init__(self, node, message_class):
        self.node, self.cls = node, message_class
        self.gate = RateGate(node.cfg.ros.viz_rate)
        self.pub = node.publisher(message_class, '/tf', 100)

    @classmethod
    def create(cls, node):
        message_class = tf_message_class()
        if message_class is None:
            node.get_logger().info('no /tf: tf2_msgs is not installed (the PyPI ROS wheels '
                                   'lack it); odom -> base_link is in /odom')
            return None
        if node.cfg.ros.viz_rate <= 0.0:
            return None
        return cls(node, message_class)

    def publish(self, stamp_ns: int, x: float, y: float, th: float) -> None:
        if self.gate.due(stamp_ns):
            ros = self.node.cfg.ros
            self.pub.publish(self.cls(transforms=[odom_transform(
                stamp_ns, ros.odom_frame, ros.base_frame, x, y, th)]))
