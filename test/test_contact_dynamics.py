"""
The dynamic model (stick, slip, lift-off) against closed forms worked out here, offline.

Closed forms (point mass m at the contact, wheel inertia I_a, no resistances unless stated):
released on a vertical wall heading down it rolls at m r^2 / (I_a + m r^2) |g|; heading
sideways it cannot roll, holds if mu_s F >= m |g| and otherwise slides down at
|g| - mu_k F / m; sliding down with mu_k F > m |g| it stops after v0 / (mu_k F / m - |g|);
on a floor, rolling at w_r while the steering rate grows at u2, sticking needs m r w_r w_s,
so it starts to slip when that reaches mu_s F_c; under a ceiling F_c = F - m |g|. The chain
test runs the paper's plans through the bridge's torque law and back through this model.
"""

import math

import numpy as np
import pytest
from robots import strong_robot
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.model.dynamics import DiskState, max_invariant_residual
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.actuation import actuate
from rolling_disk_ros.core.robot.contact_dynamics import DETACHED, dynamic_state_from, \
    DynamicInputs, DynamicModel, DynamicState, kinematic_state, SLIP, STICK
from rolling_disk_ros.core.surfaces import make_surface

G = 9.81
M = 2.0
R = 0.05
MU = 0.5
#: The dynamic model follows the closed-form motions to this (relative).
CLOSED_FORM = 1e-6
#: Switch instants are located to 1e-12 s; summed substep times add round-off.
SWITCH_TIME = 1e-9
#: The chain bridge -> model while sticking (relative).
CHAIN = 1e-9
WALL = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
DOWN = np.array([0.0, 0.0, -1.0])
SIDEWAYS = np.array([0.0, 1.0, 0.0])


def at(position, heading, w_r=0.0, w_s=0.0, slip=(0.0, 0.0, 0.0), mode=STICK):
    """Return a dynamic state."""
    return DynamicState(np.asarray(position, float), np.asarray(heading, float), w_r, w_s,
                        np.asarray(slip, float), mode=mode)


@pytest.mark.parametrize('inertia', [None, 0.3 * M * R * R])
def test_released_heading_down_a_wall_it_rolls_at_the_closed_form_acceleration(inertia):
    bot = strong_robot(wheel_inertia=inertia)
    i_a = bot.wheel_inertia
    accel = M * R * R / (i_a + M * R * R) * G
    if inertia is None:
        assert accel == pytest.approx(2.0 / 3.0 * G, rel=1e-15)
    model = DynamicModel(WALL, bot)
    state = at((0.0, 0.0, 0.0), DOWN)
    inputs = DynamicInputs(magnet_force=30.0)  # mu F = 15 N > m |g| (1 - 2/3) = 6.5 N
    t = 0.0
    for duration in (0.3, 0.45, 0.25):
        state, events = model.advance(state, inputs, duration)
        t += duration
        assert events == [] and state.mode == STICK
        assert state.position[2] == pytest.approx(-0.5 * accel * t * t, rel=CLOSED_FORM)
        assert abs(state.position[0]) < 1e-15 and abs(state.position[1]) < 1e-15
        assert R * state.rolling_rate == pytest.approx(accel * t, rel=CLOSED_FORM)
        assert state.roll_angle == pytest.approx(0.5 * accel * t * t / R, rel=CLOSED_FORM)
        np.testing.assert_allclose(model.velocity(state), [0.0, 0.0, -accel * t],
                                   rtol=CLOSED_FORM, atol=1e-15)
    report = model.report(state, inputs)
    # Sticking needs f . gamma = m (a - |g|): the friction holds back a third of the weight.
    assert report.traction == pytest.approx(M * (G - accel), rel=1e-9)
    assert report.friction_limit == pytest.approx(MU * 30.0, rel=1e-12)
    assert report.normal_force == pytest.approx(30.0, rel=1e-12) and report.slip_speed == 0.0


def test_heading_down_with_too_weak_a_magnet_it_slips_at_once():
    # Sticking needs m |g| / 3 (solid disk); mu F = 5 N is less.
    model = DynamicModel(WALL, strong_robot())
    state, events = model.advance(at((0.0, 0.0, 0.0), DOWN), DynamicInputs(magnet_force=10.0),
                                  0.2)
    assert events == [(0.0, SLIP)] and state.mode == SLIP
    # Sliding: m a = m |g| - mu F along -z, and the wheel spun up by r mu F / I_a.
    accel = G - MU * 10.0 / M
    assert state.position[2] == pytest.approx(-0.5 * accel * 0.04, rel=CLOSED_FORM)
    i_a = M * R * R / 2.0
    assert state.rolling_rate == pytest.approx(R * MU * 10.0 / i_a * 0.2, rel=CLOSED_FORM)


@pytest.mark.parametrize('mu_k', [None, 0.3])
@pytest.mark.parametrize('excess', [1.0, 1.05])
def test_heading_sideways_it_holds_when_mu_s_f_carries_the_weight(mu_k, excess):
    bot = strong_robot(kinetic_friction_coefficient=mu_k)
    force = excess * M * G / MU
    model = DynamicModel(WALL, bot)
    start = at((0.0, 0.2, 0.1), SIDEWAYS)
    state, events = model.advance(start, DynamicInputs(magnet_force=force), 1.0)
    assert events == [] and state.mode == STICK
    np.testing.assert_array_equal(state.position, start.position)
    np.testing.assert_array_equal(state.heading, start.heading)
    assert state.rolling_rate == 0.0 and state.steering_rate == 0.0


@pytest.mark.parametrize('mu_k', [None, 0.3])
def test_heading_sideways_with_a_weak_magnet_it_slides_down_at_g_minus_mu_k_f_over_m(mu_k):
    bot = strong_robot(kinetic_friction_coefficient=mu_k)
    mu_k = bot.kinetic_friction_coefficient
    force = 0.8 * M * G / MU
    accel = G - mu_k * force / M
    model = DynamicModel(WALL, bot)
    state, events = model.advance(at((0.0, 0.2, 0.1), SIDEWAYS), DynamicInputs(magnet_force=force),
                                  0.6)
    assert events == [(0.0, SLIP)] and state.mode == SLIP
    assert state.position[2] - 0.1 == pytest.approx(-0.5 * accel * 0.36, rel=CLOSED_FORM)
    assert state.position[1] == 0.2 and state.position[0] == 0.0
    np.testing.assert_allclose(state.slip_velocity, [0.0, 0.0, -accel * 0.6], rtol=CLOSED_FORM)
    np.testing.assert_allclose(model.velocity(state), state.slip_velocity, atol=1e-15)
    # The wheel does not turn (the friction acts across it): its angle is no longer distance / r.
    assert state.rolling_rate == 0.0 and state.roll_angle == 0.0
    np.testing.assert_array_equal(state.heading, SIDEWAYS)
    report = model.report(state, DynamicInputs(magnet_force=force))
    assert report.traction == pytest.approx(mu_k * force, rel=1e-12)
    assert report.slip_speed == pytest.approx(accel * 0.6, rel=CLOSED_FORM)


def test_a_slide_that_friction_stops_sticks_at_the_closed_form_instant():
    force = 1.6 * M * G / MU
    decel = MU * force / M - G
    v0 = 0.8
    model = DynamicModel(WALL, strong_robot())
    start = at((0.0, 0.0, 0.0), SIDEWAYS, slip=(0.0, 0.0, -v0), mode=SLIP)
    state, events = model.advance(start, DynamicInputs(magnet_force=force), 0.5)
    stop = v0 / decel
    assert [mode for _, mode in events] == [STICK]
    assert events[0][0] == pytest.approx(stop, abs=SWITCH_TIME)
    assert state.mode == STICK and not np.any(state.slip_velocity)
    assert state.position[2] == pytest.approx(-0.5 * v0 * v0 / decel, rel=CLOSED_FORM)


def test_slip_starts_when_the_turn_needs_more_than_mu_s_f_c():
    floor = make_surface('plane', {})
    bot = strong_robot()
    model = DynamicModel(floor, bot)
    w_r, w_s0, u2, magnet = 20.0, 0.1, 2.0, 5.0
    normal_force = magnet + M * G
    onset = (MU * normal_force / (M * R * w_r) - w_s0) / u2
    inputs = DynamicInputs(steer_torque=bot.steer_inertia * u2, magnet_force=magnet)
    start = at((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), w_r, w_s0)
    state, events = model.advance(start, inputs, 3.5)
    assert [mode for _, mode in events] == [SLIP]
    assert events[0][0] == pytest.approx(onset, abs=SWITCH_TIME)
    # Up to the onset the steering rate grew at u2 and the disk rolled on a circle.
    assert state.steering_rate == pytest.approx(w_s0 + u2 * 3.5, rel=1e-12)
    # It skids outwards of the turn: the slip points along -sigma, away from the centre.
    sigma = np.cross([0.0, 0.0, 1.0], state.heading)
    assert float(state.slip_velocity @ sigma) < 0.0
    assert model.report(state, inputs).traction == pytest.approx(MU * normal_force, rel=1e-12)


def test_under_a_ceiling_too_little_magnet_detaches_at_once_and_the_disk_stops():
    ceiling = make_surface('plane', {'point': (0.0, 0.0, 2.0), 'normal': (0.0, 0.0, -1.0)})
    model = DynamicModel(ceiling, strong_robot())
    start = at((0.3, 0.0, 2.0), (1.0, 0.0, 0.0), w_r=4.0, w_s=0.5)
    hold = DynamicInputs(magnet_force=1.2 * M * G)
    state, events = model.advance(start, hold, 0.01)
    assert events == [] and state.mode == STICK
    assert model.report(state, hold).normal_force == pytest.approx(0.2 * M * G, rel=1e-12)
    # The next physics step has too little pull: F_c = F - m |g| < 0 from its start.
    weak = DynamicInputs(magnet_force=0.9 * M * G)
    assert model.report(state, weak).normal_force == pytest.approx(-0.1 * M * G, rel=1e-12)
    fallen, events = model.advance(state, weak, 0.01)
    assert events == [(0.0, DETACHED)] and fallen.mode == DETACHED
    np.testing.assert_array_equal(fallen.position, state.position)
    np.testing.assert_array_equal(fallen.heading, state.heading)
    assert fallen.rolling_rate == 0.0 and fallen.steering_rate == 0.0
    assert not np.any(model.velocity(fallen))
    # Detached stays detached, whatever the inputs, until the caller resets the state.
    again, events = model.advance(fallen, hold, 1.0)
    assert events == [] and again is fallen
    report = model.report(fallen, hold)
    assert report.mode == DETACHED and report.traction == 0.0


def test_lift_off_inside_a_step_is_located_like_fine_steps_find_it():
    # Over the top of a sphere with no magnet: F_c = m |g| cos(theta) - m v^2 / R falls to zero
    # as the disk runs down; it slips first (the slope asks for more traction), then lifts off.
    sphere = make_surface('sphere', {'radius': 1.0})
    model = DynamicModel(sphere, strong_robot())
    start = at((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), w_r=1.0 / R)
    inputs = DynamicInputs()
    coarse, events = model.advance(start, inputs, 2.0)
    assert [mode for _, mode in events][-1] == DETACHED
    assert [mode for _, mode in events] == [SLIP, DETACHED]
    fine_step = 1e-4
    state, t, fine = start, 0.0, []
    while state.mode != DETACHED and t < 2.0:
        state, switched = model.advance(state, inputs, fine_step)
        fine.extend((t + dt, mode) for dt, mode in switched)
        t += fine_step
    assert [mode for _, mode in fine] == [mode for _, mode in events]
    for (t_coarse, _), (t_fine, _) in zip(events, fine):
        assert t_coarse == pytest.approx(t_fine, abs=2e-6)
    np.testing.assert_allclose(coarse.position, state.position, atol=1e-6)


def test_invariants_hold_at_round_off_while_slipping_on_a_sphere():
    sphere = make_surface('sphere', {'radius': 2.0})
    bot = strong_robot(rolling_resistance_arm=0.002, contact_patch_radius=0.005,
                       kinetic_friction_coefficient=0.35)
    model = DynamicModel(sphere, bot)
    x = np.array([1.0, 1.0, math.sqrt(2.0)])
    heading = np.cross(x / 2.0, [0.0, 0.0, 1.0])
    state = at(x, heading / np.linalg.norm(heading), w_r=30.0, w_s=0.4)
    inputs = DynamicInputs(wheel_torque=-0.5, steer_torque=0.02, magnet_force=25.0,
                           disturbance=(0.0, 3.0, 0.0))
    modes = set()
    for _ in range(20):
        state, events = model.advance(state, inputs, 0.05)
        modes.update(mode for _, mode in events)
        assert max_invariant_residual(sphere, state.position, state.heading) < 1e-13
        assert abs(float(state.slip_velocity @ sphere.normal(state.position))) < 1e-13
    assert SLIP in modes


def test_a_tangential_disturbance_accelerates_a_sticking_disk_like_gravity():
    floor = make_surface('plane', {})
    bot = strong_robot()
    model = DynamicModel(floor, bot)
    push = 3.0
    state, events = model.advance(at((0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
                                  DynamicInputs(magnet_force=5.0, disturbance=(push, 0.0, 0.0)),
                                  0.5)
    # (I_a + m r^2) w_r' = r push; the contact point moves at r w_r'.
    accel = R * R * push / (bot.wheel_inertia + M * R * R)
    assert events == [] and state.mode == STICK
    assert state.position[0] == pytest.approx(0.5 * accel * 0.25, rel=CLOSED_FORM)
    assert R * state.rolling_rate == pytest.approx(accel * 0.5, rel=CLOSED_FORM)


def test_inside_a_horizontal_pipe_the_top_hangs_on_the_magnet():
    pipe = make_surface('cylinder', {'radius': 0.5, 'side': 'inside'})
    bot = strong_robot(gravity=(0.0, -G, 0.0))
    model = DynamicModel(pipe, bot)
    top = at((0.0, 0.5, 0.0), (0.0, 0.0, 1.0))
    assert model.report(top, DynamicInputs(magnet_force=1.1 * M * G)).normal_force == \
        pytest.approx(0.1 * M * G, rel=1e-12)
    held, events = model.advance(top, DynamicInputs(magnet_force=1.1 * M * G), 0.2)
    assert events == [] and np.array_equal(held.position, top.position)
    _, events = model.advance(top, DynamicInputs(magnet_force=0.9 * M * G), 0.2)
    assert events == [(0.0, DETACHED)]
    # At the bottom, gravity presses the robot on: no magnet needed.
    bottom = at((0.0, -0.5, 0.0), (0.0, 0.0, 1.0))
    assert model.report(bottom, DynamicInputs()).normal_force == pytest.approx(M * G, rel=1e-12)


def example(name):
    """Return (surface, robot, plan) of config/<name>.yaml with the bridge's robot defaults."""
    from rolling_disk_ros.bags.surface_json import surface_from_parameters
    from rolling_disk_ros.core.robot.parameter_specs import robot_from_values
    values = read_parameters(config_path(name))
    radius = values['disk_radius']
    surface = surface_from_parameters(values)
    plan = plan_maneuver(surface, radius, values['initial_position'], values['initial_heading'],
                         values['example.goal_position'], values['example.goal_heading'],
                         values['phase_time'])
    return surface, robot_from_values(values, radius), plan


@pytest.mark.parametrize('name', ['flat', 'sphere'])
def test_the_bridge_torques_give_back_the_commanded_accelerations_while_sticking(name):
    surface, bot, plan = example(name)
    assert bot.rolling_resistance_arm > 0.0 and bot.contact_patch_radius > 0.0
    model = DynamicModel(surface, bot)
    run = simulate(surface, bot.disk_radius, plan.start, plan.segments, sample_time=0.02)
    peak = max(max(abs(s.u1), abs(s.u2)) for s in plan.segments)
    checked = 0
    for x, gamma, (w_r, w_s), t in zip(run.positions, run.headings, run.rates, run.times):
        for u1, u2 in {plan.input_at(t), plan.input_at(max(t - 1e-9, 0.0))}:
            state = DiskState(x, gamma, w_r, w_s)
            out = actuate(bot, surface, state, u1, u2)
            assert not out.adhesion_limited and not out.torque_saturated
            inputs = DynamicInputs(out.wheel_torque, out.steer_torque, out.magnet_force)
            sticking = dynamic_state_from(state)
            report = model.report(sticking, inputs)
            assert report.normal_force > 0.0 and report.traction < report.friction_limit
            assert report.normal_force == pytest.approx(out.contact_force, rel=1e-12)
            a1, a2 = model.accelerations(sticking, inputs)
            assert a1 == pytest.approx(u1, rel=CHAIN, abs=CHAIN * peak)
            assert a2 == pytest.approx(u2, rel=CHAIN, abs=CHAIN * peak)
            checked += 1
    assert checked > 300


def test_dynamic_state_from_and_back_keep_pose_rates_and_angles():
    disk = DiskState(np.array([1.0, 2.0, 0.0]), np.array([0.0, 1.0, 0.0]), 1.5, -0.2, 3.0, 0.7)
    state = dynamic_state_from(disk)
    assert state.mode == STICK and not np.any(state.slip_velocity)
    back = kinematic_state(state)
    for field in ('rolling_rate', 'steering_rate', 'roll_angle', 'steer_angle'):
        assert getattr(back, field) == getattr(disk, field)
    np.testing.assert_array_equal(back.position, disk.position)
    np.testing.assert_array_equal(back.heading, disk.heading)


@pytest.mark.parametrize('changes, name', [
    ({'magnet_force': -1.0}, 'magnet_force'), ({'wheel_torque': math.nan}, 'wheel_torque'),
    ({'steer_torque': math.inf}, 'steer_torque'), ({'disturbance': (0.0, 1.0)}, 'disturbance'),
    ({'disturbance': (0.0, math.nan, 0.0)}, 'disturbance')])
def test_bad_inputs_name_themselves(changes, name):
    with pytest.raises(InvalidParameterError) as info:
        DynamicInputs(**changes)
    assert info.value.name == name


def test_an_unknown_mode_is_refused():
    with pytest.raises(InvalidParameterError, match='stick | slip | detached'):
        at((0.0, 0.0, 0.0), SIDEWAYS, mode='sliding')


def test_a_torque_below_the_pivot_scrub_creeps_at_the_smooth_sign_equilibrium():
    # I_s w_s' = tau - S tanh(w_s / w_e) with S = (2/3) mu F_c a: w_s -> w_e atanh(tau / S),
    # reached at the rate S / (I_s w_e) = 6500 1/s here, far beyond what 1 ms RK4 steps bear.
    bot = strong_robot(contact_patch_radius=0.005, friction_smoothing_rate=0.01)
    model = DynamicModel(WALL, bot)
    force = 49.0
    scrub = (2.0 / 3.0) * MU * force * 0.005
    assert scrub / (bot.steer_inertia * 0.01) > 6000.0
    state, events = model.advance(at((0.0, 0.0, 0.0), SIDEWAYS),
                                  DynamicInputs(steer_torque=0.5 * scrub, magnet_force=force),
                                  0.1)
    assert events == [] and state.mode == STICK
    assert state.steering_rate == pytest.approx(0.01 * math.atanh(0.5), rel=1e-9)
