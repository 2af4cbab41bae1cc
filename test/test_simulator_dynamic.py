"""
The simulator node with ``model: dynamic`` alone, over real topics, against closed forms.

The test plays the command bridge: it publishes the torques on effort_controller/commands and
the coil current on magnet/current, and reads odom and the ``simulator: contact`` status on
/diagnostics. Expected motions are computed here from Newton's laws for a point mass on a
rolling disk (solid disk, no rolling resistance):

- on a vertical wall heading down with zero torque, sticking, it rolls down at
  m r^2 / (I_a + m r^2) |g| = 2/3 |g|;
- heading sideways it cannot roll: it holds while mu_s F >= m |g| and otherwise slides down at
  |g| - mu_k F / m;
- under a ceiling the magnet must carry the weight: with F < m |g| it detaches.

The magnet force of a current I is F_sat tanh(k I^2 / F_sat) (the bridge's magnet model), so
the test sets the current for a force with the inverse written out here.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseWithCovarianceStamped, WrenchStamped
from graph_probe import NS, Probe, quaternion_with_axes, refusal_line, RELIABLE, stamp_ns
import numpy as np
import pytest
from std_msgs.msg import Float64, Float64MultiArray

pytestmark = pytest.mark.ros

G = 9.81
M = 2.0
R = 0.05
MU_S, MU_K = 0.5, 0.4
GAIN, F_SAT = 20.0, 100.0
#: Relative tolerance of the measured accelerations against the closed forms.
ACCELERATION_TOLERANCE = 1e-6
CONTACT = 'simulator: contact'
#: A vertical wall x = 0, gravity -z in its plane; a solid disk without resistances. Sim time
#: (real time at most), so that a slow step on a loaded machine changes no stamp.
WALL = ('surface.kind:=plane', 'surface.point:=[0.0, 0.0, 0.0]',
        'surface.normal:=[1.0, 0.0, 0.0]', 'gravity:=[0.0, 0.0, -9.81]', f'mass:={M}',
        f'disk_radius:={R}', f'friction_coefficient:={MU_S}',
        f'kinetic_friction_coefficient:={MU_K}', 'rolling_resistance_arm:=0.0',
        'contact_patch_radius:=0.0', f'magnet_gain:={GAIN}',
        f'magnet_saturation_force:={F_SAT}', 'model:=dynamic', 'publish_clock:=true')


def current_for(force):
    """Coil current [A] for a magnet pull [N]: the inverse of F_sat tanh(k I^2 / F_sat)."""
    return math.sqrt(F_SAT * math.atanh(force / F_SAT) / GAIN)


class Plant:
    """The probe plus the bridge's outputs and the contact statuses."""

    def __init__(self):
        self.probe = Probe(topics=('odom',), radius=R)
        node = self.probe.node
        self.contact = []
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics,
                                 RELIABLE)
        self.torque_pub = node.create_publisher(Float64MultiArray, 'effort_controller/commands',
                                                RELIABLE)
        self.current_pub = node.create_publisher(Float64, 'magnet/current', RELIABLE)
        self.disturbance_pub = node.create_publisher(WrenchStamped, 'disturbance', RELIABLE)
        self.initial_pub = node.create_publisher(PoseWithCovarianceStamped, 'initialpose',
                                                 RELIABLE)

    def _on_diagnostics(self, msg):
        for status in msg.status:
            if status.name == CONTACT:
                values = {kv.key: float(kv.value) for kv in status.values}
                self.contact.append((stamp_ns(msg.header.stamp), status.message, values))

    def start(self, start_executable, *params):
        """Start the simulator; wait until it takes inputs; return the process."""
        args = ['--ros-args']
        for param in params:
            args += ['-p', param]
        simulator = start_executable('simulator', *args)
        self.probe.watch(simulator)
        self.probe.wait_odom(what='odometry from the simulator')
        self.probe.wait_subscribers(self.torque_pub, 'the simulator on the torques')
        self.probe.wait_subscribers(self.current_pub, 'the simulator on magnet/current')
        return simulator

    def send(self, wheel=0.0, steer=0.0, force=None, current=None):
        """Publish torques [N m] and the current for a magnet force [N] (or a raw current)."""
        self.torque_pub.publish(Float64MultiArray(data=[float(wheel), float(steer)]))
        if force is not None:
            current = current_for(force)
        if current is not None:
            self.current_pub.publish(Float64(data=float(current)))

    def reset(self, position, heading, normal):
        """Publish initialpose: at rest at ``position`` heading ``heading``."""
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = 'odom'
        p = msg.pose.pose.position
        p.x, p.y, p.z = (float(c) for c in position)
        o = msg.pose.pose.orientation
        o.x, o.y, o.z, o.w = (float(c) for c in quaternion_with_axes(heading, normal))
        self.initial_pub.publish(msg)

    def wait_mode(self, mode, after_ns=0, what=None):
        """Wait for a contact status beginning with ``mode`` stamped at or after ``after_ns``."""
        def found():
            return next((c for c in self.contact if c[0] >= after_ns and
                         c[1].startswith(mode)), None)
        self.probe.spin_until(lambda: found() is not None, what or f'contact {mode}')
        return found()

    def samples_after(self, position, count, tolerance=1e-9):
        """Wait for ``count`` odom samples from the first one at ``position`` on; return them."""
        def start():
            return next((i for i, s in enumerate(self.probe.odom)
                         if np.linalg.norm(s.position - position) <= tolerance), None)
        self.probe.spin_until(lambda: start() is not None and
                              len(self.probe.odom) >= start() + count,
                              f'{count} odometry samples from {position}')
        i = start()
        return self.probe.odom[i:i + count]


@pytest.fixture
def plant():
    """Return a Plant; close its probe afterwards."""
    p = Plant()
    yield p
    p.probe.close()


def fitted_acceleration(samples, axis):
    """Second time derivative of the position component ``axis``: quadratic least squares."""
    t = np.array([(s.stamp_ns - samples[0].stamp_ns) / NS for s in samples])
    z = np.array([s.position[axis] for s in samples])
    coefficients = np.polyfit(t, z - z[0], 2)
    residual = np.max(np.abs(np.polyval(coefficients, t) - (z - z[0])))
    assert residual < 1e-9, residual
    return 2.0 * coefficients[0]


@pytest.mark.parametrize('clock', ['sim', 'real'])
def test_released_heading_down_the_wall_it_rolls_at_two_thirds_g(start_executable, plant, clock):
    # In real time too: the odometry stamps are the physics times, whatever the executor's lag.
    simulator = plant.start(start_executable, *WALL, 'initial_position:=[0.0, 0.0, 0.0]',
                            'initial_heading:=[0.0, 0.0, -1.0]',
                            f'publish_clock:={clock == "sim"}'.lower())
    plant.probe.spin_until(lambda: 'disk radius' in simulator.stderr(), 'the start-up log')
    assert ('sim time on /clock' in simulator.stderr()) == (clock == 'sim')
    # Rolling at 2/3 g needs the traction m g / 3 = 6.5 N: 40 N of pull (mu_s F = 20 N) is ample.
    plant.send(force=40.0)
    plant.probe.spin_for(0.3)
    start = np.array([0.0, 0.0, 5.0])
    plant.reset(start, (0.0, 0.0, -1.0), (1.0, 0.0, 0.0))
    samples = plant.samples_after(start, 30)
    expected = M * R * R / (0.5 * M * R * R + M * R * R) * G
    assert -fitted_acceleration(samples, 2) == pytest.approx(expected,
                                                             rel=ACCELERATION_TOLERANCE)
    # Rolling without slip: the odometry speed is r w_r along the heading, joint angle = s / r.
    last = samples[-1]
    t = (last.stamp_ns - samples[0].stamp_ns) / NS
    assert last.linear[0] == pytest.approx(expected * t, rel=1e-6)
    assert abs(last.linear[1]) < 1e-9
    statuses = [c for c in plant.contact if c[0] >= samples[1].stamp_ns]
    assert statuses and all(c[1].startswith('stick') for c in statuses), statuses[-3:]
    values = statuses[-1][2]
    assert values['normal_force'] == pytest.approx(40.0, rel=1e-9)
    assert values['friction_limit'] == pytest.approx(MU_S * 40.0, rel=1e-9)
    assert values['traction'] == pytest.approx(M * G / 3.0, rel=1e-6)
    assert values['slip_speed'] == 0.0


def test_heading_sideways_it_holds_or_slides_at_g_minus_mu_k_f_over_m(start_executable, plant):
    simulator = plant.start(start_executable, *WALL, 'initial_position:=[0.0, 0.0, 0.0]',
                            'initial_heading:=[0.0, 1.0, 0.0]')
    # mu_s F = 0.5 * 40 N = 20 N >= m g = 19.62 N: it holds.
    plant.send(force=40.0)
    plant.probe.spin_for(0.3)
    start = np.array([0.0, 0.0, 5.0])
    plant.reset(start, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    held = plant.samples_after(start, 30)
    assert all(np.linalg.norm(s.position - start) < 1e-12 for s in held), held[-1].position
    assert plant.wait_mode('stick', held[1].stamp_ns)
    # mu_s F = 15 N < m g: it slides down at g - mu_k F / m, the wheel not turning.
    force = 30.0
    plant.send(force=force)
    event = plant.wait_mode('slip', held[-1].stamp_ns, 'the slip once the magnet weakened')
    after = [s for s in plant.probe.odom if s.stamp_ns >= event[0] + NS // 20]
    plant.probe.spin_until(lambda: len([s for s in plant.probe.odom
                                        if s.stamp_ns >= event[0] + NS // 20]) >= 30,
                           'odometry while sliding')
    after = [s for s in plant.probe.odom if s.stamp_ns >= event[0] + NS // 20][:30]
    expected = G - MU_K * force / M
    assert -fitted_acceleration(after, 2) == pytest.approx(expected, rel=ACCELERATION_TOLERANCE)
    assert all(abs(s.position[1]) < 1e-12 and abs(s.rolling_rate) < 1e-12 for s in after)
    # The body twist carries the true velocity: sideways in base_link (-z is -sigma here).
    assert after[-1].linear[1] < -0.1 and abs(after[-1].linear[0]) < 1e-9
    values = plant.contact[-1][2]
    assert values['traction'] == pytest.approx(MU_K * force, rel=1e-9)
    assert values['slip_speed'] > 0.0
    assert 'slip' in simulator.stderr()


def test_under_a_ceiling_with_too_little_current_it_detaches(start_executable, plant):
    ceiling = ('surface.normal:=[0.0, 0.0, -1.0]', 'initial_heading:=[1.0, 0.0, 0.0]',
               'initial_position:=[0.0, 0.0, 0.0]')
    simulator = plant.start(start_executable, *WALL, *ceiling)
    # F_c = F - m g: 30 N holds (and zero current has already dropped it: reset it).
    plant.send(force=30.0)
    plant.probe.spin_for(0.3)
    start = np.array([1.0, 0.0, 0.0])
    plant.reset(start, (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    held = plant.samples_after(start, 20)
    assert all(np.linalg.norm(s.position - start) < 1e-12 for s in held)
    assert plant.wait_mode('stick', held[1].stamp_ns)[2]['normal_force'] == \
        pytest.approx(30.0 - M * G, rel=1e-9)
    plant.send(force=15.0)
    detached = plant.wait_mode('detached', held[-1].stamp_ns, 'lift-off')
    # It stays where it fell, at rest, and keeps reporting detached.
    plant.probe.wait_odom(20)
    last = plant.probe.odom[-1]
    assert np.linalg.norm(last.position - start) < 1e-9 and last.at_rest(0.0)
    assert np.all(last.linear == 0.0)
    plant.probe.spin_until(lambda: plant.contact[-1][0] > detached[0] + NS // 10,
                           'periodic contact statuses')
    assert plant.contact[-1][1].startswith('detached')
    assert 'detached' in simulator.stderr()
    # initialpose puts it back; with enough current it sticks again.
    plant.send(force=30.0)
    plant.probe.spin_for(0.2)
    again = np.array([2.0, 0.0, 0.0])
    plant.reset(again, (1.0, 0.0, 0.0), (0.0, 0.0, -1.0))
    back = plant.samples_after(again, 10)
    assert plant.wait_mode('stick', back[0].stamp_ns)


def test_bad_inputs_are_refused_and_the_disk_keeps_its_inputs(start_executable, plant):
    simulator = plant.start(start_executable, *WALL, 'initial_position:=[0.0, 0.0, 0.0]',
                            'initial_heading:=[0.0, 1.0, 0.0]')
    plant.send(force=40.0)
    plant.probe.spin_for(0.3)
    start = np.array([0.0, 0.0, 1.0])
    plant.reset(start, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    plant.samples_after(start, 5)
    plant.torque_pub.publish(Float64MultiArray(data=[math.nan, 0.0]))
    plant.torque_pub.publish(Float64MultiArray(data=[1.0, 0.0, 0.0]))
    plant.torque_pub.publish(Float64MultiArray(data=[1e9, 0.0]))
    plant.current_pub.publish(Float64(data=math.inf))
    wrong = WrenchStamped()
    wrong.header.frame_id = 'base_link'
    wrong.wrench.force.z = -100.0
    plant.disturbance_pub.publish(wrong)
    bad = WrenchStamped()
    bad.header.frame_id = 'odom'
    bad.wrench.force.z = math.nan
    plant.disturbance_pub.publish(bad)
    # Logs are throttled per reason: torques (3 bad ones), current, frame, force.
    plant.probe.spin_until(lambda: all(f'{what} ignored' in simulator.stderr() for what in
                                       ('torques', 'magnet/current', 'disturbance')) and
                           simulator.stderr().count('ignored') >= 4, 'the refused inputs logged')
    assert 'expected 2' in simulator.stderr() or 'not finite' in simulator.stderr()
    # Still held by the last good current, not moving, publishing finite odometry.
    plant.probe.wait_odom(20)
    assert all(np.isfinite(s.position).all() for s in plant.probe.odom)
    assert np.linalg.norm(plant.probe.odom[-1].position - start) < 1e-12
    assert plant.contact[-1][1].startswith('stick')


def test_a_disturbance_beyond_the_friction_limit_slides_the_disk(start_executable, plant):
    floor = ('surface.normal:=[0.0, 0.0, 1.0]', 'initial_position:=[0.0, 0.0, 0.0]',
             'initial_heading:=[1.0, 0.0, 0.0]')
    plant.start(start_executable, *WALL, *floor)
    # On a floor without current F_c = m g; along the axle the disk cannot roll.
    push = 0.9 * MU_S * M * G
    msg = WrenchStamped()
    msg.header.frame_id = 'odom'
    msg.wrench.force.y = push
    plant.disturbance_pub.publish(msg)
    plant.probe.spin_for(0.3)
    plant.probe.wait_odom(10)
    assert np.linalg.norm(plant.probe.odom[-1].position) < 1e-12
    push = 1.5 * MU_S * M * G
    msg.wrench.force.y = push
    plant.disturbance_pub.publish(msg)
    event = plant.wait_mode('slip', 0, 'slip under the push')
    plant.probe.spin_until(lambda: len([s for s in plant.probe.odom
                                        if s.stamp_ns >= event[0] + NS // 20]) >= 30,
                           'odometry while sliding')
    after = [s for s in plant.probe.odom if s.stamp_ns >= event[0] + NS // 20][:30]
    expected = (push - MU_K * M * G) / M
    assert fitted_acceleration(after, 1) == pytest.approx(expected, rel=ACCELERATION_TOLERANCE)
    # A zero force clears it: kinetic friction stops the slide, then it sticks.
    msg.wrench.force.y = 0.0
    plant.disturbance_pub.publish(msg)
    plant.wait_mode('stick', after[-1].stamp_ns, 'stick once the push is gone')


@pytest.mark.parametrize('param, name', [
    ('model:=quasistatic', 'model'),
    ('plant.mass:=-1.0', 'plant.mass'),
    ('plant.kinetic_friction_coefficient:=0.9', 'plant.kinetic_friction_coefficient'),
    ('lockstep_period:=0.0015', 'lockstep_period'),
])
def test_bad_dynamic_parameters_stop_the_node(ros_env, param, name):
    params = ['model:=dynamic'] if name != 'model' else []
    line = refusal_line(ros_env, 'simulator', params + [param])
    assert line.startswith(f'simulator: invalid {name}:'), line


def test_plant_mass_overrides_the_bridges_belief(start_executable, plant):
    # The bridge believes 2 kg (mass); the robot really weighs 4 kg (plant.mass): 40 N of pull
    # held 2 kg (mu_s F = 20 N >= 19.6 N) but lets 4 kg slide, at g - mu_k F / 4 kg.
    simulator = plant.start(start_executable, *WALL, 'plant.mass:=4.0',
                            'initial_position:=[0.0, 0.0, 0.0]',
                            'initial_heading:=[0.0, 1.0, 0.0]')
    assert 'm 4 kg' in simulator.stderr()
    force = 40.0
    plant.send(force=force)
    plant.probe.spin_for(0.3)
    start = np.array([0.0, 0.0, 5.0])
    plant.reset(start, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    samples = plant.samples_after(start, 2)
    event = plant.wait_mode('slip', samples[0].stamp_ns, 'the heavier robot sliding')
    plant.probe.spin_until(lambda: len([s for s in plant.probe.odom
                                        if s.stamp_ns >= event[0] + NS // 20]) >= 30,
                           'odometry while sliding')
    after = [s for s in plant.probe.odom if s.stamp_ns >= event[0] + NS // 20][:30]
    assert -fitted_acceleration(after, 2) == pytest.approx(G - MU_K * force / 4.0,
                                                           rel=ACCELERATION_TOLERANCE)


def test_the_lockstep_waits_for_the_bridges_first_inputs_however_late(start_executable, plant):
    # lockstep_timeout 0.05 s, but no torque nor current for 2 s of wall time: sim time must not
    # start (the robot would fall off the wall without its magnet) ...
    plant.start(start_executable, *WALL, 'initial_position:=[0.0, 0.0, 0.5]',
                'initial_heading:=[0.0, 0.0, 1.0]', 'lockstep_period:=0.01',
                'lockstep_timeout:=0.05', 'real_time_factor:=1.0')
    first = plant.probe.odom[0].stamp_ns
    plant.probe.spin_for(2.0)
    assert {s.stamp_ns for s in plant.probe.odom} == {first}
    # ... and starts with them. Heading up, holding: tau = m r |g| against gravity, F = 49 N
    # (mu_s F = 24.5 N carries m |g| = 19.6 N): the disk stays where it is.
    plant.probe.node.create_timer(0.005, lambda: plant.send(wheel=M * R * G, force=49.0))
    plant.probe.spin_until(lambda: plant.probe.odom[-1].stamp_ns > first + NS // 2,
                           'half a second of sim time')
    last = plant.probe.odom[-1]
    np.testing.assert_allclose(last.position, [0.0, 0.0, 0.5], atol=1e-9)
