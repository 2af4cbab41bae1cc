"""
Simulator killed with SIGKILL mid-maneuver while the command bridge drives from its odometry.

The simulator (real time, a vertical wall: the plane z = 0 with gravity along -y for the
bridge, heading +y up the wall) and the bridge run as separate processes; the test's node sends
a long timed climb to both and follows the bridge's outputs. Expected forces and torques are
computed here from the model's equations (docs/command_bridge.md).
"""

import math
import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from graph_probe import NS, Probe, RELIABLE
import pytest
from std_msgs.msg import Float64MultiArray

pytestmark = pytest.mark.ros

G, M, R, MU, SF, ARM = 9.81, 2.0, 0.2, 0.5, 1.25, 0.002
INERTIA_ROLL = 1.5 * M * R * R       # I_a + m r^2 of a solid disk
#: Worst-case holding force (orientation unknown): SF m g sqrt(1 + 1 / mu^2), below the 60 N.
WORST = SF * M * G * math.sqrt(1.0 + 1.0 / MU ** 2)
MAX_MAGNET = 60.0
SIMULATOR = ('--ros-args', '-p', 'initial_heading:=[0.0, 1.0, 0.0]', '-p', 'cmd_timeout:=5.0')
BRIDGE = ('--ros-args', '-p', 'mass:=2.0', '-p', 'disk_radius:=0.2',
          '-p', 'friction_coefficient:=0.5', '-p', 'safety_factor:=1.25',
          '-p', 'rolling_resistance_arm:=0.002', '-p', 'publish_rate:=50.0',
          '-p', 'gravity:=[0.0, -9.81, 0.0]', '-p', 'cmd_timeout:=0.5',
          '-p', 'state_timeout:=0.5')


def climbing_torque(u1):
    """Return the bounds of the wheel torque climbing the wall at u1 while rolling [N m]."""
    static = INERTIA_ROLL * u1 + M * R * G
    # Rolling resistance: arm times the contact force, which is the magnet force on a wall.
    return static, static + ARM * MAX_MAGNET


@pytest.fixture
def probe():
    """Return a Probe following odom and the bridge's torques, magnet force and diagnostics."""
    p = Probe(topics=('odom',))
    p.torques, p.forces, p.diagnostics = [], [], []
    p.node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                               lambda m: p.torques.append(list(m.data)), RELIABLE)
    p.node.create_subscription(WrenchStamped, 'magnet/force',
                               lambda m: p.forces.append(-m.wrench.force.z), RELIABLE)
    p.node.create_subscription(DiagnosticArray, '/diagnostics',
                               lambda m: p.diagnostics.extend(m.status), RELIABLE)
    yield p
    p.close()


def test_a_killed_simulator_means_zero_torque_and_holding_and_no_old_plan_after(
        start_executable, probe):
    simulator = start_executable('simulator', *SIMULATOR)
    bridge = start_executable('command_bridge', *BRIDGE)
    probe.watch(bridge)
    probe.wait_odom(what='odometry from the simulator')
    probe.wait_subscribers(probe.cmd_pub, 'the simulator and the bridge on cmd_accel')
    probe.spin_until(lambda: probe.cmd_pub.get_subscription_count() >= 2, 'both subscribers')
    # A 30 s climb at 0.5 rad/s^2, queued in both nodes.
    start_ns = time.time_ns() + NS // 2
    probe.send_command(0.5, 0.0, start_ns)
    probe.send_command(0.0, 0.0, start_ns + 30 * NS)
    low, high = climbing_torque(0.5)
    probe.spin_until(lambda: probe.odom[-1].rolling_rate > 0.2 and probe.torques
                     and low - 1e-9 <= probe.torques[-1][0] <= high + 1e-9, 'the climb')
    os.kill(simulator.popen.pid, signal.SIGKILL)
    simulator.popen.wait(60)
    # The state is lost: zero torque, the worst-case holding force, a STALE status, and why.
    probe.diagnostics.clear()
    probe.spin_until(lambda: any('no odometry for more than 0.5 s' in d.message
                                 for d in probe.diagnostics), 'the STALE status')
    assert 'queued commands dropped' in bridge.stderr()
    probe.torques.clear()
    probe.forces.clear()
    probe.spin_until(lambda: len(probe.torques) >= 5 and len(probe.forces) >= 5,
                     'outputs without the simulator')
    assert all(t == [0.0, 0.0] for t in probe.torques[1:])
    assert all(f == pytest.approx(WORST, rel=1e-9) for f in probe.forces[1:])
    # A new simulator (at rest at the start): the bridge holds on the wall, the dead plan
    # (still 25 s to go) does not resume, and a new command is served.
    restarted = start_executable('simulator', *SIMULATOR)
    probe.watch(restarted)
    probe.odom.clear()
    probe.wait_odom(what='odometry from the restarted simulator')
    probe.diagnostics.clear()
    probe.spin_until(lambda: any('watchdog' in d.message and 'no odometry' not in d.message
                                 for d in probe.diagnostics), 'the bridge with its state back')
    probe.torques.clear()
    probe.forces.clear()
    probe.spin_for(1.0)
    assert len(probe.torques) >= 10
    # At rest heading up the wall: the holding torque m r |g|, not the plan's.
    assert all(t == [pytest.approx(M * R * G, rel=1e-9), 0.0] for t in probe.torques[1:]), \
        'the dead plan resumed'
    assert all(f == pytest.approx(SF * M * G / MU, rel=1e-9) for f in probe.forces[1:])
    low, high = climbing_torque(1.0)
    probe.spin_until(lambda: probe.send_command(1.0, 0.0) or probe.torques
                     and low - 1e-9 <= probe.torques[-1][0] <= high + 1e-9,
                     'torque for a new command')
