"""
The simulator node alone over real topics: its outputs, timed commands, fail-safe paths.

The test's node (graph_probe.Probe) plays the planner and RViz. Expected states come from
closed forms computed here: a bang-bang steer of +a then -a over 2 h turns by a h^2, a
bang-bang roll moves r a h^2 along the heading, and on a sphere of radius R rolling at w_r has
body twist (0, r w_r / R, w_s).
"""

import json
import math
import os
import signal
import time

from geometry_msgs.msg import PoseWithCovarianceStamped
from graph_probe import NS, Probe, quaternion_with_axes, refusal_line
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

pytestmark = pytest.mark.ros

R = 0.2
TEST_DIR = os.path.dirname(os.path.abspath(__file__))
LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Lead of the test's commands over the current time [s]: transport margin on busy machines.
LEAD = 0.5
#: How late [s] a busy machine may take in the last commands of a source that died.
LAG = 2.0


def now_ns():
    """
    Return the current time [ns]: in real time, the simulator's clock is the system clock.

    (The latest odom received could be late on a busy machine, so commands stamped from it
    might arrive after their time.)
    """
    return time.time_ns()


@pytest.fixture
def probe():
    """Return a Probe following odom, pose, joint_states and /clock."""
    p = Probe(topics=('odom', 'pose', 'joint_states', '/clock'))
    yield p
    p.close()


def start(start_executable, probe, *params):
    """Start the simulator with ``-p`` params; wait for its odometry; return the process."""
    args = ['--ros-args']
    for param in params:
        args += ['-p', param]
    simulator = start_executable('simulator', *args)
    probe.watch(simulator)
    probe.wait_odom(what='odometry from the simulator')
    return simulator


def test_publishes_odom_pose_and_joint_states(start_executable, probe):
    start(start_executable, probe, 'initial_position:=[1.0, 2.0, 0.0]',
          'initial_heading:=[0.0, 3.0, 0.0]')
    probe.wait_odom(20)
    stamps = np.array([s.stamp_ns for s in probe.odom])
    # publish_rate 100 Hz: stamps exactly 10 ms apart.
    assert set(np.diff(stamps)) == {10_000_000}
    last = probe.odom[-1]
    assert (last.frame_id, last.child_frame_id) == ('odom', 'base_link')
    np.testing.assert_allclose(last.position, [1.0, 2.0, 0.0])
    np.testing.assert_allclose(last.heading, [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(last.normal, [0.0, 0.0, 1.0], atol=1e-15)
    assert last.at_rest(0.0)
    probe.spin_until(lambda: probe.poses and probe.joint_states, 'pose and joint_states')
    assert probe.poses[-1].header.frame_id == 'odom'
    assert list(probe.joint_states[-1].name) == ['roll_joint', 'steer_joint']


def _bang_bang(probe, at_ns, u1, u2, half):
    """Publish +u for ``half`` s, -u for ``half`` s, then zero, from ``at_ns``."""
    probe.send_command(u1, u2, at_ns)
    probe.send_command(-u1, -u2, at_ns + round(half * NS))
    probe.send_command(0.0, 0.0, at_ns + round(2 * half * NS))
    return at_ns + round(2 * half * NS)


def test_timed_commands_switch_exactly(start_executable, probe):
    start(start_executable, probe)
    # Steer: +2 then -2 rad/s^2, 0.5 s each: turns by 2 * 0.5^2 = 0.5 rad.
    t = now_ns() + round(LEAD * NS)
    end = _bang_bang(probe, t, 0.0, 2.0, 0.5)
    # Roll: +4 then -4 rad/s^2, 0.5 s each: 4 * 0.25 = 1 rad of wheel, 0.2 m of travel.
    end = _bang_bang(probe, end + round(0.1 * NS), 4.0, 0.0, 0.5)
    final = probe.final_rest(end, 'the end of both maneuvers')
    heading = np.array([math.cos(0.5), math.sin(0.5), 0.0])
    np.testing.assert_allclose(final.heading, heading, atol=1e-12)
    np.testing.assert_allclose(final.position, R * 1.0 * heading, atol=1e-12)
    assert final.at_rest(1e-12)
    probe.spin_until(lambda: probe.joint_states[-1].header.stamp.sec * NS
                     + probe.joint_states[-1].header.stamp.nanosec >= end, 'joint_states')
    np.testing.assert_allclose(probe.joint_states[-1].position, [1.0, 0.5], atol=1e-12)


def test_a_command_replaces_the_pending_ones_from_its_stamp(start_executable, probe):
    simulator = start(start_executable, probe)
    t = now_ns() + round(LEAD * NS)
    probe.send_command(0.0, 1.0, t + round(0.2 * NS))
    probe.send_command(0.0, 0.0, t)  # stamped earlier: cancels the one above
    probe.final_rest(t + NS)
    probe.wait_odom(10)
    assert all(s.at_rest(0.0) for s in probe.odom)
    np.testing.assert_allclose(probe.odom[-1].heading, [1.0, 0.0, 0.0], atol=0.0)
    assert 'in the past' not in simulator.stderr()


def test_bad_commands_are_ignored_and_late_ones_applied_on_arrival(start_executable, probe):
    simulator = start(start_executable, probe, 'cmd_timeout:=0.0')
    probe.send_command(math.nan, 1.0)
    probe.send_command(0.0, 1.0, frame='map')
    probe.wait_odom(20)
    assert all(np.isfinite(s.position).all() and s.at_rest(0.0) for s in probe.odom)
    probe.spin_until(lambda: simulator.stderr().count('ignored') >= 2, 'two "ignored" logs')
    # A command stamped 1 s in the past is applied from its arrival.
    probe.send_command(0.0, 1.0, probe.odom[-1].stamp_ns - NS)
    probe.spin_until(lambda: probe.odom[-1].steering_rate > 0.1, 'steering')
    probe.send_command(0.0, 0.0)
    assert 'in the past' in simulator.stderr()
    # Arrival, not the stamp: far less than 1 s of +1 rad/s^2 was applied.
    rate = probe.wait_odom(5).steering_rate
    assert 0.1 < rate < 0.9


def test_command_timeout_brakes_to_rest(start_executable, probe):
    simulator = start(start_executable, probe, 'cmd_timeout:=0.5', 'brake_deceleration:=2.0')
    probe.send_command(1.0, 0.0)  # stamp 0: from arrival, and then nothing more
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 0.05, 'rolling')
    probe.spin_until(lambda: probe.odom[-1].at_rest(1e-12), 'rest after the timeout')
    assert 'braking to rest' in simulator.stderr()
    # 0.5 s of 1 rad/s^2 before the timeout, so the rate never exceeded 0.5 rad/s.
    peak = max(s.rolling_rate for s in probe.odom)
    assert 0.45 < peak <= 0.5 + 1e-9


def test_absurd_commands_are_refused_and_the_simulator_keeps_serving(start_executable, probe):
    # The reported cases: 1e308 killed the simulator (OverflowError in the braking), (1e20,
    # 1e20) and (-1e308, 30) froze it in the integrator, 1e20 braked "in 2.5e+18 s".
    simulator = start(start_executable, probe, 'max_acceleration:=50.0')
    for u1, u2 in ((1e308, 0.0), (1e20, 1e20), (-1e308, 30.0), (1e20, 0.0)):
        probe.send_command(u1, u2)
    probe.spin_until(lambda: '|u1| = 1e+308 rad/s^2 exceeds max_acceleration = 50 rad/s^2'
                     in simulator.stderr(), 'the refusal naming the value and the limit')
    probe.wait_odom(10, 'odometry after the refusals')
    # The log is throttled to a line a second; the count goes on: a fifth one shows it.
    probe.spin_for(1.2)
    probe.send_command(0.0, -60.0)
    probe.spin_until(lambda: '5 refused so far' in simulator.stderr(), 'the count')
    assert '|u2| = 60 rad/s^2 exceeds' in simulator.stderr()
    assert all(s.at_rest(0.0) and np.all(s.position == 0.0) for s in probe.odom)
    # The node still takes a command within the limit: 40 rad/s^2 from its arrival.
    probe.send_command(40.0, 0.0)
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 1.0, 'rolling after the refusals')
    probe.final_rest(0, 'rest after the timeout')
    assert 'braking to rest' in simulator.stderr()
    # 0.5 s (cmd_timeout) of 40 rad/s^2: never faster than 20 rad/s.
    assert all(np.isfinite(s.position).all() and abs(s.rolling_rate) <= 20.0 + 1e-9
               for s in probe.odom)


def test_a_far_future_stamp_cannot_keep_the_watchdog_from_firing(start_executable, probe):
    # u1 = 2 stamped now, then u1 = 0 stamped at the last second a stamp can hold: that one
    # is refused (beyond command_horizon), so after cmd_timeout the disk brakes to rest. Had
    # it been queued, it would have kept the watchdog quiet for 68 years of acceleration.
    simulator = start(start_executable, probe, 'cmd_timeout:=0.5', 'brake_deceleration:=4.0',
                      'command_horizon:=10.0')
    probe.send_command(2.0, 0.0)
    probe.send_command(0.0, 0.0, (2 ** 31 - 1) * NS)
    probe.spin_until(lambda: 'more than command_horizon = 10 s' in simulator.stderr(),
                     'the refusal of the far-future stamp')
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 0.5, 'rolling')
    probe.spin_until(lambda: probe.odom[-1].at_rest(1e-12), 'rest after the timeout')
    assert 'braking to rest' in simulator.stderr()
    # 0.5 s of 2 rad/s^2 before the timeout: the rate never went beyond 1 rad/s.
    assert max(s.rolling_rate for s in probe.odom) <= 1.0 + 1e-9


def test_rates_beyond_the_domain_stop_the_disk_and_it_keeps_publishing(
        start_executable, probe):
    # Without a watchdog, u1 = 500 rad/s^2 (allowed) would reach MAX_RATE = 1000 rad/s after
    # 2 s: the simulator stops the disk at rest there instead of integrating on.
    simulator = start(start_executable, probe, 'cmd_timeout:=0.0')
    probe.send_command(500.0, 0.0)
    probe.spin_until(lambda: 'stopped at rest' in simulator.stderr(), 'the domain stop')
    probe.wait_odom(10, 'odometry after the stop')
    last = probe.odom[-1]
    assert last.at_rest(0.0)
    # Stopped before 2 s of 500 rad/s^2: at most r u1 t^2 / 2 = 200 m along the heading.
    assert 100.0 < last.position[0] <= 200.0 + 1e-6
    assert all(np.isfinite(s.position).all() and abs(s.rolling_rate) <= 1000.0
               for s in probe.odom)


def test_the_disk_brakes_to_rest_when_its_command_source_dies(start_executable, probe, ros_env):
    # A teleop keeps sending u1 = 1 rad/s^2 on arrival (nothing queued ahead); killed with
    # SIGKILL while the disk rolls, it sends nothing more: after cmd_timeout the disk brakes.
    simulator = start(start_executable, probe, 'cmd_timeout:=0.5', 'brake_deceleration:=4.0')
    env = dict(ros_env, PYTHONPATH=os.pathsep.join((TEST_DIR, ros_env['PYTHONPATH'])))
    source = start_executable('command_source', '1.0', '0.0', '20.0', env=env)
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 0.5, 'rolling under the teleop')
    os.kill(source.popen.pid, signal.SIGKILL)
    killed_ns = time.time_ns()
    source.popen.wait(60)
    probe.spin_until(lambda: probe.odom[-1].at_rest(1e-12), 'rest after the source died')
    assert 'braking to rest' in simulator.stderr()
    # The stamps are the simulator's real time. Braking starts cmd_timeout after the last
    # command was taken in (a busy machine may take the source's last ones in a little late),
    # and 4 rad/s^2 takes the peak rate to zero in peak / 4 s (odom every 10 ms: the peak
    # sample and the first one at rest are each within 10 ms of those instants).
    peak = max(s.rolling_rate for s in probe.odom)
    peak_ns = max(s.stamp_ns for s in probe.odom if s.rolling_rate == peak)
    assert peak_ns - killed_ns <= (0.5 + LAG) * NS
    rest = next(s for s in probe.odom if s.stamp_ns > peak_ns and s.at_rest(1e-12))
    assert rest.stamp_ns - peak_ns == pytest.approx(peak / 4.0 * NS, abs=0.021 * NS)


def test_initialpose_resets_onto_the_surface(start_executable, probe):
    simulator = start(start_executable, probe)
    msg = PoseWithCovarianceStamped()
    msg.header.frame_id = 'odom'
    msg.pose.pose.position.x, msg.pose.pose.position.y, msg.pose.pose.position.z = 1.0, 2.0, 5e-3
    q = quaternion_with_axes([0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    o = msg.pose.pose.orientation
    o.x, o.y, o.z, o.w = (float(c) for c in q)
    probe.wait_subscribers(probe.initial_pub, 'initialpose subscriber')
    probe.initial_pub.publish(msg)
    probe.spin_until(lambda: probe.odom[-1].position[0] == 1.0, 'the reset')
    np.testing.assert_allclose(probe.odom[-1].position, [1.0, 2.0, 0.0], atol=0.0)
    np.testing.assert_allclose(probe.odom[-1].heading, [0.0, 1.0, 0.0], atol=1e-15)
    msg.pose.pose.position.z = 0.5  # beyond surface_tolerance: refused
    probe.initial_pub.publish(msg)
    probe.spin_until(lambda: 'initialpose ignored' in simulator.stderr(), 'the refusal')
    np.testing.assert_allclose(probe.wait_odom().position, [1.0, 2.0, 0.0], atol=0.0)


def test_twist_on_a_sphere(start_executable, probe):
    start(start_executable, probe, 'surface.kind:=sphere', 'surface.radius:=2.0',
          'initial_position:=[0.0, 0.0, 2.0]', 'cmd_timeout:=0.0')
    t = now_ns() + round(LEAD * NS)
    probe.send_command(5.0, 0.0, t)
    probe.send_command(0.0, 0.0, t + round(0.2 * NS))  # then coast at w_r = 1 rad/s
    probe.spin_until(lambda: probe.odom[-1].stamp_ns > t + round(0.5 * NS), 'coasting')
    sample = probe.odom[-1]
    np.testing.assert_allclose(sample.angular, [0.0, R * 1.0 / 2.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(sample.linear, [R * 1.0, 0.0, 0.0], atol=1e-12)
    assert np.linalg.norm(sample.position) == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(sample.normal, sample.position / 2.0, atol=1e-12)


def test_surface_description_is_latched(start_executable, probe):
    start(start_executable, probe, 'surface.kind:=sphere', 'surface.radius:=2.0',
          'surface.center:=[1.0, -2.0, 0.5]', 'initial_position:=[1.0, -2.0, 2.5]')
    # A subscriber that joins after the simulator started still gets the description.
    received = []
    probe.node.create_subscription(String, 'surface_description',
                                   lambda m: received.append(json.loads(m.data)), LATCHED_QOS)
    probe.spin_until(lambda: received, 'the latched surface_description')
    assert received[-1] == {'kind': 'sphere', 'radius': 2.0, 'center': [1.0, -2.0, 0.5]}


def test_sim_time_runs_faster_than_real_time(start_executable, probe):
    start(start_executable, probe, 'publish_clock:=true', 'real_time_factor:=5.0')
    probe.spin_until(lambda: len(probe.clock) > 200, '/clock')
    walls = [w for w, _ in probe.clock[-150:]]
    stamps = [s / NS for _, s in probe.clock[-150:]]
    assert np.polyfit(walls, stamps, 1)[0] > 4.0
    # odom is stamped in sim time, which starts at zero.
    assert probe.odom[-1].stamp_ns < stamps[-1] * NS + NS


@pytest.mark.parametrize('params, named', [
    (['disk_radius:=-1.0'], 'disk_radius'),
    (['disk_radius:=1'], '1.0, not 1'),
    (['surface.kind:=sphere', 'surface.radus:=2.0'], 'surface.radus'),
    (['surface.kind:=sphere', 'surface.radius:=0.0'], 'surface.radius'),
    (['surface.kind:=klein_bottle'], 'surface.kind'),
    (['update_rate:=0.0'], 'update_rate'),
    (['initial_heading:=[0.0, 0.0, 1.0]'], 'initial'),
    (['initial_position:=[0.0, 0.0, 1.0]'], 'initial'),
    (['publish_clock:=true', 'use_sim_time:=true'], 'use_sim_time'),
    (['command_lockstep_timeout:=-1.0'], 'command_lockstep_timeout'),
])
def test_bad_parameters_stop_the_node_with_one_line(ros_env, params, named):
    line = refusal_line(ros_env, 'simulator', params)
    assert named in line and 'allowed' in line, line
