"""`mi bag record` / `mi bag play` / `mi bag info` through real processes, and bad bags.

A publisher process sends N messages on each of three project stream topics at RATE Hz plus one
latched (transient-local) plan and obstacle map published before the recorder exists; `mi bag
record` records them. The bag is read back with rosbags and with the independent mcap /
mcap-ros2-support reader (counts, CDR bytes equal to what was published, decoded values), then
replayed by `mi bag play` into the test process (count, bytes, timing).

Timing tolerances (replay at rate 1 vs the recorded receive stamps, both rmw receive times):
the median inter-message gap error within GAP_TOLERANCE and every one within GAP_OUTLIER (this
machine is shared: a process can lose the CPU for tens of ms, and such a stall spoils a few
consecutive gaps, over 5 % of them in one CI dry run), the first-to-last span within
SPAN_TOLERANCE + 2 % as the median distance of the receive times from the recorded schedule
(after the best common offset: one stall of the first or last message, up to 200 ms in CI
rehearsals, moves the span but not that); at rate 2 the same against half the recorded
schedule.
Typical figures here: gap errors 0.1-0.5 ms, span error < 1 ms.
"""

import json
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from mcap_ros2.reader import read_ros2_messages
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from support.graph import graph_session
from support.messages import filled, project_message_types

from mi_bringup.bag_io import (
    BagError,
    BagWriter,
    interface_msg_dir,
    project_typestore,
    read_info,
    read_messages,
)
from mi_bringup.conversions import message_class

N = 40
RATE = 40.0  # [Hz]
STREAMS = (('/state', 'mi_interfaces/msg/AircraftState'),
           ('/surfaces', 'mi_interfaces/msg/ControlSurfaces'),
           ('/tracking', 'mi_interfaces/msg/TrackingError'))
LATCHED = (('/plan', 'mi_interfaces/msg/MotionPlan'),
           ('/obstacles', 'mi_interfaces/msg/ObstacleArray'))
TOPICS = dict(STREAMS + LATCHED)
TOTAL = N * len(STREAMS) + len(LATCHED)
GAP_TOLERANCE = 0.005  # [s] median of the gap errors
GAP_OUTLIER = 0.05  # [s] largest gap error
SPAN_TOLERANCE = 0.02  # [s] + 2 % of the span

STREAM_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_typestore_hashes_match_the_ones_rosidl_generated():
    """rosbags' RIHS01 of each project type (from .msg text) equals ROS' own (ros2 bag play)."""
    store = project_typestore()
    for type_name in project_message_types():
        generated = json.loads((interface_msg_dir() / f'{type_name.rsplit("/", 1)[1]}.json')
                               .read_text())['type_hashes'][0]
        assert generated['type_name'] == type_name
        assert store.hash_rihs01(type_name) == generated['hash_string'], type_name


def test_bag_io_round_trip_keeps_bytes_stamps_and_qos(tmp_path):
    latched = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
                  QosTime(1, 2), QosTime(3, 4), QosLiveliness.AUTOMATIC, QosTime(5, 6), False)
    rows = [('/b', 'std_msgs/msg/String', 30, b'\x00\x01\x00\x00\x02\x00\x00\x00b\x00'),
            ('/a', 'mi_interfaces/msg/FdmStatus', 10, bytes(range(64))),
            ('/a', 'mi_interfaces/msg/FdmStatus', 20, bytes(range(1, 65)))]
    with BagWriter(tmp_path / 'bag') as writer:
        writer.add_topic('/a', 'mi_interfaces/msg/FdmStatus', [latched])
        writer.add_topic('/b', 'std_msgs/msg/String')
        for topic, _, stamp, data in rows:
            writer.write(topic, stamp, data)
    assert list(read_messages(tmp_path / 'bag')) == sorted(rows, key=lambda r: r[2])
    info = read_info(tmp_path / 'bag')
    assert (info.message_count, info.start_ns, info.duration_ns) == (3, 10, 20)
    assert {t.name: (t.count, t.offered_qos) for t in info.topics} == {
        '/a': (2, (latched,)), '/b': (1, ())}
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path / 'bag')
    with pytest.raises(BagError, match='unknown to the bag typestore'):
        BagWriter(tmp_path / 'other').add_topic('/c', 'nope_msgs/msg/Nope')


def _one_line_error(process) -> str:
    """The stderr of a failed `mi` run, checked to be one error line without a traceback."""
    assert process.returncode == 2, process.describe()
    err = process.stderr()
    assert 'Traceback' not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('mi: error: '), err
    return lines[0]


def _wait_for_file(path: Path, process, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert time.monotonic() < deadline and process.returncode is None, process.describe()
        time.sleep(0.05)


SENT_NS: dict[str, list[int]] = {}  # the recording's send times [ns] per topic


@pytest.fixture(scope='module')
def recording(tmp_path_factory):
    """(bag directory, published bytes per topic): one recording shared by the tests; the
    publisher's send times [ns, system clock] per topic in `recording_sent_ns`."""
    root = tmp_path_factory.mktemp('recording')
    bag, sent = root / 'bag', root / 'sent.jsonl'
    with graph_session(root / 'logs') as graph:
        args = [a for t, y in STREAMS for a in ('--stream', t, y)]
        args += [a for t, y in LATCHED for a in ('--latched', t, y)]
        publisher = graph.start(graph.module(
            'support.publisher', *args, '--count', str(N), '--rate', str(RATE),
            '--out', str(sent)), 'publisher')
        recorder = graph.start(graph.mi('bag', 'record', str(bag), '--topics', *TOPICS,
                                        '--max-messages', str(TOTAL)), 'recorder')
        assert recorder.wait(60) == 0, recorder.describe()
        _wait_for_file(sent, publisher)
    records = [json.loads(line) for line in sent.read_text().splitlines()]
    published = {t: [bytes.fromhex(r['hex']) for r in records if r['topic'] == t]
                 for t in TOPICS}
    SENT_NS.update({t: [r['time_ns'] for r in records if r['topic'] == t] for t in TOPICS})
    return bag, published


def _rosbags_messages(bag: Path) -> dict[str, list[tuple[int, bytes]]]:
    with Reader(bag) as reader:
        result = {c.topic: [] for c in reader.connections}
        for connection, stamp, data in reader.messages():
            result[connection.topic].append((stamp, bytes(data)))
    return result


def test_recording_holds_every_published_message_byte_for_byte(recording):
    bag, published = recording
    assert {t: len(p) for t, p in published.items()} == {
        **{t: N for t, _ in STREAMS}, **{t: 1 for t, _ in LATCHED}}
    stored = _rosbags_messages(bag)
    assert {t: [d for _, d in m] for t, m in stored.items()} == published
    with Reader(bag) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TOPICS
    stamps = np.array([s for s, _ in stored['/state']])
    sent = np.array(SENT_NS['/state'])  # taken just after each publish
    # receive-time stamps (system clock): increasing, each after the message before it was
    # sent and within a second of its own send (a loaded host delays the recorder, not the
    # stamps' meaning)
    assert np.all(np.diff(stamps) > 0)
    assert np.all(stamps[1:] > sent[:-1]) and np.all(stamps < sent + 10**9)


def test_recording_reads_back_with_mcap_ros2_support(recording):
    bag, published = recording
    (mcap_file,) = bag.glob('*.mcap')
    raw = {t: [] for t in TOPICS}
    with open(mcap_file, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == 'ros2'
        for schema, channel, message, _ in reader.iter_decoded_messages():
            assert (schema.encoding, channel.message_encoding) == ('ros2msg', 'cdr')
            raw[channel.topic].append(message.data)
    assert raw == published
    decoded = {t: [] for t in TOPICS}
    for message in read_ros2_messages(mcap_file):
        decoded[message.channel.topic].append(message.ros_msg)
    # the embedded .msg schemas decode the project's types to the values that were sent
    state = filled(message_class(TOPICS['/state']), seed=7)
    assert decoded['/state'][6].step == state.step
    assert decoded['/state'][6].surfaces.throttle == state.surfaces.throttle
    plan = filled(message_class(TOPICS['/plan']), seed=0)
    assert [s.name for s in decoded['/plan'][0].segments] == [s.name for s in plan.segments]
    assert decoded['/plan'][0].samples[1].heading == plan.samples[1].heading


def test_metadata_follows_rosbag2_kilted_conventions(recording):
    bag, _ = recording
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['message_count'] == TOTAL
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert set(topics) == set(TOPICS)
    for name, entry in topics.items():
        meta = entry['topic_metadata']
        assert meta['serialization_format'] == 'cdr'
        assert meta['type'] == TOPICS[name]
        assert meta['type_description_hash'].startswith('RIHS01_')
        (qos,) = meta['offered_qos_profiles']  # one publisher, as offered
        assert qos['reliability'] == 'reliable'
        assert qos['durability'] == ('transient_local' if name in dict(LATCHED) else 'volatile')
        # DDS discovery does not carry history/depth: rosbag2 stores them the same way
        assert (qos['history'], qos['depth']) == ('unknown', 0)
        assert qos['deadline'] == {'sec': 9223372036, 'nsec': 854775807}  # infinite
        assert qos['liveliness'] == 'automatic'


def test_info_lists_topics_types_counts_and_duration(graph, recording):
    bag, _ = recording
    process = graph.run(graph.mi('bag', 'info', str(bag)), 'info')
    assert process.returncode == 0, process.describe()
    lines = [line.split() for line in process.stdout().splitlines()]
    assert ['messages:', str(TOTAL)] in lines
    (duration,) = [float(line[1]) for line in lines if line[0] == 'duration:']
    # first to last receive stamp over every topic (the latched messages may come well before
    # the streams on a loaded machine: the span is the bag's, not the publisher's rate)
    stamps = [stamp for messages in _rosbags_messages(bag).values() for stamp, _ in messages]
    assert duration == pytest.approx((max(stamps) - min(stamps)) / 1e9, abs=1e-3)
    assert duration >= (N - 1) / RATE - 0.1
    listed = {(line[0], line[1], int(line[2])) for line in lines if line[0] in TOPICS}
    assert listed == {(t, y, N if t in dict(STREAMS) else 1) for t, y in TOPICS.items()}


def _play(graph, bag: Path, topics, *args: str):
    """Run `mi bag play` into test subscriptions; {topic: [(bytes, receive_ns)]}."""
    received = {t: graph.collect(t, message_class(TOPICS[t]),
                                 LATCHED_QOS if t in dict(LATCHED) else STREAM_QOS, raw=True)
                for t in topics}
    player = graph.start(graph.mi('bag', 'play', str(bag), '--topics', *topics, '--wait', '20',
                                  *args), 'player')
    for topic in topics:
        graph.wait_for_match(received[topic])
    return player, received


def _span(stamps_ns) -> float:
    return (stamps_ns[-1] - stamps_ns[0]) / 1e9


def _schedule_error(replayed_ns, recorded_ns, rate: float) -> float:
    """Median distance [s] of the replayed receive times from the recorded ones scaled by
    1 / rate, after the best common offset: a drift or a wrong rate moves most messages, a
    stall of one process a few (a 200 ms one on the first or last message failed a span
    check in a CI rehearsal)."""
    offset = np.asarray(replayed_ns, float) - np.asarray(recorded_ns, float) / rate
    return float(np.median(np.abs(offset - np.median(offset)))) / 1e9


def test_play_replays_every_message_byte_for_byte_with_recorded_timing(graph, recording):
    bag, published = recording
    player, received = _play(graph, bag, list(TOPICS))
    graph.spin_until(lambda: all(len(received[t]) == len(published[t]) for t in TOPICS), 30,
                     'every recorded message')
    assert player.wait(10) == 0, player.describe()
    graph.spin_for(0.2)  # nothing beyond the recording arrives
    assert {t: [bytes(m) for m, _ in r] for t, r in received.items()} == published

    recorded = np.array([s for s, _ in _rosbags_messages(bag)['/state']])
    replayed = np.array([s for _, s in received['/state']])
    gap_error = np.abs(np.diff(replayed) - np.diff(recorded)) / 1e9
    assert np.median(gap_error) < GAP_TOLERANCE, gap_error
    assert gap_error.max() < GAP_OUTLIER, gap_error
    span = _span(recorded)
    assert _schedule_error(replayed, recorded, 1.0) < SPAN_TOLERANCE + 0.02 * span


def test_play_rate_two_halves_the_duration_and_clock_carries_bag_time(graph, recording):
    bag, published = recording
    clock = graph.collect('/clock', Clock, QoSProfile(depth=1000))
    player, received = _play(graph, bag, ['/state'], '--rate', '2', '--clock')
    graph.wait_for_match(clock)
    graph.spin_until(lambda: len(received['/state']) == N, 30, 'every /state message')
    assert player.wait(10) == 0, player.describe()
    assert [bytes(m) for m, _ in received['/state']] == published['/state']
    recorded = np.array([s for s, _ in _rosbags_messages(bag)['/state']])
    replayed = np.array([s for _, s in received['/state']])
    span = _span(recorded) / 2
    assert _schedule_error(replayed, recorded, 2.0) < SPAN_TOLERANCE + 0.02 * span
    def bag_ns(message) -> int:
        return message.clock.sec * 10**9 + message.clock.nanosec

    # the player exits once /clock is acknowledged; its callbacks here may still be queued
    graph.spin_until(lambda: clock and bag_ns(clock[-1][0]) == recorded[-1], 10,
                     'the clock at the last message')
    bag_times = np.array([bag_ns(m) for m, _ in clock])
    assert np.all(np.diff(bag_times) >= 0)
    with Reader(bag) as reader:
        bag_start = reader.start_time  # the clock starts at the bag's first message (any topic)
    assert bag_start <= bag_times[0] <= recorded[0] and bag_times[-1] == recorded[-1]
    assert len(bag_times) > 0.5 * 100 * span  # 100 Hz clock while playing


def test_play_loop_starts_over_until_interrupted(graph, recording):
    bag, published = recording
    player, received = _play(graph, bag, ['/state'], '--rate', '4', '--loop')
    graph.spin_until(lambda: len(received['/state']) >= N + 5, 30, 'a second pass')
    assert player.stop(sig=signal.SIGINT) == 0, player.describe()
    payloads = [bytes(m) for m, _ in received['/state']]
    assert payloads[:N] == published['/state']
    assert payloads[N:N + 5] == published['/state'][:5]


@pytest.mark.parametrize('stop_signal', [signal.SIGINT, signal.SIGTERM])
def test_recorder_closes_a_readable_bag_on_signal(graph, tmp_path, stop_signal):
    bag = tmp_path / 'bag'
    recorder = graph.start(graph.mi('bag', 'record', str(bag), '--all'), 'recorder')
    publisher = graph.node.create_publisher(String, '/ping', 100)
    graph.wait_for_subscribers('/ping')
    for k in range(20):
        publisher.publish(String(data=f'ping {k}'))
    assert publisher.wait_for_all_acked()
    assert recorder.stop(sig=stop_signal) == 0, recorder.describe()
    stored = _rosbags_messages(bag)
    assert list(stored) == ['/ping']  # --all leaves /rosout and /parameter_events out
    # rmw pads what it sends, so compare contents here (the exact bytes are checked above)
    assert [deserialize_message(d, String).data for _, d in stored['/ping']] == [
        f'ping {k}' for k in range(20)]


def test_record_refuses_an_existing_directory_unless_overwrite(graph, tmp_path, recording):
    bag = tmp_path / 'bag'
    shutil.copytree(recording[0], bag)
    before = sorted((p.name, p.stat().st_size) for p in bag.iterdir())
    refused = graph.run(graph.mi('bag', 'record', str(bag), '--all', '--duration', '0.5'),
                        'refused')
    assert str(bag) in _one_line_error(refused)
    assert sorted((p.name, p.stat().st_size) for p in bag.iterdir()) == before

    replaced = graph.run(graph.mi('bag', 'record', str(bag), '--all', '--duration', '0.5',
                                  '--overwrite'), 'overwrite')
    assert replaced.returncode == 0, replaced.describe()
    assert _rosbags_messages(bag) == {}

    (bag / 'notes.txt').write_text('not part of a bag')
    foreign = graph.run(graph.mi('bag', 'record', str(bag), '--all', '--overwrite'), 'foreign')
    assert 'does not look like a bag directory' in _one_line_error(foreign)
    assert (bag / 'notes.txt').exists()


def _truncate(bag: Path) -> None:
    (mcap_file,) = bag.glob('*.mcap')
    data = mcap_file.read_bytes()
    mcap_file.write_bytes(data[:len(data) // 2])


def _garbage(bag: Path) -> None:
    (mcap_file,) = bag.glob('*.mcap')
    mcap_file.write_bytes(np.random.default_rng(3).bytes(mcap_file.stat().st_size))


def _wrong_storage(bag: Path) -> None:
    path = bag / 'metadata.yaml'
    path.write_text(path.read_text().replace('storage_identifier: mcap',
                                             'storage_identifier: sqlite3'))


DAMAGE = {
    'truncated mcap': (_truncate, 'cannot read bag'),
    'missing metadata.yaml': (lambda bag: (bag / 'metadata.yaml').unlink(), 'no metadata.yaml'),
    'garbage mcap': (_garbage, 'cannot read bag'),
    'wrong storage': (_wrong_storage, "storage 'sqlite3'"),
    'garbage metadata.yaml': (lambda bag: (bag / 'metadata.yaml').write_text('[: x'),
                              'unreadable metadata.yaml'),
}


@pytest.mark.parametrize('command', ['info', 'play'])
@pytest.mark.parametrize('damage', list(DAMAGE))
def test_damaged_bag_gives_one_line_error(graph, tmp_path, recording, damage, command):
    bag = tmp_path / 'bag'
    shutil.copytree(recording[0], bag)
    mutate, expected = DAMAGE[damage]
    mutate(bag)
    process = graph.run(graph.mi('bag', command, str(bag)), command)
    line = _one_line_error(process)
    assert expected in line and str(bag) in line


def test_play_of_a_topic_not_in_the_bag_gives_one_line_error(graph, recording):
    process = graph.run(graph.mi('bag', 'play', str(recording[0]), '--topics', '/nope'), 'play')
    assert 'has no topic /nope' in _one_line_error(process)
