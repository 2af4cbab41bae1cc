"""
Bags: recording over the real middleware, reading both storages, metrics, bad bags.

The analysis is checked on bags this test writes itself with rosbags (not with the recorder):
a run on the sphere of radius 2 m along the great circle through the north pole, whose final
error, off-surface residual, torques, margin and gaps are known in closed form here.
"""

import json
import math
import os
from pathlib import Path
import time

from bag_builders import header, odometry, pose, topic_writer, TS, vector3
from conftest import ROS_TEST_ENV  # noqa: F401 - conftest sets the network env first
import numpy as np
import pytest
from rolling_disk_ros.cli.main import main
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
import yaml

CONFIG = Path(__file__).parent.parent / 'config'
R = 2.0
#: The last odometry stops this far [rad of central angle] short of the goal.
SHORTFALL = 1e-3
#: One recorded pose lies this far [m] off the sphere, radially.
OFFSET = 2.5e-3
ODOM_PERIOD_NS = 10_000_000
GAP_NS = 60_000_000
START_NS = 1_700_000_000_000_000_000
PEAK_TORQUE = (1.25, -0.4)
MIN_MARGIN = 0.35
TIGHT = 1e-12


def _pose(theta, radial=R):
    """Pose on the great circle x = R (sin t, 0, cos t): frame = rotation about y by t."""
    return pose((radial * math.sin(theta), 0.0, radial * math.cos(theta)),
                (0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)))


def write_synthetic_bag(path, storage, surface_in_topic, namespaces=('',), sim_rate=None):
    """
    Write the known run (once per namespace); return the expected metrics, computed here.

    With ``sim_rate`` the header stamps are sim time from 0 (the first odometry at exactly 0)
    and the receive times run on the system clock, ``sim_rate`` times slower.
    """
    thetas = np.linspace(0.0, math.pi / 2 - SHORTFALL, 201)
    origin = 0 if sim_rate else START_NS
    stamps = origin + ODOM_PERIOD_NS * np.arange(len(thetas))
    stamps[100:] += GAP_NS  # one gap of 70 ms between samples 99 and 100
    off_surface = 50
    with Writer(path, version=9, storage_plugin=storage) as writer:
        if not surface_in_topic:
            writer.set_custom_data('rolling_disk_ros.surface', json.dumps(
                {'kind': 'sphere', 'radius': R, 'center': [0.0, 0.0, 0.0]}))
        topics = (('odom', 'nav_msgs/msg/Odometry'),
                  ('goal_pose', 'geometry_msgs/msg/PoseStamped'),
                  ('cmd_accel', 'geometry_msgs/msg/AccelStamped'),
                  ('effort_controller/commands', 'std_msgs/msg/Float64MultiArray'),
                  ('adhesion_margin', 'std_msgs/msg/Float64'),
                  ('surface_description', 'std_msgs/msg/String'))
        puts = [topic_writer(writer, topics, ns) for ns in namespaces]

        def put(name, stamp, msg):
            receive = int(stamp) if sim_rate is None else START_NS + int(stamp) // sim_rate
            for put_in_namespace in puts:
                put_in_namespace(name, receive, msg)

        if surface_in_topic:
            put('surface_description', origin, TS.types['std_msgs/msg/String'](
                data=json.dumps({'kind': 'sphere', 'radius': R, 'center': [0.0, 0.0, 0.0]})))
        goal = TS.types['geometry_msgs/msg/PoseStamped'](
            header=header(origin), pose=_pose(math.pi / 2))
        put('goal_pose', origin, goal)
        accel = TS.types['geometry_msgs/msg/AccelStamped']
        for k, (u1, u2) in enumerate(((1.0, 0.0), (-1.0, 0.0), (0.0, 0.0))):
            stamp = int(stamps[0]) + k * 500_000_000
            put('cmd_accel', stamp, accel(header=header(stamp, 'base_link'),
                                          accel=TS.types['geometry_msgs/msg/Accel'](
                                              linear=vector3(), angular=vector3(y=u1, z=u2))))
        for k, (theta, stamp) in enumerate(zip(thetas, stamps)):
            radial = R + OFFSET if k == off_surface else R
            put('odom', stamp, odometry(stamp, _pose(theta, radial), linear=(0.1, 0.0, 0.0)))
            scale = math.sin(math.pi * k / (len(thetas) - 1))
            put('effort_controller/commands', stamp, TS.types['std_msgs/msg/Float64MultiArray'](
                layout=TS.types['std_msgs/msg/MultiArrayLayout'](dim=[], data_offset=0),
                data=np.array([PEAK_TORQUE[0] * scale, PEAK_TORQUE[1] * scale])))
            put('adhesion_margin', stamp, TS.types['std_msgs/msg/Float64'](
                data=MIN_MARGIN + (theta - 0.7) ** 2))
    final = np.array([R * math.sin(thetas[-1]), 0.0, R * math.cos(thetas[-1])])
    return {
        'position_error_m': float(np.linalg.norm(final - np.array([R, 0.0, 0.0]))),
        'chord': 2 * R * math.sin(SHORTFALL / 2),
        'heading_error_rad': SHORTFALL,
        'max_distance_m': OFFSET,
        'peak_torques': [PEAK_TORQUE[0] * math.sin(math.pi * 100 / 200),
                         abs(PEAK_TORQUE[1])],
        'min_margin': MIN_MARGIN + min((t - 0.7) ** 2 for t in thetas),
        'odom_count': len(thetas),
        'largest_gap_s': (ODOM_PERIOD_NS + GAP_NS) / 1e9,
        'odom_rate_hz': (len(thetas) - 1) / ((stamps[-1] - stamps[0]) / 1e9) * (sim_rate or 1),
        'receive_gap_s': (ODOM_PERIOD_NS + GAP_NS) / 1e9 / (sim_rate or 1),
    }


@pytest.mark.parametrize('storage,surface_in_topic', [
    (StoragePlugin.MCAP, True), (StoragePlugin.SQLITE3, False)], ids=['mcap', 'sqlite3'])
def test_analysis_of_independent_bag(tmp_path, capsys, storage, surface_in_topic):
    bag = tmp_path / 'run'
    expected = write_synthetic_bag(bag, storage, surface_in_topic)
    assert main(['analyze', str(bag), '--out', str(tmp_path / 'out'), '--json']) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['storage'] == storage.name.lower()
    assert metrics['bag_version'] == 9
    assert metrics['surface'] == {'kind': 'sphere', 'radius': R, 'center': [0.0, 0.0, 0.0]}
    assert metrics['position_error_m'] == pytest.approx(expected['chord'], rel=1e-9)
    assert metrics['position_error_m'] == pytest.approx(expected['position_error_m'], rel=1e-9)
    assert metrics['heading_error_rad'] == pytest.approx(expected['heading_error_rad'], rel=1e-6)
    assert metrics['residuals']['max_distance_m'] == pytest.approx(OFFSET, rel=1e-9)
    assert metrics['residuals']['max_heading_normal'] < TIGHT
    assert metrics['residuals']['max_heading_norm'] < TIGHT
    assert metrics['residuals']['max_frame_normal_angle_rad'] < 1e-7
    assert list(metrics['peak_torques'].values()) == pytest.approx(expected['peak_torques'])
    assert metrics['min_adhesion_margin'] == pytest.approx(expected['min_margin'])
    odom = metrics['topics']['/odom']
    assert odom['count'] == expected['odom_count']
    assert odom['largest_gap_s'] == pytest.approx(expected['largest_gap_s'], abs=1e-9)
    assert odom['rate_hz'] == pytest.approx(expected['odom_rate_hz'], rel=1e-9)
    assert metrics['final']['time_s'] == pytest.approx(
        (200 * ODOM_PERIOD_NS + GAP_NS) / 1e9, abs=1e-9)
    pngs = sorted(p.name for p in (tmp_path / 'out').glob('*.png'))
    assert {'position.png', 'frame.png', 'inputs_rates.png', 'path3d.png', 'torques.png',
            'adhesion.png'} <= set(pngs)
    assert json.loads((tmp_path / 'out' / 'metrics.json').read_text()) == metrics


def _analyze_error(capsys, path):
    code = main(['analyze', str(path), '--json'])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize('storage', [StoragePlugin.MCAP, StoragePlugin.SQLITE3],
                         ids=['mcap', 'sqlite3'])
def test_truncated_bag_is_a_clean_error(tmp_path, capsys, storage):
    bag = tmp_path / 'run'
    write_synthetic_bag(bag, storage, True)
    storage_file = next(p for p in bag.iterdir() if p.suffix in ('.mcap', '.db3'))
    data = storage_file.read_bytes()
    storage_file.write_bytes(data[:len(data) // 2])
    code, out, err = _analyze_error(capsys, bag)
    assert code == 2
    assert out == ''
    assert len(err.strip().splitlines()) == 1, err
    assert 'Traceback' not in err and str(bag) in err


def test_missing_unclosed_and_foreign_bags(tmp_path, capsys):
    code, _, err = _analyze_error(capsys, tmp_path / 'nothing')
    assert code == 2 and 'no such bag' in err
    unclosed = tmp_path / 'unclosed'
    unclosed.mkdir()
    (unclosed / 'unclosed_0.mcap').write_bytes(b'\x89MCAP0\r\n')
    code, _, err = _analyze_error(capsys, unclosed)
    assert code == 2 and 'not closed' in err and len(err.strip().splitlines()) == 1
    foreign = tmp_path / 'notes.txt'
    foreign.write_text('hello')
    code, _, err = _analyze_error(capsys, foreign)
    assert code == 2 and 'not a rosbag2 bag' in err
    ros1 = tmp_path / 'old.bag'
    ros1.write_bytes(b'#ROSBAG V2.0\n')
    code, _, err = _analyze_error(capsys, ros1)
    assert code == 2 and 'ROS 1' in err
    no_odom = tmp_path / 'no_odom'
    with Writer(no_odom, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=TS)
        message = TS.types['std_msgs/msg/String'](data='x')
        writer.write(conn, 1, TS.serialize_cdr(message, 'std_msgs/msg/String'))
    code, _, err = _analyze_error(capsys, no_odom)
    assert code == 2 and 'no nav_msgs/Odometry' in err


#: Messages and rate of the recorder round trip.
ROUND_TRIP_MESSAGES = 2000
ROUND_TRIP_RATE = 1000.0
#: Generous waits [s] on a busy machine.
DISCOVERY_TIMEOUT = 30.0


@pytest.mark.ros
def test_record_then_analyze_round_trip(tmp_path, start_executable, capsys):
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from std_msgs.msg import String

    bag = tmp_path / 'recorded'
    recorder = start_executable('rolling-disk', 'record', '-o', str(bag), '--params-file',
                                str(Path(__file__).parent.parent / 'config' / 'sphere.yaml'))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('round_trip_publisher', context=context)
    try:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        surface_pub = node.create_publisher(String, 'surface_description', latched)
        surface_pub.publish(String(data=json.dumps({'kind': 'sphere', 'radius': 3.0})))
        odom_pub = node.create_publisher(Odometry, 'odom', 10)
        goal_pub = node.create_publisher(PoseStamped, 'goal_pose', 10)
        deadline = time.monotonic() + DISCOVERY_TIMEOUT
        while (odom_pub.get_subscription_count() < 1 or goal_pub.get_subscription_count() < 1
               or surface_pub.get_subscription_count() < 1):
            assert time.monotonic() < deadline and recorder.poll() is None, recorder.describe()
            time.sleep(0.05)
        goal = PoseStamped()
        goal.header.frame_id = 'odom'
        goal.pose.position.z = 3.0
        goal.pose.orientation.w = 1.0
        goal_pub.publish(goal)
        msg = Odometry()
        msg.header.frame_id = 'odom'
        msg.pose.pose.orientation.w = 1.0
        start = time.perf_counter()
        for i in range(ROUND_TRIP_MESSAGES):
            msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i // 1000, (i % 1000) * 10**6
            msg.pose.pose.position.x = float(i) * 1e-3
            msg.pose.pose.position.z = 3.0
            odom_pub.publish(msg)
            target = start + (i + 1) / ROUND_TRIP_RATE
            while time.perf_counter() < target:
                pass
        # Reliable delivery: once every sample is acknowledged, the recorder has it queued.
        assert odom_pub.wait_for_all_acked(rclpy.duration.Duration(seconds=DISCOVERY_TIMEOUT))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    assert recorder.stop(timeout=30.0) == 0, recorder.describe()

    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        xs = [reader.deserialize(raw, c.msgtype).pose.pose.position.x
              for c, _, raw in reader.messages([c for c in reader.connections
                                                if c.topic == '/odom'])]
    assert counts['/odom'] == ROUND_TRIP_MESSAGES
    assert counts['/goal_pose'] == 1 and counts['/surface_description'] == 1
    assert np.allclose(sorted(xs), np.arange(ROUND_TRIP_MESSAGES) * 1e-3, rtol=0, atol=1e-15)
    metadata = (bag / 'metadata.yaml').read_text()
    assert 'version: 9' in metadata and 'storage_identifier: mcap' in metadata
    assert 'RIHS01_' in metadata and 'reliability: reliable' in metadata
    assert 'rolling_disk_ros.surface' in metadata

    capsys.readouterr()
    assert main(['analyze', str(bag), '--json', '--out', str(tmp_path / 'figs')]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['topics']['/odom']['count'] == ROUND_TRIP_MESSAGES
    assert metrics['surface']['radius'] == 3.0  # the latched topic wins over the metadata
    last = (ROUND_TRIP_MESSAGES - 1) * 1e-3
    assert metrics['position_error_m'] == pytest.approx(last, rel=1e-12)
    assert metrics['residuals']['max_distance_m'] == pytest.approx(
        math.hypot(last, 3.0) - 3.0, rel=1e-9)


MCAP_MAGIC = b'\x89MCAP0\r\n'
#: Odometry messages of the crash and signal tests, and their rate [Hz].
CRASH_MESSAGES = 300
CRASH_RATE = 100.0
#: Published after the flushed ones, just before SIGKILL: at most these can be lost.
CRASH_UNFLUSHED = 50


def _odometry_publisher(node):
    from nav_msgs.msg import Odometry
    publisher = node.create_publisher(Odometry, 'odom', 10)
    msg = Odometry()
    msg.header.frame_id = 'odom'
    msg.pose.pose.orientation.w = 1.0
    msg.pose.pose.position.z = 2.0

    def publish(numbers, rate=CRASH_RATE):
        start = time.perf_counter()
        for k, i in enumerate(numbers):
            msg.header.stamp.sec, msg.header.stamp.nanosec = 100 + i // 100, (i % 100) * 10**7
            msg.pose.pose.position.x = float(i)
            publisher.publish(msg)
            while time.perf_counter() < start + (k + 1) / rate:
                pass
    return publisher, publish


def _wait_matched(publisher, processes, count=1):
    deadline = time.monotonic() + DISCOVERY_TIMEOUT
    while publisher.get_subscription_count() < count:
        for process in processes:
            assert time.monotonic() < deadline and process.poll() is None, process.describe()
        time.sleep(0.05)


def _recorded_numbers(bag):
    """Odometry numbers (position.x) in a closed bag, read with rosbags' AnyReader."""
    with AnyReader([bag]) as reader:
        odom = [c for c in reader.connections if c.topic == '/odom']
        return sorted(int(reader.deserialize(raw, c.msgtype).pose.pose.position.x)
                      for c, _, raw in reader.messages(odom))


@pytest.mark.ros
@pytest.mark.parametrize('sig', ['SIGINT', 'SIGTERM'])
def test_record_stops_on_a_signal_with_the_bag_closed(tmp_path, start_executable, sig):
    import signal

    import rclpy
    bag = tmp_path / 'stopped'
    recorder = start_executable('rolling-disk', 'record', '-o', str(bag), 'odom')
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('signal_publisher', context=context)
    try:
        publisher, publish = _odometry_publisher(node)
        _wait_matched(publisher, [recorder])
        publish(range(CRASH_MESSAGES // 3))
        assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=DISCOVERY_TIMEOUT))
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    recorder.popen.send_signal(getattr(signal, sig))
    assert recorder.popen.wait(DISCOVERY_TIMEOUT) == 0, recorder.describe()
    assert 'Traceback' not in recorder.stderr(), recorder.describe()
    assert (bag / 'stopped.mcap').read_bytes()[-8:] == MCAP_MAGIC  # footer written
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['files'][0]['path'] == 'stopped.mcap'
    assert metadata['message_count'] == CRASH_MESSAGES // 3
    assert _recorded_numbers(bag) == list(range(CRASH_MESSAGES // 3))


@pytest.mark.ros
def test_record_stops_after_its_duration(tmp_path, start_executable):
    start = time.monotonic()
    timed = start_executable('rolling-disk', 'record', '-o', str(tmp_path / 'timed'),
                             'nobody_publishes_this', '--duration', '1.0')
    assert timed.popen.wait(DISCOVERY_TIMEOUT) == 0, timed.describe()
    assert time.monotonic() - start >= 1.0
    metadata = yaml.safe_load((tmp_path / 'timed' / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    assert metadata['message_count'] == 0 and metadata['topics_with_message_count'] == []
    assert metadata['files'][0]['path'] == 'timed.mcap'


@pytest.mark.ros
@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_killed_recorder_bag_is_recovered(tmp_path, start_executable, capsys, storage):
    """SIGKILL: every message flushed before the kill is read back, in order, without holes."""
    import signal

    import rclpy
    from rolling_disk_ros.bags.reader import open_bag

    bag = tmp_path / 'killed'
    recorder = start_executable('rolling-disk', 'record', '-o', str(bag), 'odom',
                                '--storage', storage,
                                '--params-file', str(CONFIG / 'sphere.yaml'))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('crash_publisher', context=context)
    try:
        publisher, publish = _odometry_publisher(node)
        _wait_matched(publisher, [recorder])
        publish(range(CRASH_MESSAGES))
        assert publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=DISCOVERY_TIMEOUT))
        # The recorder flushes every second: wait until the file holds them all.
        deadline = time.monotonic() + DISCOVERY_TIMEOUT
        while True:
            with open_bag(bag) as reader:
                if reader.message_count >= CRASH_MESSAGES:
                    break
            assert time.monotonic() < deadline and recorder.poll() is None, recorder.describe()
            time.sleep(0.2)
        publish(range(CRASH_MESSAGES, CRASH_MESSAGES + CRASH_UNFLUSHED))
        os.killpg(recorder.popen.pid, signal.SIGKILL)
        assert recorder.popen.wait(DISCOVERY_TIMEOUT) == -signal.SIGKILL
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    mcap = bag / 'killed.mcap'
    if storage == 'mcap':
        assert mcap.read_bytes()[-8:] != MCAP_MAGIC  # no footer: the writer never closed it
    early = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert early['files'] == [] and early['message_count'] == 0

    with open_bag(bag) as reader:
        assert reader.storage == storage and not reader.closed
        numbers = [int(m.pose.pose.position.x) for _, _, m in reader.messages(['/odom'])]
        assert reader.message_count == len(numbers)
        if storage == 'mcap':
            assert reader.recovery.messages == len(numbers)
    assert CRASH_MESSAGES <= len(numbers) <= CRASH_MESSAGES + CRASH_UNFLUSHED
    assert numbers == list(range(len(numbers)))
    capsys.readouterr()
    assert main(['analyze', str(bag), '--json', '--out', str(tmp_path / 'figs')]) == 0
    captured = capsys.readouterr()
    metrics = json.loads(captured.out)
    assert metrics['topics']['/odom']['count'] == len(numbers)
    assert 'was not closed' in captured.err and len(captured.err.strip().splitlines()) == 1
    if storage == 'mcap':
        assert 'recovered' in captured.err
        assert metrics['recovered']['messages'] == len(numbers)
    # The surface came from the early metadata.yaml (sphere.yaml: radius 2, centred).
    assert metrics['surface_source'] == 'bag metadata'
    assert metrics['surface'] == {'kind': 'sphere', 'radius': 2.0, 'center': [0.0, 0.0, 0.0]}
    last = len(numbers) - 1.0
    assert metrics['final']['position'] == [last, 0.0, 2.0]
    if storage == 'mcap':
        assert mcap.read_bytes()[-8:] != MCAP_MAGIC  # reading did not touch the recording


CHUNKS = 10
PER_CHUNK = 100


def _chunked_bag(path, compressed=False):
    """Write CHUNKS chunks of PER_CHUNK numbered strings; return the file size after each."""
    from rosbags.rosbag2 import CompressionFormat, CompressionMode
    message = TS.types['std_msgs/msg/String']
    sizes = []
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compressed:  # zstd chunks, as ros2 bag record --compression-mode storage
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    connection = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=TS)
    storage = writer.storage
    for i in range(CHUNKS * PER_CHUNK):
        writer.write(connection, START_NS + i, TS.serialize_cdr(message(data=str(i)),
                                                                'std_msgs/msg/String'))
        if (i + 1) % PER_CHUNK == 0:
            storage.close_chunk()
            storage.bio.flush()
            sizes.append((path / f'{path.name}.mcap').stat().st_size)
    writer.close()
    return sizes


@pytest.mark.parametrize('where', ['mid_chunk', 'chunk_boundary', 'closed_without_metadata',
                                   'mid_compressed_chunk'])
def test_cut_recording_yields_every_message_of_its_complete_chunks(tmp_path, where):
    from rolling_disk_ros.bags.reader import open_bag

    bag = tmp_path / 'cut'
    sizes = _chunked_bag(bag, compressed=where == 'mid_compressed_chunk')
    where = where.replace('compressed_', '')
    mcap = bag / 'cut.mcap'
    data = mcap.read_bytes()
    (bag / 'metadata.yaml').unlink()
    complete = {'mid_chunk': 3, 'chunk_boundary': 7, 'closed_without_metadata': CHUNKS}[where]
    # The 4th chunk record starts where the file ended after 3 chunks (MCAP record: opcode
    # 0x06, uint64 length, body); cut it in its middle, or cut after 7 chunks, or not at all.
    assert data[sizes[2]] == 0x06
    middle = sizes[2] + 9 + int.from_bytes(data[sizes[2] + 1:sizes[2] + 9], 'little') // 2
    cut = {'mid_chunk': middle, 'chunk_boundary': sizes[6]}.get(where)
    mcap.write_bytes(data[:cut])
    with open_bag(bag) as reader:
        texts = [m.data for _, _, m in reader.messages()]
        recovery = reader.recovery
    assert texts == [str(i) for i in range(complete * PER_CHUNK)]
    assert recovery.messages == complete * PER_CHUNK and recovery.chunks == complete
    assert recovery.lost_bytes == (cut - sizes[2] if where == 'mid_chunk' else 0)
    if where == 'closed_without_metadata':  # the closed file alone needs no recovery
        with open_bag(mcap) as reader:
            assert reader.recovery is None and reader.closed
            assert reader.message_count == CHUNKS * PER_CHUNK


def test_unrecoverable_recordings_are_one_line_errors(tmp_path, capsys):
    bag = tmp_path / 'header_only'
    bag.mkdir()
    (bag / 'header_only.mcap').write_bytes(MCAP_MAGIC + b'\x01\x40')
    code, out, err = _analyze_error(capsys, bag)
    assert code == 2 and out == ''
    assert 'not closed' in err and 'nothing is recoverable' in err
    assert len(err.strip().splitlines()) == 1 and 'Traceback' not in err
    other = tmp_path / 'other'
    other.mkdir()
    (other / 'other.mcap').write_bytes(b'PK\x03\x04 not an mcap file at all')
    code, _, err = _analyze_error(capsys, other)
    assert code == 2 and 'not an MCAP file' in err and len(err.strip().splitlines()) == 1


def test_several_robots_need_a_namespace(tmp_path, capsys):
    bag = tmp_path / 'two'
    expected = write_synthetic_bag(bag, StoragePlugin.MCAP, True, ('/robot1', '/robot2'))
    code, _, err = _analyze_error(capsys, bag)
    assert code == 2 and '/robot1/odom' in err and '--namespace' in err
    assert main(['analyze', str(bag), '--json', '--namespace', 'robot2', '--out',
                 str(tmp_path / 'out')]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['namespace'] == '/robot2'
    assert metrics['position_error_m'] == pytest.approx(expected['chord'], rel=1e-9)
    assert metrics['residuals']['max_distance_m'] == pytest.approx(OFFSET, rel=1e-9)


def test_sim_time_bag_recorded_on_the_system_clock(tmp_path, capsys):
    """Sim-time stamps from 0, receive times 5 times slower: the demo's --fast bags."""
    from rolling_disk_ros.bags.analysis import load_run
    from rolling_disk_ros.bags.reader import open_bag

    bag = tmp_path / 'fast'
    expected = write_synthetic_bag(bag, StoragePlugin.MCAP, True, sim_rate=5)
    assert main(['analyze', str(bag), '--json', '--out', str(tmp_path / 'out')]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['position_error_m'] == pytest.approx(expected['chord'], rel=1e-9)
    assert metrics['final']['time_s'] == pytest.approx(
        (200 * ODOM_PERIOD_NS + GAP_NS) / 1e9, abs=1e-9)
    assert metrics['topics']['/odom']['largest_gap_s'] == pytest.approx(
        expected['receive_gap_s'], abs=1e-9)
    assert metrics['topics']['/odom']['rate_hz'] == pytest.approx(expected['odom_rate_hz'])
    with open_bag(bag) as reader:
        run = load_run(reader)
    # Unstamped torques, placed by their receive times, land on the odometry's sim times.
    assert np.allclose(run.torques.times, run.odom_times, rtol=0, atol=1e-6)
