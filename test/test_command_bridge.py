"""
The command bridge over real topics: outputs, saturation and every fail-safe path.

The bridge runs as its own process (``start_executable``); this test's node plays the planner
(cmd_accel), the state estimator (odom), the operator (e_stop) and, for the timeout, the clock.
Expected torques and forces are computed here by hand from the model's equations.
"""

import math
import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, WrenchStamped
from graph_probe import spin_until
from nav_msgs.msg import Odometry
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Bool, Float64, Float64MultiArray

pytestmark = pytest.mark.ros

TIMEOUT = 30.0
REL = 1e-9
G = 9.81
M, R, MU, SF = 2.0, 0.2, 0.5, 1.25
ARM = 0.002
INERTIA_ROLL = 1.5 * M * R * R       # I_a + m r^2 of a solid disk
INERTIA_STEER = 0.25 * M * R * R
RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def bridge_args(*params):
    """Return --ros-args for the bridge: the robot of these tests plus ``params``."""
    base = ['mass:=2.0', 'disk_radius:=0.2', 'friction_coefficient:=0.5',
            'safety_factor:=1.25', 'rolling_resistance_arm:=0.002', 'publish_rate:=50.0']
    args = ['--ros-args']
    for p in base + list(params):
        args += ['-p', p]
    return args


class Probe:
    """The test's node: publishes inputs, records the bridge's outputs."""

    def __init__(self):
        self.node = rclpy.create_node('bridge_probe')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.torques = []
        self.currents = []
        self.forces = []
        self.diagnostics = []
        node = self.node
        node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 lambda m: self.torques.append(list(m.data)), RELIABLE)
        node.create_subscription(Float64, 'magnet/current',
                                 lambda m: self.currents.append(m.data), RELIABLE)
        node.create_subscription(WrenchStamped, 'magnet/force',
                                 lambda m: self.forces.append(-m.wrench.force.z), RELIABLE)
        node.create_subscription(DiagnosticArray, '/diagnostics',
                                 lambda m: self.diagnostics.extend(m.status), RELIABLE)
        self.cmd = node.create_publisher(AccelStamped, 'cmd_accel', RELIABLE)
        self.odom = node.create_publisher(Odometry, 'odom', RELIABLE)
        self.e_stop = node.create_publisher(Bool, 'e_stop', LATCHED)
        self.clock = node.create_publisher(Clock, '/clock', RELIABLE)

    def spin_until(self, condition, proc, what, timeout=TIMEOUT):
        """Spin until ``condition()``; fail with the bridge's stderr after ``timeout`` s."""
        spin_until(self.executor, (proc,), condition, what, timeout)

    def fresh(self, proc, count=3, what='outputs'):
        """Forget what was recorded, wait for ``count`` new torque and force messages."""
        self.torques.clear()
        self.forces.clear()
        self.currents.clear()
        self.spin_until(lambda: len(self.torques) >= count and len(self.forces) >= count
                        and len(self.currents) >= count, proc, what)
        return self.torques[-1], self.forces[-1]

    def status(self, proc, predicate, what, keep=None):
        """Wait for a diagnostic status satisfying ``predicate`` (calling ``keep()`` meanwhile)."""
        self.diagnostics.clear()
        found = []

        def check():
            if keep is not None:
                keep()
            found.extend(s for s in self.diagnostics if predicate(s))
            self.diagnostics.clear()
            return bool(found)

        self.spin_until(check, proc, what)
        return found[-1]

    def send_command(self, u1, u2, stamp_ns=0, frame='base_link'):
        """Publish one AccelStamped (stamp 0: apply on arrival)."""
        msg = AccelStamped()
        msg.header.frame_id = frame
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
        msg.accel.angular.y = u1
        msg.accel.angular.z = u2
        self.cmd.publish(msg)

    def send_state(self, position, quaternion, speed=0.0, steer_rate=0.0, stamp_ns=0):
        """Publish odometry: pose of base_link (x heading, z normal) and its body twist."""
        msg = Odometry()
        msg.header.frame_id = 'odom'
        msg.child_frame_id = 'base_link'
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10 ** 9)
        p = msg.pose.pose.position
        p.x, p.y, p.z = position
        q = msg.pose.pose.orientation
        q.x, q.y, q.z, q.w = quaternion
        msg.twist.twist.linear.x = speed
        msg.twist.twist.angular.z = steer_rate
        self.odom.publish(msg)

    def destroy(self):
        """Destroy the node."""
        self.executor.remove_node(self.node)
        self.node.destroy_node()


#: Orientation with x = +y (heading up the wall when gravity is -y), z = +z: yaw 90 degrees.
HEADING_Y = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))
#: x = -y (heading down the wall), z = +z: yaw -90 degrees.
HEADING_MINUS_Y = (0.0, 0.0, -math.sqrt(0.5), math.sqrt(0.5))
IDENTITY = (0.0, 0.0, 0.0, 1.0)


@pytest.fixture
def probe():
    rclpy.init()
    p = Probe()
    yield p
    p.destroy()
    rclpy.try_shutdown()


def values(status):
    """Return the KeyValues of a DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


def level(status):
    """Return the level of a DiagnosticStatus as an int."""
    return status.level[0] if isinstance(status.level, bytes) else int(status.level)


def approx(expected):
    """Match to REL relative (1e-12 absolute near zero)."""
    return pytest.approx(expected, rel=REL, abs=1e-12)


def keep_state(probe, proc, position, quaternion, condition, what, **kwargs):
    """Publish the state repeatedly (a live estimator) until ``condition()``."""
    deadline = time.monotonic() + TIMEOUT
    while not condition():
        assert proc.poll() is None, proc.describe()
        assert time.monotonic() < deadline, f'timed out waiting for {what}\n' + proc.describe()
        probe.send_state(position, quaternion, **kwargs)
        for _ in range(3):
            probe.executor.spin_once(timeout_sec=0.01)


def test_floor_torques_match_hand_values_and_saturation_is_reported(probe, start_executable):
    proc = start_executable('command_bridge',
                            *bridge_args('max_wheel_torque:=1.0', 'max_steer_torque:=0.5'))
    # On a floor at rest nothing is needed from the magnet and no torque without a command.
    keep_state(probe, proc, (1.0, 2.0, 0.0), IDENTITY,
               lambda: probe.torques and probe.forces and probe.forces[-1] == 0.0
               and probe.torques[-1] == [0.0, 0.0], 'an idle bridge on the floor')
    # Moving forward at v = 0.5 m/s (w_r = 2.5 rad/s) and turning at 0.2 rad/s: the resistances
    # with F_c = m g are on (tanh(2.5 / 0.01) = 1), the scrub patch 5 mm.
    u1, u2 = 2.0, 3.0
    wheel = INERTIA_ROLL * u1 + ARM * M * G * math.tanh(2.5 / 0.01)
    steer = INERTIA_STEER * u2 + 2.0 / 3.0 * MU * M * G * 0.005 * math.tanh(0.2 / 0.01)

    def matches():
        probe.send_command(u1, u2)
        return bool(probe.torques) and probe.torques[-1] == [approx(wheel), approx(steer)]

    keep_state(probe, proc, (1.0, 2.0, 0.0), IDENTITY, matches, 'the hand-computed torques',
               speed=0.5, steer_rate=0.2)
    # Twice the limit: clamped to it and reported.
    u1 = 2.0 / INERTIA_ROLL

    def clamped():
        probe.send_command(u1, 0.0)
        return bool(probe.torques) and probe.torques[-1][0] == 1.0

    keep_state(probe, proc, (1.0, 2.0, 0.0), IDENTITY, clamped, 'the clamped torque')
    status = probe.status(proc, lambda s: 'torque saturated' in s.message, 'a saturation WARN',
                          keep=lambda: probe.send_command(u1, 0.0)
                          or probe.send_state((1.0, 2.0, 0.0), IDENTITY))
    assert level(status) == 1
    assert float(values(status)['wheel_torque']) == 1.0
    assert float(values(status)['wheel_torque_demand']) == approx(2.0)


def test_adhesion_limit_is_an_error_and_scales_the_torques(probe, start_executable):
    # A vertical wall: the plane z = 0 with gravity along -y, heading +y (up), at rest.
    proc = start_executable('command_bridge', *bridge_args(
        'gravity:=[0.0, -9.81, 0.0]', 'max_magnet_force:=60.0', 'cmd_timeout:=5.0'))
    u1 = 50.0                          # r u1 = 10 m/s^2 up the wall
    required = SF * M * (R * u1 + G) / MU
    scale = (60.0 * MU / (SF * M) - G) / (R * u1)
    wheel = INERTIA_ROLL * scale * u1 + M * R * G

    def scaled():
        probe.send_command(u1, 0.0)
        return bool(probe.torques) and probe.torques[-1][0] == approx(wheel)

    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, scaled, 'the scaled torque')
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y,
               lambda: probe.forces and probe.forces[-1] == approx(60.0), 'the force cap')

    def climbing():
        probe.send_command(u1, 0.0)
        probe.send_state((0.0, 0.0, 0.0), HEADING_Y)

    status = probe.status(proc, lambda s: 'infeasible' in s.message, 'an infeasible ERROR',
                          keep=climbing)
    assert level(status) == 2
    assert float(values(status)['required_magnet_force']) == approx(required)
    assert float(values(status)['acceleration_scale']) == pytest.approx(scale, rel=1e-8)


def test_infeasible_counts_the_holding_force_not_only_the_command_in_force(
        probe, start_executable):
    # Heading down the wall at r u1 = g: the command in force needs no magnet (the traction
    # vanishes), but holding the robot at rest needs SF m g / mu = 49.05 N, more than 40 N.
    proc = start_executable('command_bridge', *bridge_args(
        'gravity:=[0.0, -9.81, 0.0]', 'max_magnet_force:=40.0', 'cmd_timeout:=5.0'))
    u1 = G / R
    wheel = INERTIA_ROLL * u1 - M * R * G

    def falling():
        probe.send_command(u1, 0.0)
        probe.send_state((0.0, 0.0, 0.0), HEADING_MINUS_Y)

    status = probe.status(proc, lambda s: float(values(s)['u1']) == approx(u1)
                          and 'infeasible' in s.message, 'the infeasible ERROR', keep=falling)
    assert level(status) == 2
    assert float(values(status)['magnet_need']) == approx(SF * M * G / MU)
    assert float(values(status)['required_magnet_force']) == approx(0.0)
    assert float(values(status)['acceleration_scale']) == 1.0
    assert float(values(status)['wheel_torque']) == approx(wheel)
    assert 'the command in force needs 0.0 N' in status.message


def test_timeout_under_sim_time_holds_against_gravity_with_the_magnet_on(probe,
                                                                         start_executable):
    proc = start_executable('command_bridge', *bridge_args(
        'use_sim_time:=true', 'gravity:=[0.0, -9.81, 0.0]', 'max_magnet_force:=80.0',
        'magnet_saturation_force:=120.0', 'cmd_timeout:=0.5', 'state_timeout:=100.0'))
    t0 = 100 * 10 ** 9
    sim = {'now': t0}

    def tick(step_ns=2 * 10 ** 6, until_ns=None):
        """Advance sim time by one step (not beyond ``until_ns``) and publish it."""
        if until_ns is None or sim['now'] + step_ns <= until_ns:
            sim['now'] += step_ns
        probe.clock.publish(Clock(clock=rclpy.time.Time(nanoseconds=sim['now']).to_msg()))
        return False

    # Let the bridge see sim time 100 s (its diagnostics are stamped with its clock). The state
    # is sent until the bridge answers: one sent before the bridge has matched the probe is lost.
    probe.spin_until(lambda: tick(0) or probe.send_state((0.0, 0.0, 0.0), HEADING_Y, stamp_ns=t0)
                     or (probe.diagnostics and probe.torques and probe.diagnostics[-1].values),
                     proc, 'the bridge on sim time')
    hold_force = SF * M * G / MU
    probe.send_state((0.0, 0.0, 0.0), HEADING_Y, stamp_ns=t0)
    probe.send_command(1.0, 0.0)       # applied on arrival, at sim time 100 s
    wheel = INERTIA_ROLL * 1.0 + M * R * G
    probe.spin_until(lambda: tick(until_ns=t0 + 2 * 10 ** 8) or (
        probe.torques and probe.torques[-1][0] == approx(wheel)), proc, 'the commanded torque')
    assert sim['now'] - t0 < 2 * 10 ** 8
    # A wall-clock second changes nothing: the watchdog runs on sim time.
    time.sleep(1.0)
    probe.torques.clear()
    probe.spin_until(lambda: tick(until_ns=t0 + 4 * 10 ** 8) or len(probe.torques) >= 3, proc,
                     'torques before 100.4 s')
    assert all(t[0] == approx(wheel) for t in probe.torques)
    # Past 100.5 s: a WARN; at rest, the holding torque m r |g| (heading up the wall: brake to
    # rest, then hold against gravity), the magnet at the holding force.
    probe.diagnostics.clear()
    probe.spin_until(lambda: tick() or any('watchdog' in d.message for d in probe.diagnostics),
                     proc, 'the watchdog WARN')
    status = [d for d in probe.diagnostics if 'watchdog' in d.message][-1]
    assert level(status) == 1
    assert 0.5 * 10 ** 9 <= sim['now'] - t0 <= 0.6 * 10 ** 9
    # They keep coming (the effort controller would hold the last value forever), magnet on.
    probe.torques.clear()
    probe.forces.clear()
    probe.spin_until(lambda: tick() or len(probe.torques) >= 5 and len(probe.forces) >= 5,
                     proc, 'holding torques')
    assert all(t == [approx(M * R * G), 0.0] for t in probe.torques[1:])
    assert all(f == approx(hold_force) for f in probe.forces[1:])


def test_e_stop_is_latched_zeroes_torque_and_needs_a_new_command(probe, start_executable):
    # Engaged before the bridge starts: transient local brings it to the late joiner.
    probe.e_stop.publish(Bool(data=True))
    proc = start_executable('command_bridge', *bridge_args(
        'gravity:=[0.0, -9.81, 0.0]', 'cmd_timeout:=5.0', 'state_timeout:=5.0'))

    def on_wall():
        probe.send_state((0.0, 0.0, 0.0), HEADING_Y)

    status = probe.status(proc, lambda s: s.message.startswith('e-stop engaged'),
                          'the e-stop ERROR with odometry', keep=on_wall)
    assert level(status) == 2
    probe.send_command(1.0, 0.0)
    status = probe.status(proc, lambda s: int(values(s)['rejected_commands']) >= 1,
                          'the dropped command', keep=on_wall)
    assert level(status) == 2
    # (Until the latched e-stop reached it, the bridge was idle: holding, m r |g|.)
    probe.torques.clear()
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y,
               lambda: len(probe.torques) > 5 and probe.forces, 'outputs under e-stop')
    assert all(t == [0.0, 0.0] for t in probe.torques)
    assert probe.forces[-1] == approx(SF * M * G / MU)
    probe.e_stop.publish(Bool(data=False))
    status = probe.status(proc, lambda s: 'e-stop' not in s.message, 'the release', keep=on_wall)
    assert 'idle' in status.message and level(status) == 0
    probe.torques.clear()
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, lambda: len(probe.torques) > 3,
               'outputs after release')
    # Idle at rest: the holding torque m r |g|, not the old command's.
    assert all(t == [approx(M * R * G), 0.0] for t in probe.torques[1:]), \
        'a released e-stop must not resume an old command'
    wheel = INERTIA_ROLL * 1.0 + M * R * G

    def resumed():
        probe.send_command(1.0, 0.0)
        return bool(probe.torques) and probe.torques[-1][0] == approx(wheel)

    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, resumed, 'torque after a new command')


def test_bad_commands_are_dropped_and_lost_state_means_worst_case(probe, start_executable):
    proc = start_executable('command_bridge', *bridge_args(
        'gravity:=[0.0, -9.81, 0.0]', 'max_magnet_force:=80.0',
        'magnet_saturation_force:=120.0', 'cmd_timeout:=5.0', 'state_timeout:=1.0'))
    worst = SF * M * G * math.sqrt(1.0 + 1.0 / MU ** 2)
    # No odometry yet: the worst orientation, an overhang 26.6 degrees past vertical.
    status = probe.status(proc, lambda s: 'no odometry' in s.message, 'the STALE status')
    assert level(status) == 3
    torque, force = probe.fresh(proc, what='outputs without state')
    assert torque == [0.0, 0.0] and force == approx(worst)
    wheel = INERTIA_ROLL * 1.0 + M * R * G

    def running():
        probe.send_command(1.0, 0.0)
        return bool(probe.torques) and probe.torques[-1][0] == approx(wheel)

    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, running, 'the commanded torque')
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y,
               lambda: probe.forces and probe.forces[-1] == approx(SF * M * (R + G) / MU),
               'the magnet force of the climb')
    # NaN, infinity, a foreign frame: dropped, counted, the last good command stays.
    probe.send_command(math.nan, 0.0)
    probe.send_command(0.0, math.inf)
    probe.send_command(3.0, 0.0, frame='map')
    deadline = time.monotonic() + TIMEOUT

    def counted():
        s = [d for d in probe.diagnostics if 'rejected_commands' in values(d)]
        return s and int(values(s[-1])['rejected_commands']) >= 3

    while not counted():
        assert time.monotonic() < deadline, proc.describe()
        probe.send_state((0.0, 0.0, 0.0), HEADING_Y)
        probe.executor.spin_once(timeout_sec=0.05)
    assert probe.torques[-1][0] == approx(wheel)
    assert all(math.isfinite(v) for t in probe.torques for v in t)
    assert all(math.isfinite(v) for v in probe.forces + probe.currents)
    # Odometry stops: after state_timeout, zero torque and the worst-case force again.
    probe.spin_until(lambda: probe.forces and probe.forces[-1] == approx(worst), proc,
                     'the worst-case force after losing odometry')
    torque, force = probe.fresh(proc, what='outputs after losing odometry')
    assert torque == [0.0, 0.0] and force == approx(worst)


def test_absurd_commands_are_refused_counted_and_the_last_good_one_stays(
        probe, start_executable):
    proc = start_executable('command_bridge', *bridge_args(
        'gravity:=[0.0, -9.81, 0.0]', 'cmd_timeout:=5.0', 'max_acceleration:=50.0'))
    wheel = INERTIA_ROLL * 1.0 + M * R * G

    def running():
        probe.send_command(1.0, 0.0)
        return bool(probe.torques) and probe.torques[-1][0] == approx(wheel)

    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, running, 'the commanded torque')
    # The cases that crashed or froze the simulator, one beyond max_acceleration, and one
    # stamped beyond command_horizon (600 s by default).
    for u1, u2 in ((1e308, 0.0), (1e20, 1e20), (-1e308, 30.0), (0.0, 50.5)):
        probe.send_command(u1, u2)
    probe.send_command(2.0, 0.0, time.time_ns() + 601 * 10 ** 9)

    def counted():
        s = [d for d in probe.diagnostics if 'rejected_commands' in values(d)]
        return bool(s) and int(values(s[-1])['rejected_commands']) >= 5

    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, counted, 'five rejections counted')
    assert int(values([d for d in probe.diagnostics
                       if 'rejected_commands' in values(d)][-1])['rejected_commands']) == 5
    assert 'exceeds max_acceleration = 50 rad/s^2' in proc.stderr()
    probe.torques.clear()
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, lambda: len(probe.torques) >= 5,
               'torques after the rejections')
    assert all(t[0] == approx(wheel) for t in probe.torques)
    assert all(math.isfinite(v) for t in probe.torques for v in t)


def test_a_far_future_stamp_cannot_keep_the_watchdog_quiet(probe, start_executable):
    # u1 = 2 stamped now, then u1 = 0 stamped at sec = 2**31 - 1: refused, so the watchdog
    # brakes and holds (m r |g| at rest) after cmd_timeout and the status is no longer ok.
    proc = start_executable('command_bridge', *bridge_args(
        'gravity:=[0.0, -9.81, 0.0]', 'cmd_timeout:=0.5', 'command_horizon:=10.0',
        'state_timeout:=5.0'))
    wheel = INERTIA_ROLL * 2.0 + M * R * G

    def commanded():
        return bool(probe.torques) and probe.torques[-1][0] == approx(wheel)

    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y,
               lambda: probe.forces and probe.forces[-1] == approx(SF * M * G / MU),
               'an idle bridge on the wall')
    probe.send_command(2.0, 0.0)
    probe.send_command(0.0, 0.0, (2 ** 31 - 1) * 10 ** 9)
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, commanded, 'the commanded torque')
    status = probe.status(proc, lambda s: 'watchdog' in s.message, 'the watchdog WARN',
                          keep=lambda: probe.send_state((0.0, 0.0, 0.0), HEADING_Y))
    assert level(status) == 1 and int(values(status)['rejected_commands']) == 1
    assert 'more than command_horizon = 10 s' in proc.stderr()
    torque, force = probe.fresh(proc, what='outputs after the watchdog')
    assert torque == [approx(M * R * G), 0.0] and force == approx(SF * M * G / MU)


def test_a_bridge_killed_mid_maneuver_serves_again_once_restarted(probe, start_executable):
    args = bridge_args('gravity:=[0.0, -9.81, 0.0]', 'cmd_timeout:=5.0')
    wheel = INERTIA_ROLL * 1.0 + M * R * G

    def running():
        probe.send_command(1.0, 0.0)
        return bool(probe.torques) and probe.torques[-1][0] == approx(wheel)

    proc = start_executable('command_bridge', *args)
    keep_state(probe, proc, (0.0, 0.0, 0.0), HEADING_Y, running, 'the commanded torque')
    os.kill(proc.popen.pid, signal.SIGKILL)
    proc.popen.wait(TIMEOUT)
    assert proc.poll() == -signal.SIGKILL
    restarted = start_executable('command_bridge', *args)
    # A new process knows no command: idle (holding at rest, magnet holding) until one comes.
    status = probe.status(restarted, lambda s: s.message.startswith('idle'), 'an idle bridge',
                          keep=lambda: probe.send_state((0.0, 0.0, 0.0), HEADING_Y))
    assert level(status) == 0
    keep_state(probe, restarted, (0.0, 0.0, 0.0), HEADING_Y, running,
               'the commanded torque from the restarted bridge')


@pytest.mark.parametrize('param, text', [
    ('max_magnet_force:=150.0', 'max_magnet_force'),
    ("joints:=['a', 'b', 'c']", 'joints'),
    ('mass:=-1.0', 'mass'),
    ('friction_compensation:=1.5', 'friction_compensation'),
    ('wheel_integral_gain:=-0.1', 'wheel_integral_gain'),
])
def test_bad_parameters_stop_the_bridge_with_a_message(start_executable, param, text):
    proc = start_executable('command_bridge', *bridge_args(param))
    proc.popen.wait(TIMEOUT)
    assert proc.poll() == 1, proc.describe()
    assert f'invalid {text}' in proc.stderr(), proc.describe()
