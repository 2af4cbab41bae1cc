"""
Fuzzing every subscribed topic of the simulator and the command bridge over real DDS.

A test node publishes hypothesis-generated adversarial messages (NaN, infinities, +-1e308,
zero and non-unit quaternions, empty, foreign and odd frames, stamps far in the past and the
future, duplicates and bursts) to the node under test, which runs as its own process. After
every batch the node must still be alive and publishing; at the end it must publish at its
rate, every number it ever published must be finite, and it must still do its job exactly.
Bounded and reproducible: derandomized, few examples (about a minute for both nodes).
"""

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseWithCovarianceStamped, WrenchStamped
from graph_probe import NS, Probe, quaternion_with_axes, RELIABLE
from hypothesis import example, given, HealthCheck, Phase, settings, strategies as st
from nav_msgs.msg import Odometry
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Bool, Float64, Float64MultiArray

pytestmark = pytest.mark.ros

#: Few, reproducible examples: the same messages on every run; no shrinking (each failing
#: try would wait for a timeout of a live process), the first failing batch is reported.
FUZZ = settings(max_examples=25, derandomize=True, deadline=None, database=None,
                phases=(Phase.explicit, Phase.generate),
                suppress_health_check=list(HealthCheck))
#: Longest wait [s] for the outputs after a batch.
BATCH_TIMEOUT = 20.0
#: Largest lag [s] of the simulator's state behind real time after a batch: a node that
#: crawls falls behind without bound; a busy machine delays it by a second or two.
LAG_LIMIT = 5.0
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: What the nodes publish per second (simulator: publish_rate 100 Hz, bridge: 50 Hz) must be
#: at least this fraction of the rate after the fuzzing (two busy CI cores).
RATE_FRACTION = 0.5

NASTY = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1e20, -1e20, 0.0, -0.0, 5e-324,
         1000.0, 1000.000001, 1.0, -1.0]
NUMBERS = st.one_of(st.sampled_from(NASTY), st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(-1e3, 1e3))
#: Half of the messages in a frame the node accepts, so that their numbers are looked at.
FRAMES = st.one_of(st.sampled_from(['', 'base_link', 'odom']),
                   st.sampled_from(['map', '/base_link', 'base_link ', 'x' * 300, 'ünïcödé']))
#: A stamp: 0, now plus an offset [s], or any sec (int32) and nanosec (uint32).
STAMPS = st.one_of(
    st.just(('zero', 0, 0)),
    st.tuples(st.just('now'), st.sampled_from([-1e6, -601.0, -1.0, -0.01, 0.0, 0.3, 599.0,
                                               601.0, 1e6]), st.just(0)),
    st.tuples(st.just('raw'), st.sampled_from([-2 ** 31, -1, 0, 1, 2 ** 31 - 1]),
              st.sampled_from([0, 999_999_999, 10 ** 9, 2 ** 32 - 1])),
    st.tuples(st.just('raw'), st.integers(-2 ** 31, 2 ** 31 - 1), st.integers(0, 2 ** 32 - 1)))
QUATERNIONS = st.one_of(
    st.sampled_from([(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 1e-300),
                     (1e308, 1e308, 0.0, 0.0), (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)),
                     (0.0, 0.0, 0.0, 3.0), (math.nan, 0.0, 0.0, 1.0), (0.0, 0.0, math.inf, 1.0),
                     (0.7071, 0.0, 0.0, 0.7071)]),
    st.tuples(NUMBERS, NUMBERS, NUMBERS, NUMBERS))
VECTORS = st.tuples(NUMBERS, NUMBERS, NUMBERS)
#: How often each message is sent in a row: single, duplicate, burst.
REPEATS = st.sampled_from([1, 1, 2, 30])


def set_header(header, stamp, frame):
    """Fill a header from a drawn stamp and frame."""
    kind, a, b = stamp
    if kind == 'now':
        ns = max(time.time_ns() + round(a * NS), 0)
        header.stamp.sec, header.stamp.nanosec = min(ns // NS, 2 ** 31 - 1), ns % NS
    else:
        header.stamp.sec, header.stamp.nanosec = a, b
    header.frame_id = frame


def accel(fields):
    """Return an AccelStamped from (stamp, frame, angular, linear)."""
    stamp, frame, angular, linear = fields
    msg = AccelStamped()
    set_header(msg.header, stamp, frame)
    a = msg.accel
    a.angular.x, a.angular.y, a.angular.z = angular
    a.linear.x, a.linear.y, a.linear.z = linear
    return msg


def fill_pose(pose, position, quaternion):
    """Set a geometry_msgs/Pose."""
    pose.position.x, pose.position.y, pose.position.z = position
    o = pose.orientation
    o.x, o.y, o.z, o.w = quaternion


COMMANDS = st.tuples(STAMPS, FRAMES, VECTORS, VECTORS)
POSES = st.tuples(STAMPS, FRAMES, VECTORS, QUATERNIONS, NUMBERS)
ODOMETRY = st.tuples(STAMPS, FRAMES, VECTORS, QUATERNIONS, VECTORS, VECTORS)


def finite(values):
    """Whether every number of an iterable is finite."""
    return all(math.isfinite(v) for v in values)


def drain(probe, process):
    """
    Wait until ``process`` has taken in every cmd_accel sent so far.

    rclpy takes in about a thousand messages a second next to a fast timer, so bursts queue
    up. A command in a frame of its own, sent after them by the same publisher, is taken in
    after them and refused with a log line naming its frame; that log is throttled to one a
    second, so a new marker goes out every 1.5 s until one shows.
    """
    for k in range(40):
        marker = f'drain-marker-{k}'
        probe.send_command(0.0, 0.0, frame=marker)
        deadline = time.monotonic() + 1.5
        while time.monotonic() < deadline:
            probe.executor.spin_once(timeout_sec=0.01)
            if repr(marker) in process.stderr():
                return
    raise AssertionError('the node never took in the marker command\n' + process.describe())


# -- the simulator --------------------------------------------------------------------------

def initial_pose(fields):
    """Return a PoseWithCovarianceStamped from (stamp, frame, position, quaternion, c)."""
    stamp, frame, position, quaternion, covariance = fields
    msg = PoseWithCovarianceStamped()
    set_header(msg.header, stamp, frame)
    fill_pose(msg.pose.pose, position, quaternion)
    msg.pose.covariance[0] = covariance
    return msg


SIMULATOR_BATCHES = st.lists(st.tuples(
    st.one_of(st.tuples(st.just('cmd_accel'), COMMANDS),
              st.tuples(st.just('initialpose'), POSES)), REPEATS), min_size=1, max_size=8)


def test_fuzzed_cmd_accel_and_initialpose_leave_the_simulator_publishing(start_executable):
    probe = Probe(topics=('odom', 'pose', 'joint_states'))
    try:
        simulator = start_executable('simulator', '--ros-args', '-p', 'cmd_timeout:=0.2',
                                     '-p', 'brake_deceleration:=1000.0')
        probe.watch(simulator)
        probe.wait_odom(what='odometry from the simulator')
        probe.wait_subscribers(probe.cmd_pub, 'the simulator on cmd_accel')
        probe.wait_subscribers(probe.initial_pub, 'the simulator on initialpose')
        build = {'cmd_accel': (probe.cmd_pub, accel),
                 'initialpose': (probe.initial_pub, initial_pose)}

        @FUZZ
        @given(SIMULATOR_BATCHES)
        def fuzz(batch):
            first = len(probe.odom)
            for (topic, fields), repeat in batch:
                publisher, make = build[topic]
                msg = make(fields)
                for _ in range(repeat):
                    publisher.publish(msg)
            probe.spin_until(lambda: len(probe.odom) >= first + 3,
                             'odometry after a fuzzed batch', BATCH_TIMEOUT)
            for sample in probe.odom[first:]:
                assert finite(np.concatenate((sample.position, sample.heading, sample.angular,
                                              sample.linear))), vars(sample)
            # Not crawling: the state keeps up with real time.
            assert abs(probe.odom[-1].stamp_ns - time.time_ns()) < LAG_LIMIT * NS

        fuzz()
        # Once every fuzzed command is in, back to a known pose at rest (pending commands
        # dropped), then a timed steer.
        drain(probe, simulator)
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = 'odom'
        fill_pose(msg.pose.pose, (1.0, 2.0, 0.0), quaternion_with_axes((1, 0, 0), (0, 0, 1)))
        probe.initial_pub.publish(msg)
        probe.spin_until(lambda: np.allclose(probe.odom[-1].position, (1.0, 2.0, 0.0), atol=0)
                         and probe.odom[-1].at_rest(0.0), 'the reset after the fuzzing')
        t = time.time_ns() + NS // 2
        probe.send_command(0.0, 2.0, t)
        probe.send_command(0.0, -2.0, t + NS // 2)
        probe.send_command(0.0, 0.0, t + NS)
        final = probe.final_rest(t + NS, 'the steer after the fuzzing')
        # +2 then -2 rad/s^2 for 0.5 s each: a turn of 2 * 0.5^2 = 0.5 rad.
        np.testing.assert_allclose(final.heading, (math.cos(0.5), math.sin(0.5), 0.0),
                                   atol=1e-12)
        # The rate over a two-second window; the stamps on the 10 ms grid, in order (a busy
        # probe may miss some: the stream keeps 10 messages for a slow reader).
        probe.odom.clear()
        probe.spin_for(2.0)
        stamps = np.array([s.stamp_ns for s in probe.odom])
        assert len(stamps) >= RATE_FRACTION * 100 * 2.0, len(stamps)
        assert np.all(np.diff(stamps) > 0) and np.all((stamps - stamps[0]) % 10_000_000 == 0)
        assert abs(stamps[-1] - time.time_ns()) < LAG_LIMIT * NS, 'the simulator lags'
        assert simulator.poll() is None
        assert 'Traceback' not in simulator.stderr(), simulator.stderr()[-3000:]
        for sample in probe.odom:
            assert finite(np.concatenate((sample.position, sample.heading, sample.normal,
                                          sample.angular, sample.linear)))
        for pose in probe.poses:
            p, o = pose.pose.position, pose.pose.orientation
            assert finite((p.x, p.y, p.z, o.x, o.y, o.z, o.w))
        for joints in probe.joint_states:
            assert finite(list(joints.position) + list(joints.velocity))
    finally:
        probe.close()


# -- the command bridge ---------------------------------------------------------------------

def odometry(fields):
    """Return an Odometry from (stamp, frame, position, quaternion, linear, angular)."""
    stamp, frame, position, quaternion, linear, angular = fields
    msg = Odometry()
    set_header(msg.header, stamp, frame)
    msg.child_frame_id = 'base_link'
    fill_pose(msg.pose.pose, position, quaternion)
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = linear
    t.angular.x, t.angular.y, t.angular.z = angular
    return msg


#: A valid state stamped at the last nanosecond a Time can hold (sec 2**31 - 1, nanosec
#: 2**32 - 1, which is not below 1e9): stamping an output with it would overflow.
LAST_STAMP_ODOMETRY = [(('odom', (('raw', 2 ** 31 - 1, 2 ** 32 - 1), 'odom', (0.0, 0.0, 0.0),
                                  (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))), 30)]
BRIDGE_BATCHES = st.lists(st.tuples(
    st.one_of(st.tuples(st.just('cmd_accel'), COMMANDS),
              st.tuples(st.just('odom'), ODOMETRY),
              st.tuples(st.just('e_stop'), st.booleans())), REPEATS), min_size=1, max_size=8)


def test_fuzzed_cmd_accel_odom_and_e_stop_leave_the_bridge_publishing(start_executable):
    probe = Probe(topics=())
    torques, forces, currents, statuses = [], [], [], []
    node = probe.node
    node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                             lambda m: torques.append((time.monotonic(), list(m.data))),
                             RELIABLE)
    stamps = []

    def on_force(msg):
        forces.append(-msg.wrench.force.z)
        stamps.append((msg.header.stamp.sec, msg.header.stamp.nanosec))

    node.create_subscription(WrenchStamped, 'magnet/force', on_force, RELIABLE)
    node.create_subscription(Float64, 'magnet/current', lambda m: currents.append(m.data),
                             RELIABLE)
    node.create_subscription(DiagnosticArray, '/diagnostics',
                             lambda m: statuses.extend(m.status), RELIABLE)
    e_stop = node.create_publisher(Bool, 'e_stop', LATCHED)
    try:
        # A vertical wall: plane z = 0, gravity along -y.
        bridge = start_executable('command_bridge', '--ros-args', '-p', 'publish_rate:=50.0',
                                  '-p', 'gravity:=[0.0, -9.81, 0.0]', '-p', 'cmd_timeout:=0.3')
        probe.watch(bridge)
        probe.spin_until(lambda: torques and probe.cmd_pub.get_subscription_count() > 0
                         and probe.odom_pub.get_subscription_count() > 0, 'the bridge')
        build = {'cmd_accel': (probe.cmd_pub, accel), 'odom': (probe.odom_pub, odometry),
                 'e_stop': (e_stop, lambda engaged: Bool(data=engaged))}

        @FUZZ
        @given(BRIDGE_BATCHES)
        @example(LAST_STAMP_ODOMETRY)
        def fuzz(batch):
            for (topic, fields), repeat in batch:
                publisher, make = build[topic]
                msg = make(fields)
                for _ in range(repeat):
                    publisher.publish(msg)
            count = len(torques)
            probe.spin_until(lambda: len(torques) >= count + 3, 'torques after a fuzzed batch',
                             BATCH_TIMEOUT)
            assert finite(v for _, t in torques[count:] for v in t), torques[count:]

        fuzz()
        # Released, on the wall heading up, at rest: u1 = 1 rad/s^2 needs exactly
        # (I_a + m r^2) u1 + m r g = 0.12 + 3.924 N m (2 kg, r 0.2 m, a solid disk).
        e_stop.publish(Bool(data=False))
        wheel = 1.5 * 2.0 * 0.2 * 0.2 * 1.0 + 2.0 * 0.2 * 9.81
        up = odometry((('zero', 0, 0), 'odom', (0.0, 0.0, 0.0),
                       (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5)), (0.0, 0.0, 0.0),
                       (0.0, 0.0, 0.0)))

        def serving():
            probe.odom_pub.publish(up)
            probe.send_command(1.0, 0.0)
            return bool(torques) and torques[-1][1][0] == pytest.approx(wheel, rel=1e-9)

        probe.spin_until(serving, 'the bridge serving after the fuzzing')
        start = time.monotonic()
        probe.spin_for(2.0)
        recent = [t for t in torques if t[0] >= start]
        assert len(recent) >= RATE_FRACTION * 50 * 2.0, len(recent)
        assert bridge.poll() is None
        for failure in ('Traceback', 'output failed', 'non-finite output'):
            assert failure not in bridge.stderr(), bridge.stderr()[-3000:]
        assert finite(v for _, t in torques for v in t)
        assert finite(forces) and finite(currents)
        # Stamped with valid times (the state's stamp), never a wrapped-around one.
        assert all(sec >= 0 and nanosec < NS for sec, nanosec in stamps), \
            [s for s in stamps if s[0] < 0 or s[1] >= NS][:5]
        for status in statuses:
            for kv in status.values:
                try:
                    value = float(kv.value)
                except ValueError:
                    continue    # 'never', 'true', 'false'
                assert math.isfinite(value), (kv.key, kv.value)
    finally:
        probe.close()
