"""lifecycle_manager: move our managed nodes through their lifecycle (README "With Nav2").

What Nav2's lifecycle manager does, without bonds: for each node, the standard
``<node>/change_state`` and ``<node>/get_state`` services (lifecycle_msgs).  ``configure``,
``activate`` and ``cleanup`` go through the nodes in the order given; ``deactivate`` and
``shutdown`` in reverse (the controller, last to start, stops first: its zero goes out while
the others still run); ``startup`` is configure then activate; ``state`` prints each node's
state.  Every node's state is printed at the end.

Usage (``diffbot_lifecycle`` is ``python -m diffbot_interception.launch.lifecycle_manager``)::

    diffbot_lifecycle startup
    diffbot_lifecycle deactivate --nodes controller
    diffbot_lifecycle state --namespace robot2

Exit codes: 0 every transition succeeded; 1 one failed or a node did not answer within
``--timeout`` (named; the nodes after it are left as they are); 2 bad options.
"""
from __future__ import annotations

import argparse
import sys

#: the nodes bringup --no-plant runs as managed nodes, in startup order
NODES = ('reference', 'error_transform', 'controller', 'follow_path')
TRANSITIONS = ('configure', 'activate', 'deactivate', 'cleanup', 'shutdown')
COMMANDS = {'startup': ('configure', 'activate'), 'state': (), **{t: (t,) for t in TRANSITIONS}}
REVERSED = ('deactivate', 'shutdown')


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The manager's arguments."""
    p.add_argument('commands', nargs='+', choices=sorted(COMMANDS), metavar='COMMAND',
                   help='one or more of: ' + ', '.join(sorted(COMMANDS)))
    p.add_argument('--nodes', default=','.join(NODES),
                   help=f'comma-separated node names (default: {",".join(NODES)})')
    p.add_argument('--namespace', default='', help="the nodes' namespace (bringup --namespace)")
    p.add_argument('--timeout', type=float, default=10.0,
                   help='seconds to wait for a node\'s services and each answer (default: 10)')


def build_parser(prog: str = 'diffbot_lifecycle') -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description=__doc__.split('\n\n')[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split('\n\n', 1)[1])
    add_arguments(p)
    return p


class Manager:
    """ChangeState / GetState clients of ``names`` under ``namespace``, on node ``node``."""

    def __init__(self, node, names, namespace: str, timeout: float):
        from lifecycle_msgs.srv import ChangeState, GetState
        self.node, self.timeout, self.names = node, timeout, list(names)
        prefix = '/' + namespace.strip('/') if namespace.strip('/') else ''
        self.change = {n: node.create_client(ChangeState, f'{prefix}/{n}/change_state') for n in names}
        self.get = {n: node.create_client(GetState, f'{prefix}/{n}/get_state') for n in names}

    def _call(self, client, request):
        import rclpy
        if not client.wait_for_service(timeout_sec=self.timeout):
            return None
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=self.timeout)
        return future.result() if future.done() else None

    def state(self, name: str) -> str | None:
        from lifecycle_msgs.srv import GetState
        answer = self._call(self.get[name], GetState.Request())
        return None if answer is None else answer.current_state.label

    def transition(self, name: str, label: str) -> str:
        """'' on success, else why not."""
        from lifecycle_msgs.srv import ChangeState
        request = ChangeState.Request()
        request.transition.label = label
        answer = self._call(self.change[name], request)
        if answer is None:
            return f'{name}: no answer to {label} within {self.timeout:g} s (is it running?)'
        return '' if answer.success else f'{name}: {label} failed (see its log)'


def run(manager: Manager, commands) -> int:
    for command in commands:
        for label in COMMANDS[command]:
            order = reversed(manager.names) if label in REVERSED else manager.names
            for name in order:
                before = manager.state(name)
                why = manager.transition(name, label) if before is not None else \
                    f'{name}: no get_state within {manager.timeout:g} s (is it running?)'
                if why:
                    print(f'lifecycle_manager: error: {why}', file=sys.stderr, flush=True)
                    report(manager)
                    return 1
                print(f'lifecycle_manager: {name}: {label}: {before} -> {manager.state(name)}',
                      flush=True)
    return 0 if report(manager) else 1


def report(manager: Manager) -> bool:
    """Print each node's state; False if one did not answer."""
    states = {name: manager.state(name) for name in manager.names}
    for name, state in states.items():
        print(f'lifecycle_manager: {name}: {state or f"no answer within {manager.timeout:g} s"}',
              flush=True)
    return None not in states.values()


def main(argv=None) -> int:
    return execute(build_parser().parse_args(argv))


def execute(args) -> int:
    """Run the parsed ``args`` (see the module docstring); the exit code."""
    names = [n for n in args.nodes.split(',') if n]
    if not names or args.timeout <= 0:
        print('lifecycle_manager: error: --nodes needs a name and --timeout a positive number '
              'of seconds', file=sys.stderr)
        return 2
    import rclpy

    from diffbot_interception.nodes.process import apply_discovery_defaults
    apply_discovery_defaults()
    rclpy.init()
    node = rclpy.create_node('diffbot_lifecycle_manager')
    try:
        return run(Manager(node, names, args.namespace, args.timeout), args.commands)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
