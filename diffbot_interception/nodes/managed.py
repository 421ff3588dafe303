"""managed: the lifecycle of the nodes a robot runs (rclpy.lifecycle, the lifecycle_msgs services).

The reference, error_transform, controller and follow_path nodes are managed nodes in
realtime mode (README "With Nav2"): each serves the standard ``<node>/change_state``,
``get_state``, ``get_available_states``, ``get_available_transitions`` and
``get_transition_graph`` services and ``transition_event``, so that Nav2's lifecycle manager,
:mod:`diffbot_interception.launch.lifecycle_manager` or any ROS 2 tool can configure /
activate / deactivate / clean up / shut them down.  Their parameters are still read and
checked when the process starts (a bad value: exit 2, before any manager talks to it).

rclpy 7.1.6 gates only a LifecyclePublisher, and silently: subscriptions and timers keep
firing.  So here, while a node is not active:

- every timer callback and every subscription callback is skipped (the inputs are dropped),
  except ``/clock`` (rclpy's own, for ``use_sim_time``) and the latched ``reference_plan``
  (the reference source's description of what it follows, delivered once: kept);
- nothing goes out on ``cmd_vel``: ``deactivate`` (and ``shutdown`` from active) first calls
  :meth:`ManagedNode.stop_outputs` (the controller's one zero command; follow_path ends its
  goal), then closes the gate;
- ``cleanup`` drops what the node holds of its inputs (:meth:`ManagedNode.drop_held`).

Every transition is logged; one whose callback raises is logged with its error (rclpy would
swallow it) and ends in ErrorProcessing, whose callback closes the gate and drops the held
inputs (the node is then unconfigured).  A ChangeState request for a transition the current
state does not have is answered ``success: false`` with a warning (rclpy 7.1.6 raises it into
the executor, which would end the node).

``autostart`` (a parameter of each managed node, default true): the node configures and
activates itself at the end of its construction, through the same state machine; ``bringup
--lifecycle unconfigured`` passes ``autostart:=false`` and the nodes wait for a manager.
In lockstep a node is not managed: no lifecycle services, no gates, always running (the plant
owns time there; a paper run is exactly as before).
"""
from __future__ import annotations

import functools
import traceback

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNodeMixin, TransitionCallbackReturn

from diffbot_interception.nodes.base import ConfiguredNode

AUTOSTART = 'autostart'
#: subscriptions served in every state (see the module docstring)
UNGATED_TOPICS = ('/clock', 'reference_plan')
#: outputs dropped while not active, whatever publishes on them
GATED_OUTPUTS = ('cmd_vel',)
SUCCESS, ERROR = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.ERROR


class GatedPublisher:
    """A publisher whose messages go out only while its node is active."""

    def __init__(self, pub, node):
        self._pub, self._node = pub, node
        self.dropped = 0

    def publish(self, *args, **kwargs) -> None:
        if self._node.activated:
            self._pub.publish(*args, **kwargs)
        else:
            self.dropped += 1

    def __getattr__(self, name):
        return getattr(self._pub, name)


class ManagedNode(LifecycleNodeMixin, ConfiguredNode):
    """A ConfiguredNode that is a lifecycle node in realtime mode (see the module docstring).

    Subclasses may define ``stop_outputs()`` (the last output before the gate closes) and
    ``HELD`` (``{attribute: value it gets back on cleanup}``); ``self.inputs`` (an
    :class:`.inputs.InputPolicy`), if any, is cleared on cleanup too.
    """

    OWN_PARAMETERS = ConfiguredNode.OWN_PARAMETERS + (AUTOSTART,)
    HELD: dict = {}

    def __init__(self, name: str, **kwargs):
        self.activated, self.managed = True, False   # lockstep: always running
        ConfiguredNode.__init__(self, name, **kwargs)
        autostart = self.declare_parameter(AUTOSTART, True, ParameterDescriptor(
            description='realtime: configure and activate at start (false: wait for a '
                        'lifecycle manager); read-only', read_only=True)).value
        if self.cfg.ros.mode == 'lockstep':
            return
        self.activated, self.managed = False, True
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        service = self._service_change_state
        service.callback = self._answer_change(service.callback)
        self._autostart = autostart   # at the end of the subclass's __init__

    def __init_subclass__(cls, **kwargs):
        """Each subclass's ``__init__`` ends with :meth:`_start` (the most derived one's only),
        so that an autostarted node is active before any callback can run (a latched path
        heard while inactive would be dropped, and never heard again)."""
        super().__init_subclass__(**kwargs)
        init = cls.__init__

        @functools.wraps(init)
        def __init__(self, *args, **kw):
            init(self, *args, **kw)
            if type(self) is cls and self.managed and self._autostart:
                self._start()
        cls.__init__ = __init__

    # -- gates -------------------------------------------------------------------------
    def _gated(self, callback):
        cfg = getattr(self, 'cfg', None)
        if cfg is not None and cfg.ros.mode == 'lockstep':
            return callback   # lockstep (known once the parameters are read): no gate
        return lambda *args: callback(*args) if self.activated else None

    def create_timer(self, timer_period_sec, callback, *args, **kwargs):
        return super().create_timer(timer_period_sec, self._gated(callback), *args, **kwargs)

    def create_subscription(self, msg_type, topic, callback, *args, **kwargs):
        if topic not in UNGATED_TOPICS:
            callback = self._gated(callback)
        return super().create_subscription(msg_type, topic, callback, *args, **kwargs)

    def publisher(self, msg_type, topic: str, qos, **kwargs):
        pub = super().publisher(msg_type, topic, qos, **kwargs)
        return GatedPublisher(pub, self) if self.managed and topic in GATED_OUTPUTS else pub

    # -- hooks -------------------------------------------------------------------------
    def stop_outputs(self) -> None:
        """The node's last output before it stops being active (default: none)."""

    def drop_held(self) -> None:
        """Forget what the node holds of its inputs (cleanup, error)."""
        inputs = getattr(self, 'inputs', None)
        if inputs is not None:
            inputs.clear()
        for attribute, value in self.HELD.items():
            setattr(self, attribute, value)

    # -- transitions -------------------------------------------------------------------
    def _start(self) -> None:
        for trigger in (self.trigger_configure, self.trigger_activate):
            if trigger() != SUCCESS:
                self.get_logger().error('autostart: the node stays where it is (see above); '
                                        'a lifecycle manager may try again')
                return

    def _transition(self, name: str, action) -> TransitionCallbackReturn:
        """Run ``action``; log its outcome; an exception is logged and gives ERROR."""
        try:
            action()
        except Exception as exc:  # noqa: BLE001 - rclpy would swallow it without a word
            self.get_logger().error(f'lifecycle: {name} failed: {type(exc).__name__}: {exc}\n'
                                    + ''.join(traceback.format_tb(exc.__traceback__)[-3:]))
            return ERROR
        self.get_logger().info(f'lifecycle: {name} done')
        return SUCCESS

    def _open(self) -> None:
        self.activated = True

    def _close(self) -> None:
        if self.activated:
            self.stop_outputs()   # the zero goes out before the gate closes
        self.activated = False

    def on_configure(self, state):
        return self._transition('configure', lambda: None)

    def on_activate(self, state):
        return self._transition('activate', self._open)

    def on_deactivate(self, state):
        return self._transition('deactivate', self._close)

    def on_cleanup(self, state):
        return self._transition('cleanup', self.drop_held)

    def on_shutdown(self, state):
        return self._transition(f'shutdown from {state.label}', self._close)

    def on_error(self, state):
        """A transition from ``state`` raised: stop, forget the inputs, be unconfigured."""
        self.activated = False
        self.get_logger().error(f'lifecycle: error processing after a failed transition from '
                                f'{state.label}: inputs dropped, the node is unconfigured')
        return self._transition('error processing', self.drop_held)

    def _answer_change(self, change):
        """rclpy's ChangeState callback, with a transition the current state does not have
        answered ``success: false`` (rclpy raises it into the executor) and every refusal logged."""
        def answer(request, response):
            state, t = self._state_machine.current_state[1], request.transition
            try:
                response = change(request, response)
            except _rclpy.RCLError:
                response.success = False
            if not response.success:
                self.get_logger().warn(f'lifecycle: transition {t.label or t.id!r} from state '
                                       f'{state!r} refused or failed; now {self._state_machine.current_state[1]!r}')
            return response
        return answer
