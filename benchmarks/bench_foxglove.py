"""What the live Foxglove bridge costs the lockstep graph: steps/s with and without it.

Each run is ``bringup`` on the paper scenario (config/paper_circle.yaml: lockstep, composed,
1 kHz control and plant, recorder on, as ``make run``) for ``STEPS`` control steps.  The
rate is bench_graph's: control steps per wall second from the bag's /odom log times (DDS
receive times), start-up steps left out.  With the view: ``--foxglove 0`` (what a user
gets: on this composed, recording run the bridge process fed by the recorder's stream through
a pipe, diffbot_interception/foxglove/tap.py) and the independent Node client of the tests
(diffbot_interception/testing/foxglove_client/client.js, @foxglove/ws-protocol) subscribed to every channel and
decoding every message (``--no-decode``: counting only); ``ros.wait_for_subscribers=2``
holds step 0 until the view subscribed for the client (the tap's placeholder readers), so
every step is served.  The graph
process's CPU time per step is printed beside (its own work, whatever the machine's load).  Configurations
alternate, ``ROUNDS`` runs each; the figures are
medians, the cost is 1 - median(with) / median(without).  Target (issue 23): cost <= 10 %.
The machine is shared (2 cores): the load average is printed before and after.

Usage: ``python benchmarks/bench_foxglove.py [--rounds N] [--no-decode] [--compare] [--out DIR]``
(``--compare``: a third configuration, the bridge on DDS readers of its own, as before the tap)
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import bench_graph as graph  # noqa: E402  (benchmarks/ is not a package)

ROUNDS = 3
DT = 0.001  # [s] the paper config's control period (1 kHz)
STEPS = 2000  # control steps per run
TARGET = 0.10  # at most this fraction of the steps/s lost with the bridge and a client


class Client(threading.Thread):
    """The Node client, started once the bridge prints its URL; its JSON result after."""

    def __init__(self, node: str, run_dir: Path, decode: bool):
        super().__init__(daemon=True)
        self.node, self.run_dir, self.decode = node, run_dir, decode
        self.result, self.error = None, None

    def run(self) -> None:
        from diffbot_interception.testing.foxglove_node import run_client, wait_for_bridge
        try:
            url = wait_for_bridge(self.run_dir, 60.0)
            self.result = run_client(self.node, {'url': url, 'seconds': 170.0,
                                                 'decode': self.decode}, timeout=200.0)
        except Exception as exc:  # noqa: BLE001 - reported beside the figures
            self.error = exc


class CpuSampler:
    """CPU seconds of the run's composed process over wall time, sampled while bringup runs
    (the harness's ``tick``), to tell the graph's own work per step from waiting for a core."""

    def __init__(self, run_dir: Path):
        self.key, self.proc, self.samples = str(run_dir), None, []

    def _find(self):
        import psutil
        for p in psutil.process_iter(['cmdline']):
            cmd = p.info['cmdline'] or []
            if 'diffbot_interception.nodes.composed' in cmd and any(self.key in c for c in cmd):
                return p
        return None

    def tick(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                self.proc = self.proc or self._find()
                if self.proc is not None:
                    t = self.proc.cpu_times()
                    self.samples.append((time.time_ns(), t.user + t.system))
            except Exception:  # noqa: BLE001 - the process ended between two samples
                self.proc = None
            time.sleep(0.02)

    def per_step(self, recv_ns, steps: int) -> float:
        """CPU seconds per control step between the first and last step's receive times."""
        if len(self.samples) < 2 or steps <= 0:
            return float('nan')
        t, c = zip(*self.samples)
        first, last = np.interp([recv_ns[0], recv_ns[-1]], t, c)
        return (last - first) / steps


def one_run(root: Path, name: str, node: str | None, decode: bool, say) -> dict:
    """One bringup run; with ``node`` the bridge and the client. Returns stepping_rate()."""
    args = ['--duration', str(STEPS * DT), '--no-figures', '--set', 'scenario.dt_plant=0.001',
            f'scenario.dt_control={DT}']
    client = None
    if node is not None:  # step 0 waits for the bridge's subscriptions, i.e. for the client
        args = ['--foxglove', '0', *args, 'ros.wait_for_subscribers=2']
        client = Client(node, root / name, decode)
        client.start()
    cpu = CpuSampler(root / name)
    res = graph.bringup(root / name, args, spin=cpu.tick)
    stamps, recv, _ = graph.bag_times(root / name / 'bag', '/odom')
    m = graph.stepping_rate(stamps, recv, DT)
    order = np.sort(recv)[graph.SKIP_STEPS:]
    m['cpu_per_step'] = cpu.per_step(order, m['steps'])
    text = ''
    if client is not None:
        client.join(30.0)
        if client.error is not None or client.result is None:
            raise RuntimeError(f'{name}: the Foxglove client failed: {client.error}')
        got = client.result['counts']
        m['received'] = sum(got.values())
        m['odom_received'] = got.get('/odom', 0)
        from diffbot_interception.testing.foxglove_node import bridge_stats
        bridge = bridge_stats(root / name)
        text = (f'; client received {m["received"]} messages on {len(got)} channels '
                f'(/odom {m["odom_received"]}), errors {len(client.result["errors"])}, '
                f'{client.result["cpuSeconds"]:.2f} s CPU; bridge: {bridge.strip()}')
    say(f'  {name}: {m["rate"]:7.1f} control steps/s ({m["steps"]} steps in {m["wall"]:.2f} s),'
        f' graph process {m["cpu_per_step"] * 1e6:.0f} us CPU per step, bringup wall '
        f'{res["wall"]:.1f} s{text}')
    return m


def measure(root: Path, rounds: int, decode: bool, say, compare: bool = False) -> dict:
    from diffbot_interception.foxglove.inprocess import KNOB
    from diffbot_interception.testing.foxglove_node import ensure_client
    node = ensure_client()  # raises pytest's Skipped where Node or the registry is missing
    runs = {'without': [], 'with': [], **({'dds': []} if compare else {})}
    for r in range(rounds):
        runs['without'].append(one_run(root, f'plain_{r}', None, decode, say))
        runs['with'].append(one_run(root, f'foxglove_{r}', node, decode, say))
        if compare:  # the bridge process with a DDS reader per topic, as before the tap
            os.environ[KNOB] = 'dds'
            try:
                runs['dds'].append(one_run(root, f'dds_{r}', node, decode, say))
            finally:
                os.environ.pop(KNOB, None)
    return runs


def run(rounds: int = ROUNDS, decode: bool = True, out: Path | None = None, say=print,
        compare: bool = False) -> list:
    """The figures as run_all's entries (name, value, unit, target, meets)."""
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix='bench-foxglove-') as tmp:
        root = Path(out) if out is not None else Path(tmp)
        try:
            runs = measure(root, rounds, decode, say, compare)
        except BaseException as exc:  # noqa: BLE001 - pytest's Skipped is a BaseException
            if type(exc).__name__ != 'Skipped':
                raise
            say(f'  skipped: {exc}')
            return [graph.entry('foxglove.skipped', float('nan'), str(exc))]
    load1 = os.getloadavg()
    rates = {k: [m['rate'] for m in v] for k, v in runs.items()}
    cpu = {k: statistics.median(m['cpu_per_step'] for m in v) for k, v in runs.items()}
    without, with_ = statistics.median(rates['without']), statistics.median(rates['with'])
    ratio = with_ / without
    say(f'steps/s without the bridge: {", ".join(f"{x:.0f}" for x in rates["without"])} '
        f'(median {without:.0f})')
    say(f'steps/s with the bridge and a client {"decoding" if decode else "counting"} '
        f'everything: {", ".join(f"{x:.0f}" for x in rates["with"])} (median {with_:.0f})')
    if 'dds' in runs:
        dds = statistics.median(rates['dds'])
        say(f'steps/s with the bridge on DDS readers of its own (DIFFBOT_FOXGLOVE=dds): '
            f'{", ".join(f"{x:.0f}" for x in rates["dds"])} (median {dds:.0f}, cost '
            f'{100 * (1 - dds / without):.1f} %), graph process CPU per step '
            f'{cpu["dds"] * 1e6:.0f} us ({100 * (cpu["dds"] / cpu["without"] - 1):+.1f} %)')
    more = cpu['with'] / cpu['without'] - 1
    say(f'graph process CPU per step (median): {cpu["without"] * 1e6:.0f} us without, '
        f'{cpu["with"] * 1e6:.0f} us with the bridge ({100 * more:+.1f} %: its own work, '
        'whatever the load)')
    say(f'ratio {ratio:.3f}: cost {100 * (1 - ratio):.1f} % (target <= {100 * TARGET:.0f} %); '
        f'load average (1/5/15 min) before {load0[0]:.2f}/{load0[1]:.2f}/{load0[2]:.2f}, '
        f'after {load1[0]:.2f}/{load1[1]:.2f}/{load1[2]:.2f} on {os.cpu_count()} cores')
    return [graph.entry('foxglove.lockstep_steps_per_s_without', without, 'steps/s'),
            graph.entry('foxglove.lockstep_steps_per_s_with', with_, 'steps/s'),
            graph.entry('foxglove.lockstep_cost', 1 - ratio, 'fraction', TARGET,
                        1 - ratio <= TARGET),
            graph.entry('foxglove.graph_cpu_per_step_increase', more, 'fraction'),
            graph.entry('foxglove.load_average_1min', load1[0], 'runnable processes')]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    p.add_argument('--rounds', type=int, default=ROUNDS, help=f'runs per configuration '
                   f'(default {ROUNDS})')
    p.add_argument('--no-decode', action='store_true',
                   help='the client counts messages without decoding them')
    p.add_argument('--out', type=Path, help='keep the run directories here')
    p.add_argument('--compare', action='store_true',
                   help='also run the bridge on DDS readers of its own (as before the tap), '
                        'alternating with the others')
    args = p.parse_args(argv)
    run(args.rounds, not args.no_decode, args.out, compare=args.compare)
    return 0


if __name__ == '__main__':
    sys.exit(main())
