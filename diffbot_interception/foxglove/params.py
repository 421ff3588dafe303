"""The graph's parameters through the Foxglove protocol, by the nodes' own parameter services.

A Foxglove parameter is named ``<node's full name>.<parameter>`` (``/error_transform.
strategy.horizon``), as foxglove_bridge names them: a node name holds no ``.``, so the first
one splits the two.  Reading lists and gets through ``rcl_interfaces`` ListParameters and
GetParameters; setting goes through SetParameters, so the node validates the value exactly as
it validates a ``ros2 param set`` (descriptors, then :mod:`..nodes.live_params`) and a refusal
comes back with the node's own reason.  Every call runs on a node and executor of its own,
spun by the calling thread (the SDK's) under a lock: the bridge's main executor is never
touched from another thread.  The SDK calls the listener from the client's poll loop, which
also sends that client its data: a request pauses the stream to that one client for as long
as the nodes take to answer (milliseconds; at most ``TIMEOUT`` per node that does not).
"""
from __future__ import annotations

import threading
import time

import foxglove
from rcl_interfaces.msg import Parameter as RosParameter
from rcl_interfaces.msg import ParameterType as T
from rcl_interfaces.msg import ParameterValue
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.executors import SingleThreadedExecutor

#: rcl_interfaces ParameterValue: the field that holds each type's value
FIELDS = {T.PARAMETER_BOOL: 'bool_value', T.PARAMETER_INTEGER: 'integer_value',
          T.PARAMETER_DOUBLE: 'double_value', T.PARAMETER_STRING: 'string_value',
          T.PARAMETER_BYTE_ARRAY: 'byte_array_value', T.PARAMETER_BOOL_ARRAY: 'bool_array_value',
          T.PARAMETER_INTEGER_ARRAY: 'integer_array_value',
          T.PARAMETER_DOUBLE_ARRAY: 'double_array_value',
          T.PARAMETER_STRING_ARRAY: 'string_array_value'}
#: what a Foxglove value becomes for a parameter of each ROS type (JSON has one number type)
CASTS = {T.PARAMETER_BOOL: bool, T.PARAMETER_INTEGER: int, T.PARAMETER_DOUBLE: float,
         T.PARAMETER_STRING: str, T.PARAMETER_BYTE_ARRAY: lambda v: [bytes([b]) for b in v],
         T.PARAMETER_BOOL_ARRAY: lambda v: [bool(x) for x in v],
         T.PARAMETER_INTEGER_ARRAY: lambda v: [int(x) for x in v],
         T.PARAMETER_DOUBLE_ARRAY: lambda v: [float(x) for x in v],
         T.PARAMETER_STRING_ARRAY: lambda v: [str(x) for x in v]}
SEP = '.'
TIMEOUT = 2.0  # [s] for one service call (a node busy for longer is reported, not waited for)
SLICE = 0.1  # [s] between checks of the closing flag while waiting


class ParameterError(Exception):
    """A node did not answer, or a name or value cannot be used; the text says which."""


def split_name(name: str) -> tuple[str, str]:
    """``('/node', 'param')`` of ``'/node.param'``; ParameterError if malformed."""
    node, sep, param = name.partition(SEP)
    if not sep or not node.startswith('/') or not param:
        raise ParameterError(f'parameter {name!r}: expected <node>.<parameter>, e.g. '
                             '/error_transform.strategy.horizon')
    return node, param


def to_foxglove(name: str, value: ParameterValue) -> foxglove.Parameter | None:
    """The Foxglove parameter of a ROS value; None for an unset one."""
    field = FIELDS.get(value.type)
    if field is None:
        return None
    native = getattr(value, field)
    if value.type == T.PARAMETER_DOUBLE:
        return foxglove.Parameter(name, value=float(native), type=foxglove.ParameterType.Float64)
    if value.type == T.PARAMETER_DOUBLE_ARRAY:
        return foxglove.Parameter(name, value=[float(x) for x in native],
                                  type=foxglove.ParameterType.Float64Array)
    if value.type == T.PARAMETER_BYTE_ARRAY:
        return foxglove.Parameter(name, value=b''.join(native),
                                  type=foxglove.ParameterType.ByteArray)
    if value.type in (T.PARAMETER_BOOL_ARRAY, T.PARAMETER_INTEGER_ARRAY,
                      T.PARAMETER_STRING_ARRAY):
        native = list(native)
    return foxglove.Parameter(name, value=native)


def to_ros(param: str, native, ros_type: int) -> RosParameter:
    """A ROS parameter ``param`` holding ``native`` as ``ros_type`` (the node's current type,
    so that a JSON ``1`` sets a double to 1.0); ParameterError if it cannot be."""
    if native is None:
        raise ParameterError(f'parameter {param!r}: a value is required (unset is refused)')
    cast = CASTS.get(ros_type)
    if cast is None:
        raise ParameterError(f'parameter {param!r} is not set on its node')
    try:
        value = cast(native)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f'parameter {param!r}: {native!r} is not a '
                             f'{FIELDS[ros_type][:-6]}: {exc}') from None
    out = ParameterValue(type=ros_type)
    setattr(out, FIELDS[ros_type], value)
    return RosParameter(name=param, value=out)


class ParameterGateway:
    """Parameter service calls to the graph's nodes from any thread (one at a time)."""

    def __init__(self, node, skip=()):
        self.node, self.skip = node, set(skip)
        self.executor = SingleThreadedExecutor(context=node.context)
        self.executor.add_node(node)
        self.clients = {}
        self.lock = threading.Lock()
        self.closing = threading.Event()  # set first at shutdown: no request waits any longer

    def nodes(self) -> list[str]:
        """Full names of the graph's nodes but the bridge's own, sorted."""
        names = {(ns.rstrip('/') + '/' + n) for n, ns in self.node.get_node_names_and_namespaces()}
        return sorted(names - self.skip)

    def _call(self, node: str, srv_type, suffix: str, request):
        key = (node, suffix)
        if key not in self.clients:
            self.clients[key] = self.node.create_client(srv_type, f'{node}/{suffix}')
        client = self.clients[key]
        deadline = time.monotonic() + TIMEOUT
        if not client.service_is_ready() and not self._offers(node, suffix):
            raise ParameterError(f'node {node}: no {suffix} service')  # not waited for
        while not client.service_is_ready():
            if self.closing.is_set() or time.monotonic() > deadline:
                raise ParameterError(f'node {node}: no {suffix} service')
            self.closing.wait(SLICE)
        future = client.call_async(request)
        while not future.done() and not self.closing.is_set() and time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=SLICE)
        if not future.done() or future.result() is None:
            client.remove_pending_request(future)
            raise ParameterError(f'node {node}: {suffix} did not answer in {TIMEOUT:g} s')
        return future.result()

    def _offers(self, node: str, suffix: str) -> bool:
        """Whether the graph says ``node`` serves ``node/suffix`` (a node without parameter
        services, like many tools' helper nodes, is then skipped at once)."""
        ns, _, name = node.rpartition('/')
        try:
            services = self.node.get_service_names_and_types_by_node(name, ns or '/')
        except Exception:  # noqa: BLE001 - the node left the graph meanwhile
            return False
        return any(s == f'{node}/{suffix}' for s, _ in services)

    def _get(self, node: str, names: list[str]) -> list:
        return list(self._call(node, GetParameters, 'get_parameters',
                               GetParameters.Request(names=names)).values)

    def get(self, names) -> tuple[list, list[str]]:
        """``(foxglove parameters, errors)`` of ``names``; every node's all when empty."""
        with self.lock:
            errors = []
            wanted = self._group(names, errors)
            out = []
            for node, params in wanted.items():
                try:
                    if params is None:
                        params = sorted(self._call(node, ListParameters, 'list_parameters',
                                                   ListParameters.Request()).result.names)
                    values = self._get(node, params)
                except ParameterError as exc:
                    errors.append(str(exc))
                    continue
                out += [p for p in (to_foxglove(f'{node}{SEP}{n}', v)
                                    for n, v in zip(params, values)) if p is not None]
            return out, errors

    def _group(self, names, errors: list) -> dict:
        """``{node: [parameter, ...]}`` (None: all of them); bad names go to ``errors``."""
        if not names:
            return {n: None for n in self.nodes()}
        wanted = {}
        for name in names:
            try:
                node, param = split_name(name)
            except ParameterError as exc:
                errors.append(str(exc))
                continue
            wanted.setdefault(node, []).append(param)
        return wanted

    def set(self, items) -> tuple[list, list[str]]:
        """Set ``[(full name, native value)]`` through each node's SetParameters; returns
        ``(the values read back afterwards, errors with each node's reason)``."""
        with self.lock:
            by_node, errors = {}, []
            for name, native in items:
                try:
                    node, param = split_name(name)
                except ParameterError as exc:
                    errors.append(str(exc))
                    continue
                by_node.setdefault(node, []).append((param, native))
            for node, pairs in by_node.items():
                errors += self._set_node(node, pairs)
        names = [f'{node}{SEP}{p}' for node, pairs in by_node.items() for p, _ in pairs]
        values, more = self.get(names) if names else ([], [])
        return values, errors + more

    def _set_node(self, node: str, pairs) -> list[str]:
        errors = []
        try:
            current = self._get(node, [p for p, _ in pairs])
            request = []
            for (param, native), value in zip(pairs, current):
                try:
                    request.append(to_ros(param, native, value.type))
                except ParameterError as exc:
                    errors.append(f'{node}: {exc}')
            if not request:
                return errors
            results = self._call(node, SetParameters, 'set_parameters',
                                 SetParameters.Request(parameters=request)).results
        except ParameterError as exc:
            return errors + [str(exc)]
        for param, result in zip(request, results):
            if not result.successful:
                errors.append(f'{node}{SEP}{param.name} refused: {result.reason}')
        return errors

    def close(self) -> None:
        """Stop waiting (call before stopping the server), then free the executor."""
        self.closing.set()
        with self.lock:
            self.executor.shutdown()
