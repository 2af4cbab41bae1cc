"""
The command bridge as a managed node: transitions over the real lifecycle services.

The bridge runs as its own process with ``autostart:=false`` on a vertical wall (the plane
z = 0 with gravity along -y, heading +y up the wall); the test's node feeds it odometry at rest,
drives ``configure``, ``activate``, ``deactivate``, ``cleanup`` and ``shutdown`` through
``command_bridge/change_state``, reads ``command_bridge/get_state``, and checks the torques
(``effort_controller/commands``) and the magnet current (``magnet/current``) in each state
against the closed forms of docs/command_bridge.md, computed here.
"""

import math

from graph_probe import NS, Probe, quaternion_with_axes, refusal_line, RELIABLE, set_stamp
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from nav_msgs.msg import Odometry
import pytest
from std_msgs.msg import Float64, Float64MultiArray

pytestmark = pytest.mark.ros

G, M, R, MU, SF = 9.81, 2.0, 0.2, 0.5, 1.25
GAIN, SATURATION = 20.0, 100.0                  # magnet model defaults: k [N/A^2], F_sat [N]
#: Climbing the wall from rest: u1 [rad/s^2].
U1 = 1.0
WALL = ('-p', 'gravity:=[0.0, -9.81, 0.0]', '-p', f'mass:={M}', '-p', f'disk_radius:={R}',
        '-p', 'publish_rate:=50.0', '-p', 'cmd_timeout:=60.0', '-p', 'state_timeout:=60.0')
#: Torques and current are sums of products of the parameters: equal to round-off.
TOLERANCE = 1e-9
PRIMARY_STATES = {'unconfigured': State.PRIMARY_STATE_UNCONFIGURED,
                  'inactive': State.PRIMARY_STATE_INACTIVE,
                  'active': State.PRIMARY_STATE_ACTIVE,
                  'finalized': State.PRIMARY_STATE_FINALIZED}
#: Wall time with no output at all that shows a state publishes nothing [s].
QUIET = 1.5


def magnet_current(force):
    """Invert F(I) = F_sat tanh(k I^2 / F_sat): the current for a magnet force [A]."""
    return math.sqrt(SATURATION * math.atanh(force / SATURATION) / GAIN)


#: At rest on the wall heading up: F_hold = SF m |g_t| / mu (g . n = 0).
HOLDING = SF * M * G / MU
#: Climbing at U1 from rest: |a_t - g_t| = r u1 + g, so F_req = SF m (r u1 + g) / mu.
CLIMBING = SF * M * (R * U1 + G) / MU
#: The wheel torque climbing from rest: (I_a + m r^2) u1 - m r (g . gamma), I_a = m r^2 / 2
#: (the rolling resistance vanishes at w_r = 0: tanh(0)).
CLIMB_TORQUE = 1.5 * M * R * R * U1 + M * R * G


class LifecycleProbe(Probe):
    """A Probe with the bridge's outputs, its lifecycle clients and odometry at rest."""

    def __init__(self):
        super().__init__(topics=())
        self.torques, self.currents = [], []
        node = self.node
        node.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 lambda m: self.torques.append(list(m.data)), RELIABLE)
        node.create_subscription(Float64, 'magnet/current',
                                 lambda m: self.currents.append(m.data), RELIABLE)
        self.change = node.create_client(ChangeState, 'command_bridge/change_state')
        self.get = node.create_client(GetState, 'command_bridge/get_state')
        self.odom_timer = node.create_timer(0.05, self._publish_odometry)

    def _publish_odometry(self):
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
        set_stamp(msg.header, self.node.get_clock().now().nanoseconds)
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quaternion_with_axes((0, 1, 0), (0, 0, 1)))
        self.odom_pub.publish(msg)

    def call(self, client, request, what):
        """Call a service and wait for its response."""
        self.spin_until(lambda: client.service_is_ready(), f'the service of {what}')
        future = client.call_async(request)
        self.spin_until(future.done, what)
        return future.result()

    def transition(self, transition_id):
        """Ask for a transition; return whether the bridge accepted it."""
        request = ChangeState.Request(transition=Transition(id=transition_id))
        return self.call(self.change, request, f'transition {transition_id}').success

    def state(self):
        """Return the bridge's lifecycle state label; check it agrees with the state id."""
        state = self.call(self.get, GetState.Request(), 'get_state').current_state
        assert PRIMARY_STATES[state.label] == state.id, state
        return state.label

    def fresh_outputs(self, count=5):
        """Drop what was received, wait for ``count`` new torques and currents; return them."""
        self.torques.clear()
        self.currents.clear()
        self.spin_until(lambda: len(self.torques) >= count and len(self.currents) >= count,
                        'the bridge outputs')
        # The first may have been computed before the last event: keep the later ones.
        return self.torques[1:], self.currents[1:]

    def wait_state(self):
        """Wait until the bridge has the odometry: no longer the worst-case magnet."""
        # Configured, the bridge starts without a state (worst-case force) until odom arrives.
        self.spin_until(lambda: self.currents and self.currents[-1] == pytest.approx(
            magnet_current(HOLDING), abs=TOLERANCE), 'the holding current for the wall')

    def bridge_publishers(self):
        """Return how many publishers the torque and magnet topics have."""
        return (self.node.count_publishers('effort_controller/commands')
                + self.node.count_publishers('magnet/current'))


@pytest.fixture
def probe():
    """Return a LifecycleProbe."""
    p = LifecycleProbe()
    yield p
    p.close()


def assert_holding(torques, currents):
    # At rest heading up the wall: brake (nothing to brake) and hold, tau_roll = -m r (g . gamma)
    # = m r |g|, tau_steer = 0.
    assert all(t == [pytest.approx(M * R * G, abs=TOLERANCE), 0.0] for t in torques), torques
    assert all(c == pytest.approx(magnet_current(HOLDING), abs=TOLERANCE) for c in currents)


def test_transitions_over_services_with_torques_and_magnet_in_each_state(
        start_executable, probe):
    bridge = start_executable('command_bridge', '--ros-args', '-p', 'autostart:=false', *WALL)
    probe.watch(bridge)

    # Unconfigured: lifecycle services only, no publisher, nothing received.
    assert probe.state() == 'unconfigured'
    probe.spin_for(QUIET)
    assert probe.bridge_publishers() == 0
    assert probe.torques == [] and probe.currents == []

    # Inactive: the holding torque and current for the wall; commands refused.
    assert probe.transition(Transition.TRANSITION_CONFIGURE)
    assert probe.state() == 'inactive'
    probe.wait_subscribers(probe.cmd_pub, 'the bridge on cmd_accel')
    probe.wait_state()
    assert_holding(*probe.fresh_outputs())
    probe.send_command(U1, 0.0)
    probe.spin_until(lambda: 'the bridge is inactive (lifecycle)' in bridge.stderr(),
                     'the refusal log line')
    assert_holding(*probe.fresh_outputs())

    # Active: the climbing torque and magnet of the command.
    assert probe.transition(Transition.TRANSITION_ACTIVATE)
    assert probe.state() == 'active'
    probe.send_command(U1, 0.0)
    probe.spin_until(lambda: probe.torques and probe.torques[-1][0] == pytest.approx(
        CLIMB_TORQUE, abs=TOLERANCE), 'the climb torque')
    torques, currents = probe.fresh_outputs()
    assert all(t == pytest.approx([CLIMB_TORQUE, 0.0], abs=TOLERANCE) for t in torques)
    assert all(c == pytest.approx(magnet_current(CLIMBING), abs=TOLERANCE) for c in currents)

    # Deactivated mid-command: holding at once, the command dropped, new ones refused.
    assert probe.transition(Transition.TRANSITION_DEACTIVATE)
    assert probe.state() == 'inactive'
    assert_holding(*probe.fresh_outputs())
    probe.send_command(U1, 0.0)
    assert_holding(*probe.fresh_outputs(count=10))
    # Active again: the dropped command does not resume, a new one drives.
    assert probe.transition(Transition.TRANSITION_ACTIVATE)
    assert_holding(*probe.fresh_outputs(count=10))
    probe.send_command(U1, 0.0)
    probe.spin_until(lambda: probe.torques and probe.torques[-1][0] == pytest.approx(
        CLIMB_TORQUE, abs=TOLERANCE), 'the new climb')

    # Cleaned up: the publishers are gone and nothing arrives; configure brings them back.
    assert probe.transition(Transition.TRANSITION_DEACTIVATE)
    assert probe.transition(Transition.TRANSITION_CLEANUP)
    assert probe.state() == 'unconfigured'
    probe.spin_until(lambda: probe.bridge_publishers() == 0, 'the publishers gone')
    probe.torques.clear()
    probe.currents.clear()
    probe.spin_for(QUIET)
    assert probe.torques == [] and probe.currents == []
    assert probe.transition(Transition.TRANSITION_CONFIGURE)
    probe.wait_state()
    assert_holding(*probe.fresh_outputs())

    # A transition that does not start from this state is refused, the state kept.
    assert not probe.transition(Transition.TRANSITION_DEACTIVATE)
    assert probe.state() == 'inactive'

    # Shut down: the bridge stops publishing, finalized.
    assert probe.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
    assert probe.state() == 'finalized'
    probe.spin_until(lambda: probe.bridge_publishers() == 0, 'the publishers gone')
    assert bridge.poll() is None


def test_autostart_is_active_at_start_up(start_executable, probe):
    bridge = start_executable('command_bridge', '--ros-args', *WALL)
    probe.watch(bridge)
    assert probe.state() == 'active'
    probe.wait_state()
    assert_holding(*probe.fresh_outputs())
    # Stamped ahead: until then the bridge holds the wheel against gravity, m r g.
    probe.send_command(U1, 0.0, probe.node.get_clock().now().nanoseconds + NS // 2)
    probe.spin_until(lambda: probe.torques and probe.torques[-1][0] == pytest.approx(
        M * R * G, abs=TOLERANCE), 'the holding torque before the command')
    probe.spin_until(lambda: probe.torques[-1] == pytest.approx([CLIMB_TORQUE, 0.0],
                                                                abs=TOLERANCE),
                     'the climb torque')


@pytest.mark.parametrize('autostart', ['true', 'false'])
def test_a_bad_parameter_stops_the_bridge_at_start_up_in_one_line(ros_env, autostart):
    line = refusal_line(ros_env, 'command_bridge', [f'autostart:={autostart}', 'mass:=-1.0'])
    assert line.startswith('command_bridge: invalid mass: -1.0') and '[0.001, 10000]' in line
