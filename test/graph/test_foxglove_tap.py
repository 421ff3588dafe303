"""``bringup --foxglove`` on a composed graph: the view fed by the recorder's stream.

The composed process (the default in simulation) hands what its recorder records to a bridge
process of its own through a pipe (:mod:`diffbot_interception.foxglove.tap`, ``.feed``), not
to a second DDS reader per topic; the bridge process prints into ``logs/composed.log``.  The
independent Node client (@foxglove/ws-protocol, diffbot_interception/testing/foxglove_client/)
must see every topic of the bag as a channel with the schema the bag stores, get every /odom
the bag holds, a latched topic once it subscribes, and a topic that appears while running.
"""
import threading
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader

from diffbot_interception.testing.foxglove_node import (
    bridge_stats,
    ensure_client,
    run_client,
    viewed_lockstep_run,
    wait_for_bridge,
)
from diffbot_interception.testing.rosgraph import Listener, next_domain, start_bringup

DT_CONTROL = 0.01  # [s]
LATE = '/late_topic'  # published by the test while the graph runs


@pytest.fixture(scope='module')
def node():
    return ensure_client()


def bag_summary(bag: Path) -> tuple[dict, dict]:
    """``({topic: (encoding, schema name, schema text)}, {topic: [log times]})`` of the bag,
    read with the mcap library."""
    channels, times = {}, {}
    for path in sorted(bag.glob('*.mcap')):
        with open(path, 'rb') as fh:
            for schema, channel, message in make_reader(fh).iter_messages():
                channels[channel.topic] = (channel.message_encoding, schema.name,
                                           schema.data.decode())
                times.setdefault(channel.topic, []).append(message.log_time)
    return channels, times


def test_a_lockstep_run_is_served_from_the_recorders_stream_as_recorded(node, tmp_path):
    out = tmp_path / 'run'
    code, stdout, stderr, result = viewed_lockstep_run(node, out, dt_control=DT_CONTROL)
    assert code == 0, stdout + stderr
    assert not (out / 'logs' / 'foxglove.log').exists()  # not foxglove_live's own readers
    assert 'fed by its recorder' in bridge_stats(out)
    assert 'dropped 0' in (out / 'logs' / 'composed.log').read_text()
    assert result['errors'] == []
    recorded, times = bag_summary(out / 'bag')
    assert set(result['channels']) == set(recorded)  # every recorded topic, nothing else
    for topic, (encoding, name, text) in recorded.items():
        ch = result['channels'][topic]
        assert (ch['encoding'], ch['schemaEncoding'], ch['schemaName'], ch['schema']) == \
            (encoding, 'ros2msg', name, text), topic
    # nothing is lost between the recorder and the client here: every step of /odom
    stamps = sorted(set(result['stamps']['/odom']))
    assert len(stamps) == len(times['/odom']), (len(stamps), len(times['/odom']))
    assert result['counts']['/reference_path'] >= 1  # latched, published before the client
    assert result['time']['count'] > 0
    assert abs(int(result['time']['last']) * 1e-9 - 2.0) <= 0.05  # /clock: the scenario's end


def publish_late(domain: int, at: float, until: float) -> None:
    """From epoch ``at`` to ``until``, publish std_msgs/String on LATE at 10 Hz."""
    from std_msgs.msg import String
    with Listener(domain, 'late_publisher') as lis:
        pub = lis.node.create_publisher(String, LATE, 10)
        while time.time() < at:
            time.sleep(0.05)
        while time.time() < until:
            pub.publish(String(data='late'))
            lis.spin_for(0.1)


def test_a_topic_that_appears_while_running_is_advertised_and_served(node, tmp_path):
    out, domain = tmp_path / 'run', next_domain()
    proc = start_bringup(out, '--mode', 'realtime', '--duration', 6.0, '--startup-delay', 4.0,
                         '--foxglove', 0, '--no-figures', '--set',
                         f'scenario.dt_control={DT_CONTROL}', domain=domain)
    try:
        url = wait_for_bridge(out)
        now = time.time()
        late = threading.Thread(target=publish_late, args=(domain, now + 3.0, now + 8.0),
                                daemon=True)
        late.start()
        result = run_client(node, {'url': url, 'seconds': 10.0, 'keep': [LATE]}, timeout=60)
        late.join(20)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        proc.stop()
    assert proc.returncode == 0, stdout + stderr
    channel = result['channels'].get(LATE)
    assert channel is not None, sorted(result['channels'])
    assert channel['schemaName'] == 'std_msgs/msg/String'
    assert result['counts'][LATE] > 0
    assert result['samples'][LATE] == {'data': 'late'}
