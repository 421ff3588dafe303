"""Runtime parameter changes of a node, through rclpy's standard parameter services.

Which parameters may change while running is the spec's ``runtime`` flag
(:data:`diffbot_interception.core.spec.SPECS`); a node applies those of the sections it
packs (``ConfiguredNode.LIVE``), every other one is ``read_only`` in its descriptor, so
rclpy refuses it ("Trying to set a read-only parameter") before any of this runs.

A change is validated by the core's own checks (:func:`..core.params.check_value`, then
the config's consistency rules through ``Config.replace``), refused with their one-line
reason naming the key and the range, repacked into the node's packed vectors at once and
held.  The node calls :meth:`LiveParameters.apply` at the start of each sample: every
change held since the previous sample is swapped in together (so the parameters of one
``SetParameters`` call, which rclpy applies one by one in one service callback, act from
the same sample), and one log line says what changed from which scenario time.
"""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult

from diffbot_interception.core.params import ConfigError, check_value
from diffbot_interception.core.spec import SPEC_BY_NAME


def plain(value):
    """A parameter value as the core's checker takes it (arrays as lists)."""
    if hasattr(value, '__len__') and not isinstance(value, str):
        return list(value)
    return value


class LiveParameters:
    """Validate, stage and apply runtime changes of one :class:`._common.ConfiguredNode`.

    Parameters
    ----------
    node : ConfiguredNode
        Gives ``cfg``, ``LIVE``, ``scenario_time`` and receives the packed vectors.
    pack : callable
        ``pack(cfg) -> {attribute: packed vector}``: what the node computes from its
        config (e.g. ``{'cp': pack_controller(cfg)}``); set on the node by :meth:`apply`.
    """

    def __init__(self, node, pack):
        self.node, self.pack = node, pack
        self.pending = None  # (Config, {attribute: vector}, {name: value}) not yet applied
        self.requested = self.accepted = self.applied = 0
        node.add_pre_set_parameters_callback(self._count)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._stage)

    def is_live(self, spec) -> bool:
        """True when this node applies ``spec`` at run time."""
        return spec.runtime and spec.section in self.node.LIVE

    @property
    def refused(self) -> int:
        """Parameter sets refused so far (by rclpy's descriptor checks or by ours)."""
        return self.requested - self.accepted

    def _count(self, params):
        self.requested += sum(p.name in SPEC_BY_NAME for p in params)
        return params

    def _changes(self, params) -> dict:
        """``{name: checked value}`` of our parameters; ConfigError if one is refused."""
        out = {}
        for p in params:
            spec = SPEC_BY_NAME.get(p.name)
            if spec is None:
                continue  # rclpy's own (use_sim_time)
            if not self.is_live(spec):
                raise ConfigError(f'parameter {p.name!r} is read-only: read at start; restart '
                                  'the node to change it')
            out[p.name] = check_value(spec, plain(p.value))
        return out

    def _target(self):
        return self.node.cfg if self.pending is None else self.pending[0]

    def _validate(self, params) -> SetParametersResult:
        try:
            self._target().replace(**self._changes(params))
        except ConfigError as exc:
            self.node.get_logger().warning(f'parameter change refused: {exc}')
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _stage(self, params) -> None:
        changes = self._changes(params)
        # only our parameters: rclpy also calls this when a node declares its own (e.g.
        # the qos_overrides.* of QoSOverridingOptions), without the pre-set callback
        self.accepted += sum(p.name in SPEC_BY_NAME for p in params)
        if not changes:
            return
        cfg = self._target().replace(**changes)
        merged = dict(self.pending[2]) if self.pending else {}
        merged.update(changes)
        self.pending = (cfg, self.pack(cfg), merged)

    def apply(self, stamp_ns: int) -> bool:
        """Swap in what is pending, for the sample stamped ``stamp_ns`` [ns]; True if any."""
        if self.pending is None:
            return False
        cfg, packed, changes = self.pending
        self.pending = None
        self.node.cfg = cfg
        for attribute, vector in packed.items():
            setattr(self.node, attribute, vector)
        self.applied += 1
        text = ', '.join(f'{k} = {v!r}' for k, v in sorted(changes.items()))
        self.node.get_logger().info(f'parameters applied from t = '
                                    f'{self.node.scenario_time(stamp_ns):.6f} s: {text}')
        return True
