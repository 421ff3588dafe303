"""``bringup --foxglove``: the live bridge, checked by a Foxglove client nobody here wrote.

The client is @foxglove/ws-protocol's FoxgloveClient under Node (diffbot_interception/testing/foxglove_client/,
pinned by its package-lock.json), asking for the SDK's ``foxglove.sdk.v1`` subprotocol; it
decodes the CDR payloads with @foxglove/rosmsg2-serialization from the schemas the bridge
advertises, parsed by @foxglove/rosmsg.  A realtime run at 100 Hz control must reach it at
the published rates, one live parameter set through the protocol must act on the node (and
an out-of-range one be refused with the node's reason); a lockstep run must drive the
protocol's time from /clock.
"""
import math
import threading
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from test_foxglove_layout import GRAPH_TOPICS

from diffbot_interception.bag.msgdefs import full_definition
from diffbot_interception.testing.foxglove_node import ensure_client, run_client, viewed_lockstep_run, wait_for_bridge
from diffbot_interception.testing.rosgraph import Listener, next_domain, start_bringup

DT_CONTROL = 0.01  # [s] 100 Hz: /odom (ros.odom_rate 0), /tracking_error, /cmd_vel
VIZ_RATE = 20.0  # [Hz] /markers (ros.viz_rate)
RATES = {'/odom': 1 / DT_CONTROL, '/cmd_vel': 1 / DT_CONTROL,
         '/tracking_error': 1 / DT_CONTROL, '/markers': VIZ_RATE}
#: received within this of the configured rate: the realtime graph itself slips on a loaded
#: 2-core machine (80 Hz of 100 seen with another test's pip install beside it)
RATE_TOLERANCE = 0.25
PASS_LOSS = 0.03  # the client gets at least 97 % of what the recorder got in the same window
#: [s] scenario, and bringup's --startup-delay: the bridge listened 2.3 s after bringup's start
#: here (7.7 s before t = 0 at a delay of 10), so at 8 the client has over 5 s to connect
DURATION, DELAY = 10.0, 8.0
HORIZON = '/error_transform.strategy.horizon'
ELSEWHERE = 0.65  # [s] the horizon another parameter client sets


@pytest.fixture(scope='module')
def node():
    return ensure_client()


@pytest.fixture(scope='module')
def realtime(node, tmp_path_factory):
    """A realtime run with the bridge and the Node client connected from before t = 0."""
    out = tmp_path_factory.mktemp('foxglove_rt') / 'run'
    domain = next_domain()
    proc = start_bringup(out, '--mode', 'realtime', '--duration', DURATION, '--startup-delay',
                         DELAY, '--foxglove', 0, '--no-figures', '--set',
                         f'scenario.dt_control={DT_CONTROL}', f'ros.viz_rate={VIZ_RATE}',
                         domain=domain)
    try:
        url = wait_for_bridge(out)
        start = yaml.safe_load((out / 'params.yaml').read_text())['/**']['ros__parameters'][
            'ros']['start_time']
        now = time.time()
        assert start - now > 1.0, f'the bridge listened only {start - now:.2f} s before t = 0'
        client = Client(node, {'url': url, 'seconds': start + DURATION + 0.5 - now,
                               'keep': list(RATES),
                               'param': {'name': HORIZON, 'value': 0.55, 'bad': -1.0,
                                         'at': start + 3.0 - now}},
                        timeout=start + DURATION + 60 - now)
        client.start()
        set_elsewhere(domain, start + 8.0)  # after the client's own sets (3 s + 6 x 0.7 s)
        client.join()
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.stop()
    assert proc.returncode == 0, stdout + stderr
    assert client.error is None, client.error
    return out, client.result, start


class Client(threading.Thread):
    """client.js in a thread, so that the test can act on the graph meanwhile."""

    def __init__(self, node, options, timeout):
        super().__init__(daemon=True)
        self.args, self.result, self.error = (node, options, timeout), None, None

    def run(self):
        try:
            self.result = run_client(*self.args)
        except BaseException as exc:  # noqa: BLE001 - re-raised by the fixture
            self.error = exc


def set_elsewhere(domain, when):
    """At epoch ``when``, set the horizon with rclpy's own parameter client (not through the
    bridge): the bridge must pass the change on to the client that watches it."""
    lis = Listener(domain)
    try:
        params = AsyncParameterClient(lis.node, 'error_transform')
        assert params.wait_for_services(30.0), 'no parameter services on error_transform'
        while time.time() < when:
            lis.spin_for(0.05)
        future = params.set_parameters([Parameter('strategy.horizon', value=ELSEWHERE)])
        end = time.monotonic() + 10.0
        while not future.done() and time.monotonic() < end:
            lis.spin_for(0.05)
        assert future.done() and future.result().results[0].successful
    finally:
        lis.close()


def test_the_sdk_subprotocol_and_every_layout_topic_with_its_ros2_schema(realtime):
    _, result, _ = realtime
    assert result['subprotocol'] == 'foxglove.sdk.v1'
    assert 'parameters' in result['serverInfo']['capabilities']
    assert result['errors'] == []  # every schema parsed, every payload decoded
    for topic, type_name in GRAPH_TOPICS.items():
        channel = result['channels'].get(topic)
        assert channel is not None, f'{topic} not advertised: {sorted(result["channels"])}'
        assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        assert channel['schemaName'] == type_name
        assert channel['schema'] == full_definition(type_name)  # as rosbag2 stores it
        assert result['counts'][topic] > 0, f'nothing received on {topic}: {result["statuses"]}'


def recorded_times(bag: Path, topic: str) -> list:
    """Log (receive) times [ms] of ``topic`` in the run's bag, read with the mcap library."""
    out = []
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as fh:
            out += [m.log_time * 1e-6 for _, _, m in make_reader(fh).iter_messages([topic])]
    return out


def test_the_client_decodes_the_graph_at_its_published_rates(realtime):
    out, result, start = realtime
    lo, hi = (start + 1.0) * 1e3, (start + DURATION - 0.5) * 1e3  # [ms] inside the scenario
    for topic, rate in RATES.items():
        times = [t for t in result['times'][topic] if lo <= t <= hi]
        measured = len(times) / ((hi - lo) * 1e-3)
        # what the graph published in that window, as the recorder beside it received it
        recorded = len([t for t in recorded_times(out / 'bag', topic) if lo <= t <= hi])
        assert len(times) >= (1 - PASS_LOSS) * recorded, \
            f'{topic}: the client got {len(times)} messages, the recorder {recorded}'
        assert abs(measured / rate - 1) <= RATE_TOLERANCE, \
            f'{topic}: {measured:.1f} Hz received ({recorded} recorded), {rate:g} Hz configured'
        if topic == '/markers':
            continue  # a MarkerArray has no header of its own
        stamps = [s for s, t in zip(result['stamps'][topic], result['times'][topic])
                  if lo <= t <= hi]
        assert all(abs(s - t * 1e-3) < 1.0 for s, t in zip(stamps, times)), \
            f'{topic}: stamps off the wall clock by more than 1 s'
    odom = result['samples']['/odom']
    assert (odom['header']['frame_id'], odom['child_frame_id']) == ('odom', 'base_link')
    assert math.hypot(odom['pose']['pose']['position']['x'],
                      odom['pose']['pose']['position']['y']) > 1.0  # on the 4 m circle
    twist = result['samples']['/cmd_vel']['twist']
    assert all(math.isfinite(twist[k][a]) for k in ('linear', 'angular') for a in 'xyz')


def _answer(result, request_id):
    found = [p for p in result['params'] if p['id'] == request_id]
    assert found, f'no parameterValues answer to {request_id}: {result["params"]}'
    return {p['name']: p['value'] for p in found[0]['parameters']}


def test_a_live_parameter_set_through_the_protocol_acts_on_the_node(realtime):
    out, result, _ = realtime
    assert _answer(result, 'get-before') == {HORIZON: 0.3}
    assert _answer(result, 'set-good') == {HORIZON: 0.55}
    assert _answer(result, 'get-after-good') == {HORIZON: 0.55}
    log = (out / 'logs' / 'composed.log').read_text()
    assert 'strategy.horizon = 0.55' in log and 'parameters applied from t =' in log
    # out of range: the node refuses it with its own reason, the value stays
    refused = [s['message'] for s in result['statuses'] if HORIZON in s['message']]
    assert refused and 'refused' in refused[0] and 'range' in refused[0], result['statuses']
    assert _answer(result, 'get-after-bad') == {HORIZON: 0.55}
    every = _answer(result, 'get-all')  # on a busy machine it may come after the set elsewhere
    assert every[HORIZON] in (0.55, ELSEWHERE) and every['/controller.controller.name'] == 'fosmc'
    assert not [n for n in every if n.startswith('/foxglove_live')]  # not the bridge's own


def test_a_change_made_elsewhere_reaches_the_client_that_watches_it(realtime):
    _, result, _ = realtime
    updates = [{p['name']: p['value'] for p in m['parameters']} for m in result['params']
               if m['id'] is None]
    assert {HORIZON: ELSEWHERE} in updates, result['params']


@pytest.mark.parametrize('how', ['--composed', '--processes'])
def test_lockstep_time_comes_from_clock(node, tmp_path, how):
    """The graph composed or as processes, the bridge a process beside it, which the plant
    waits for before step 0 (ros.wait_for_subscribers=2: the recorder and the bridge, once
    the client subscribed): the client gets the run in sim time, /clock its time."""
    out = tmp_path / 'run'
    code, stdout, stderr, result = viewed_lockstep_run(node, out, how, dt_control=DT_CONTROL)
    assert code == 0, stdout + stderr
    assert 'time' in result['serverInfo']['capabilities']
    assert result['time']['count'] > 0
    assert abs(int(result['time']['last']) * 1e-9 - 2.0) <= 0.05  # the scenario's end
    stamps = sorted(set(result['stamps']['/odom']))
    assert stamps[-1] == pytest.approx(2.0, abs=0.02), stamps[-3:]
    assert len(stamps) >= 150, len(stamps)  # of 200 steps: best effort may drop a few
