"""
The torque law and the bridge's output against hand computations; ``phase_time: auto`` on a wall.

Every expected value is derived here from the physics (docs/command_bridge.md), written out with
plain floats for each case: contact geometry, the point-mass force balance, the torque
expressions. None is copied from the code under test.
"""

import math

import numpy as np
import pytest

from robots import bridge_robot, strong_robot
from rolling_disk_ros.core.base.errors import InfeasiblePlanError, InvalidParameterError
from rolling_disk_ros.core.feasibility.phase_time import plan_load, shortest_feasible_phase_time
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.actuation import _actuate, _contact, actuate, actuate_ahead, \
    hold, hold_without_state
from rolling_disk_ros.core.robot.contact_dynamics import dynamic_state_from, DynamicInputs, \
    DynamicModel
from rolling_disk_ros.core.robot.parameters import MagnetModel
from rolling_disk_ros.core.robot.torque_law import contact_normal_force, holding_force, \
    limit_margin, required_magnet_force, rolling_torque, steering_torque, \
    worst_case_holding_force
from rolling_disk_ros.core.surfaces import make_surface

REL = 1e-9
G = 9.81
M = 2.0
R = 0.05
MU = 0.5
SF = 1.25
ARM = 0.002
PATCH = 0.005
EPS = 0.01
MAGNET = MagnetModel(gain=20.0, saturation_force=400.0)


def robot(gravity=(0.0, 0.0, -G), **changes):
    """Return a 2 kg robot with r = 5 cm, mu 0.5, SF 1.25 and generous limits."""
    return strong_robot(gravity, **{'rolling_resistance_arm': ARM, 'contact_patch_radius': PATCH,
                                    **changes})


I_A = M * R * R / 2.0
I_S = M * R * R / 4.0


def close(actual, expected):
    """Assert relative (or, near zero, absolute) agreement to REL."""
    assert actual == pytest.approx(expected, rel=REL, abs=1e-12), (actual, expected)


def hand(g_n, g_t_vec, a_t_vec, v, kappa, g_gamma, u1, u2, w_r, w_s, f_max=300.0):
    """Write the model out: magnet setpoint, contact force and both torques."""
    diff = [a - b for a, b in zip(a_t_vec, g_t_vec)]
    traction = math.sqrt(sum(c * c for c in diff))
    g_t = math.sqrt(sum(c * c for c in g_t_vec))
    required = SF * M * (traction / MU + g_n + v * v * kappa)
    holding = max(0.0, SF * M * (g_t / MU + g_n))
    magnet = min(max(required, holding, 0.0), f_max)
    contact = magnet - M * g_n - M * v * v * kappa
    wheel = (I_A + M * R * R) * u1 - M * R * g_gamma \
        + ARM * max(contact, 0.0) * math.tanh(w_r / EPS)
    steer = I_S * u2 + 2.0 / 3.0 * MU * max(contact, 0.0) * PATCH * math.tanh(w_s / EPS)
    return required, holding, magnet, contact, wheel, steer


def check_case(surface, gravity, x, gamma, w_r, w_s, u1, u2, expected):
    """Run actuate and compare with the hand values ``expected``."""
    out = actuate(robot(gravity), surface, DiskState(np.array(x), np.array(gamma), w_r, w_s),
                  u1, u2)
    required, holding, magnet, contact, wheel, steer = expected
    close(out.required_magnet_force, required)
    close(out.holding_force, holding)
    close(out.magnet_force, magnet)
    close(out.contact_force, contact)
    close(out.wheel_torque_demand, wheel)
    close(out.steer_torque_demand, steer)
    close(out.wheel_torque, wheel)
    close(out.steer_torque, steer)
    current = math.sqrt(MAGNET.saturation_force / MAGNET.gain
                        * math.atanh(magnet / MAGNET.saturation_force))
    close(out.magnet_current, current)
    assert out.feasible and not out.adhesion_limited and not out.torque_saturated
    return out


FLOOR = make_surface('plane', {'normal': (0.0, 0.0, 1.0)})
WALL = make_surface('plane', {'normal': (1.0, 0.0, 0.0)})
CEILING = make_surface('plane', {'point': (0.0, 0.0, 3.0), 'normal': (0.0, 0.0, -1.0)})
SPHERE = make_surface('sphere', {'radius': 2.0})


def test_floor_at_rest_needs_no_magnet():
    # n = +z, g . n = -9.81, no tangential gravity: the requirement is negative, F_c = m g.
    out = check_case(FLOOR, (0.0, 0.0, -G), (1.0, 2.0, 0.0), (1.0, 0.0, 0.0), 0.0, 0.0,
                     0.0, 0.0, (-SF * M * G, 0.0, 0.0, M * G, 0.0, 0.0))
    assert out.magnet_force == 0.0 and out.wheel_torque == 0.0


def test_floor_moving_with_a_hard_acceleration():
    # gamma = +x, sigma = n x gamma = +y; a_t = (r u1, v w_s, 0) with v = r w_r.
    w_r, w_s, u1, u2 = 3.0, 0.5, 200.0, -1.0
    v = R * w_r
    a_t = (R * u1, v * w_s, 0.0)
    traction = math.hypot(a_t[0], a_t[1])
    required = SF * M * (traction / MU - G)
    assert required > 0.0   # 10 m/s^2 > mu g: the magnet has to help even on a floor
    contact = required + M * G
    wheel = (1.5 * M * R * R) * u1 + ARM * contact * math.tanh(w_r / EPS)
    steer = (M * R * R / 4.0) * u2 + 2.0 / 3.0 * MU * contact * PATCH * math.tanh(w_s / EPS)
    check_case(FLOOR, (0.0, 0.0, -G), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), w_r, w_s, u1, u2,
               (required, 0.0, required, contact, wheel, steer))


def test_vertical_wall_at_rest_needs_weight_over_mu():
    # Wall x = 0 with n = +x, gravity -z along the wall, heading up: g . gamma = -9.81.
    hold_force = SF * M * G / MU
    wheel = M * R * G    # the wheel holds the robot against rolling down
    check_case(WALL, (0.0, 0.0, -G), (0.0, 1.0, 1.0), (0.0, 0.0, 1.0), 0.0, 0.0, 0.0, 0.0,
               (hold_force, hold_force, hold_force, hold_force, wheel, 0.0))


def test_vertical_wall_climbing_while_turning():
    # sigma = n x gamma = (1, 0, 0) x (0, 0, 1) = (0, -1, 0); a_t = r u1 gamma + v w_s sigma.
    w_r, w_s, u1, u2 = 4.0, -0.3, 6.0, 2.0
    v = R * w_r
    a_t = (0.0, -v * w_s, R * u1)
    expected = hand(0.0, (0.0, 0.0, -G), a_t, v, 0.0, -G, u1, u2, w_r, w_s)
    # by hand: |a_t - g_t| = sqrt((v w_s)^2 + (r u1 + g)^2)
    close(expected[0], SF * M * math.hypot(v * w_s, R * u1 + G) / MU)
    check_case(WALL, (0.0, 0.0, -G), (0.0, 0.0, 0.0), (0.0, 0.0, 1.0), w_r, w_s, u1, u2,
               expected)


def test_ceiling_at_rest_and_moving():
    # Hanging under z = 3 with n = -z: g . n = +9.81 pulls the robot off the surface.
    check_case(CEILING, (0.0, 0.0, -G), (0.0, 0.0, 3.0), (0.0, 1.0, 0.0), 0.0, 0.0, 0.0, 0.0,
               (SF * M * G, SF * M * G, SF * M * G, SF * M * G - M * G, 0.0, 0.0))
    w_r, w_s, u1, u2 = -2.0, 1.0, -8.0, 0.5
    v = R * w_r
    # sigma = (0, 0, -1) x (0, 1, 0) = (1, 0, 0)
    a_t = (v * w_s, R * u1, 0.0)
    required = SF * M * (math.hypot(v * w_s, R * u1) / MU + G)
    contact = required - M * G
    wheel = 1.5 * M * R * R * u1 + ARM * contact * math.tanh(w_r / EPS)
    steer = M * R * R / 4.0 * u2 + 2.0 / 3.0 * MU * contact * PATCH * math.tanh(w_s / EPS)
    close(hand(G, (0.0, 0.0, 0.0), a_t, v, 0.0, 0.0, u1, u2, w_r, w_s)[0], required)
    check_case(CEILING, (0.0, 0.0, -G), (0.0, 0.0, 3.0), (0.0, 1.0, 0.0), w_r, w_s, u1, u2,
               (required, SF * M * G, required, contact, wheel, steer))


@pytest.mark.parametrize('w_r, w_s, u1, u2', [(0.0, 0.0, 0.0, 0.0), (20.0, 0.4, -30.0, 1.5)])
def test_sphere_side_at_latitude_30_degrees(w_r, w_s, u1, u2):
    # On the sphere of radius 2 the normal curvature is 1/2 in every direction (n outward).
    lat = math.radians(30.0)
    x = (2.0 * math.cos(lat), 0.0, 2.0 * math.sin(lat))
    n = (math.cos(lat), 0.0, math.sin(lat))
    gamma = (-math.sin(lat), 0.0, math.cos(lat))          # due north
    sigma = (n[1] * gamma[2] - n[2] * gamma[1], n[2] * gamma[0] - n[0] * gamma[2],
             n[0] * gamma[1] - n[1] * gamma[0])
    v = R * w_r
    kappa = 0.5
    g_vec = (0.0, 0.0, -G)
    g_n = -G * n[2]
    g_t = tuple(g - g_n * c for g, c in zip(g_vec, n))
    a_t = tuple(R * u1 * a + v * w_s * b for a, b in zip(gamma, sigma))
    check_case(SPHERE, g_vec, x, gamma, w_r, w_s, u1, u2,
               hand(g_n, g_t, a_t, v, kappa, -G * gamma[2], u1, u2, w_r, w_s))


def test_wall_torques_are_affine_in_u1_and_u2_with_the_inertias_as_slopes():
    # Without resistances the contact force cannot leak into the torques: exactly affine.
    bot = robot((0.0, 0.0, -G), rolling_resistance_arm=0.0, contact_patch_radius=0.0)
    state = DiskState(np.zeros(3), np.array([0.0, 0.6, 0.8]), 2.0, 0.5)
    base = actuate(bot, WALL, state, 0.0, 0.0)
    for u1 in (-40.0, -3.0, 1.0, 25.0):
        for u2 in (-7.0, 0.0, 2.5):
            out = actuate(bot, WALL, state, u1, u2)
            close(out.wheel_torque - base.wheel_torque, (I_A + M * R * R) * u1)
            close(out.steer_torque - base.steer_torque, I_S * u2)
    # With the resistances on a floor the magnet is off, F_c = m g whatever u1: still affine.
    state = DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]), 2.0, 0.5)
    base = actuate(robot(), FLOOR, state, 0.0, 0.0)
    for u1, u2 in ((-30.0, 4.0), (10.0, -1.0), (60.0, 3.0)):
        out = actuate(robot(), FLOOR, state, u1, u2)
        close(out.wheel_torque - base.wheel_torque, (I_A + M * R * R) * u1)
        close(out.steer_torque - base.steer_torque, I_S * u2)


def test_torque_beyond_its_limit_is_clamped_and_flagged():
    bot = robot(max_wheel_torque=0.5, max_steer_torque=0.01)
    out = actuate(bot, FLOOR, DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0])), 100.0, -50.0)
    close(out.wheel_torque_demand, (I_A + M * R * R) * 100.0)
    assert out.wheel_torque == 0.5 and out.steer_torque == -0.01
    assert out.torque_saturated and not out.feasible
    close(out.margin, 1.0 - abs(I_S * 50.0) / 0.01)


def test_adhesion_limit_scales_the_accelerations_to_what_the_magnet_holds():
    f_max = 60.0
    bot = robot((0.0, 0.0, -G), max_magnet_force=f_max)
    state = DiskState(np.zeros(3), np.array([0.0, 0.0, 1.0]), 1.0, 0.0)
    u1, u2 = 200.0, 3.0                     # r u1 = 10 m/s^2 straight up the wall
    out = actuate(bot, WALL, state, u1, u2)
    required = SF * M * (R * u1 + G) / MU
    close(out.required_magnet_force, required)
    assert out.adhesion_limited and not out.feasible and out.magnet_force == f_max
    # By hand: SF m (r s u1 + g) / mu = F_max.
    s = (f_max * MU / (SF * M) - G) / (R * u1)
    close(out.acceleration_scale, s)
    close(out.wheel_torque, (I_A + M * R * R) * s * u1 + M * R * G
          + ARM * f_max * math.tanh(1.0 / EPS))
    close(out.steer_torque, I_S * s * u2)
    close(out.margin, 1.0 - required / f_max)


def test_hold_and_lost_state_keep_the_magnet_on_with_zero_torque():
    state = DiskState(np.zeros(3), np.array([0.0, 0.0, 1.0]), 5.0, 0.0)
    out = hold(robot(), WALL, state)
    assert out.wheel_torque == 0.0 and out.steer_torque == 0.0
    close(out.magnet_force, SF * M * G / MU)
    lost = hold_without_state(robot())
    assert lost.wheel_torque == 0.0 and lost.steer_torque == 0.0
    close(lost.magnet_force, SF * M * G * math.sqrt(1.0 + 1.0 / MU ** 2))
    weak = hold_without_state(robot(max_magnet_force=30.0))
    assert weak.magnet_force == 30.0 and weak.adhesion_limited and weak.margin < 0.0


@pytest.mark.parametrize('mu', [0.2, 0.5, 1.0, 3.0])
def test_worst_case_holding_force_against_a_brute_force_sweep(mu):
    bot = robot((1.0, -2.0, -9.0), friction_coefficient=mu)
    g = np.array([1.0, -2.0, -9.0])
    g_len = float(np.linalg.norm(g))
    # Only the angle psi between n and g matters: sweep it finely.
    psi = np.linspace(0.0, math.pi, 2_000_001)
    sweep = SF * M * g_len * np.max(np.sin(psi) / mu + np.cos(psi))
    close(worst_case_holding_force(bot), sweep)
    # And over actual unit normals (Fibonacci lattice), via the holding force at rest.
    k = np.arange(20000) + 0.5
    z = 1.0 - 2.0 * k / k.size
    phi = math.pi * (1.0 + 5 ** 0.5) * k
    ring = np.sqrt(1.0 - z * z)
    normals = np.column_stack((ring * np.cos(phi), ring * np.sin(phi), z))
    g_n = normals @ g
    g_t = np.linalg.norm(g[None, :] - g_n[:, None] * normals, axis=1)
    lattice = SF * M * np.max(g_t / mu + g_n)
    assert lattice <= worst_case_holding_force(bot) * (1.0 + REL)
    assert lattice == pytest.approx(worst_case_holding_force(bot), rel=1e-3)


def test_magnet_model_is_k_i_squared_saturating_and_inverted():
    magnet = MagnetModel(gain=20.0, saturation_force=400.0)
    assert magnet.force(1e-4) == pytest.approx(20.0 * 1e-8, rel=1e-9)
    assert magnet.force(100.0) == pytest.approx(400.0, rel=1e-12)
    for force in (0.0, 1.0, 60.0, 250.0, 399.0):
        assert magnet.force(magnet.current(force)) == pytest.approx(force, rel=1e-12, abs=1e-12)
    with pytest.raises(ValueError):
        magnet.current(400.0)


@pytest.mark.parametrize('name, value', [
    ('mass', 0.0), ('disk_radius', -1.0), ('friction_coefficient', math.nan),
    ('safety_factor', 0.9), ('rolling_resistance_arm', -0.1), ('max_magnet_force', 500.0),
    ('wheel_inertia', -1.0), ('gravity', (0.0, 1.0)), ('kinetic_friction_coefficient', 0.0),
    ('kinetic_friction_coefficient', MU * 1.01), ('kinetic_friction_coefficient', math.inf)])
def test_bad_parameters_name_themselves(name, value):
    with pytest.raises(InvalidParameterError) as info:
        robot(**{name: value})
    assert info.value.name == name


def test_default_inertias_are_the_solid_disk_values():
    bot = robot(wheel_inertia=0.0, steer_inertia=None)
    close(bot.wheel_inertia, M * R * R / 2.0)
    close(bot.steer_inertia, M * R * R / 4.0)


def test_kinetic_friction_defaults_to_the_static_one():
    assert robot().kinetic_friction_coefficient == MU
    assert robot(kinetic_friction_coefficient=0.3).kinetic_friction_coefficient == 0.3


# ---- whole plans ---------------------------------------------------------------------------

PLANE = make_surface('plane', {})
FLAT = ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), (5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
LENGTH = math.sqrt(125.0)
DIRECTION = np.array([1.0, 2.0, 0.0]) / math.sqrt(5.0)


def paper_robot(gravity, **changes):
    """Return the paper's r = 0.2 m disk as a 2 kg robot: mu 0.5, 60 N magnet, 6 N m wheel."""
    return bridge_robot(2.0, 0.2, gravity, **changes)


def test_paper_flat_plan_loads_on_floor_wall_and_ceiling():
    # Peak tangential acceleration of the rolling phase: r u1 = 4 L / T^2 = 11.18 m/s^2.
    plan = plan_maneuver(PLANE, 0.2, *FLAT, phase_time=2.0)
    accel = 4.0 * LENGTH / 4.0
    for gravity, expected in (((0.0, 0.0, -G), accel / 0.5 - G),
                              ((0.0, -G, 0.0), np.linalg.norm(accel * DIRECTION
                                                              + [0.0, G, 0.0]) / 0.5),
                              ((0.0, 0.0, G), accel / 0.5 + G)):
        bot = paper_robot(gravity, safety_factor=1.0, max_magnet_force=150.0,
                          magnet=MagnetModel(gain=20.0, saturation_force=200.0))
        load = plan_load(bot, PLANE, plan)
        close(load.peak_magnet_force / 2.0, expected)
    # The design notes' figures, N/kg: 12.6 floor, 40.9 wall, 32.2 ceiling.
    assert [round(e, 1) for e in (accel / 0.5 - G, accel / 0.5 + G)] == [12.6, 32.2]


def test_paper_flat_plan_peak_wheel_torque_on_the_wall():
    plan = plan_maneuver(PLANE, 0.2, *FLAT, phase_time=2.0)
    bot = paper_robot((0.0, -G, 0.0), max_wheel_torque=99.0, max_magnet_force=150.0,
                      magnet=MagnetModel(gain=20.0, saturation_force=200.0))
    load = plan_load(bot, PLANE, plan)
    u1 = 4.0 * LENGTH / 0.2 / 4.0
    inertia = 1.5 * 2.0 * 0.04
    climb = 2.0 * 0.2 * G * 2.0 / math.sqrt(5.0)
    f_req = 1.25 * 2.0 * np.linalg.norm(0.2 * u1 * DIRECTION + [0.0, G, 0.0]) / 0.5
    # Largest at the end of the acceleration half: full speed, tanh(w*/w_e) = 1.
    close(load.peak_wheel_torque, inertia * u1 + climb + 0.002 * f_req)
    close(load.peak_magnet_force, f_req)
    assert load.feasible


def test_auto_phase_time_for_the_wall_climb():
    bot = paper_robot((0.0, -G, 0.0))
    margin = 0.1
    t_auto, plan, load = shortest_feasible_phase_time(bot, PLANE, *FLAT, margin=margin)
    # Closed form: the magnet binds during the climb's acceleration, a d - g_t with
    # |a d + g e_y| = mu (1 - margin) F_max / (SF m); a = 4 L / T^2.
    reach = 0.5 * 0.9 * 60.0 / (1.25 * 2.0)
    b = 2.0 * G * DIRECTION[1]
    a = (-b + math.sqrt(b * b - 4.0 * (G * G - reach * reach))) / 2.0
    t_exact = math.sqrt(4.0 * LENGTH / a)
    assert t_auto == pytest.approx(t_exact, rel=2e-3)
    assert t_auto >= t_exact * (1.0 - 1e-9)
    assert load.min_margin >= margin and load.feasible
    assert load.peak_wheel_torque < 6.0 * 0.9
    # The bridge's per-command view of the same plan: every state, every input, feasible.
    again = plan_load(bot, PLANE, plan)
    assert again.min_margin >= margin
    # Shorter is infeasible with the margin; longer stays feasible (monotone).
    shorter = plan_load(bot, PLANE, plan_maneuver(PLANE, 0.2, *FLAT, phase_time=0.99 * t_exact))
    assert shorter.min_margin < margin
    for factor in (1.5, 3.0, 10.0):
        longer = plan_maneuver(PLANE, 0.2, *FLAT, phase_time=factor * t_auto)
        assert plan_load(bot, PLANE, longer).min_margin >= margin
    # The paper's own T = 2 s is far from feasible for this robot.
    assert not plan_load(bot, PLANE, plan_maneuver(PLANE, 0.2, *FLAT, phase_time=2.0)).feasible


def test_auto_phase_time_says_when_no_time_can_work():
    weak_magnet = paper_robot((0.0, -G, 0.0), max_magnet_force=40.0)
    with pytest.raises(InfeasiblePlanError, match='max_magnet_force') as info:
        shortest_feasible_phase_time(weak_magnet, PLANE, *FLAT)
    # Holding on the wall at rest: SF m g / mu = 49.05 N.
    assert '49.05 N' in str(info.value)
    weak_motor = paper_robot((0.0, -G, 0.0), max_wheel_torque=3.0)
    with pytest.raises(InfeasiblePlanError, match='max_wheel_torque'):
        shortest_feasible_phase_time(weak_motor, PLANE, *FLAT)


def test_actuate_ahead_raises_the_magnet_for_upcoming_commands_only():
    state = DiskState(np.zeros(3), np.array([0.0, 0.0, 1.0]), 0.0, 0.0)
    now = actuate_ahead(robot(), WALL, state, (0.0, 0.0), [(40.0, 0.0), (-10.0, 1.0)])
    # The strongest upcoming command climbs at r u1 = 2 m/s^2: SF m (2 + g) / mu.
    close(now.magnet_force, SF * M * (R * 40.0 + G) / MU)
    close(now.contact_force, now.magnet_force)
    close(now.wheel_torque, M * R * G)      # at rest, u1 = 0: gravity alone
    assert now.steer_torque == 0.0
    alone = actuate_ahead(robot(), WALL, state, (0.0, 0.0))
    close(alone.magnet_force, SF * M * G / MU)


def test_the_full_need_counts_holding_and_upcoming_commands_uncapped():
    # Heading down the wall at r u1 = g the traction vanishes: the command in force needs no
    # magnet at all, but holding at rest (SF m g / mu = 49.05 N) is beyond a 40 N magnet.
    holding = SF * M * G / MU
    down = DiskState(np.zeros(3), np.array([0.0, 0.0, -1.0]))
    falling = actuate_ahead(robot(max_magnet_force=40.0), WALL, down, (G / R, 0.0))
    close(falling.required_magnet_force, 0.0)
    assert not falling.adhesion_limited and falling.acceleration_scale == 1.0
    close(falling.magnet_need, holding)
    assert falling.magnet_force == 40.0
    close(falling.margin, 1.0 - holding / 40.0)
    # At rest heading up, a climb at r u1 = 10 m/s^2 due next needs SF m (10 + g) / mu =
    # 99.05 N: counted uncapped, while the command in force (none) is not scaled.
    up = DiskState(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    ahead = actuate_ahead(robot(max_magnet_force=60.0), WALL, up, (0.0, 0.0), [(200.0, 0.0)])
    need = SF * M * (R * 200.0 + G) / MU
    close(ahead.magnet_need, need)
    assert ahead.magnet_force == 60.0 and not ahead.adhesion_limited
    close(ahead.margin, 1.0 - need / 60.0)
    close(ahead.wheel_torque, M * R * G)


#: The bridge's scalar law against the array law (the feasibility search's): round-off apart.
ROUND_OFF = 1e-12
#: Dynamic model accelerations under the law's torques against the command (as the chain test
#: of test_contact_dynamics.py: the model's linear solve adds round-off).
INVERSE = 1e-9


def random_states(surface, count, rng):
    """``count`` contact points on ``surface`` with unit tangent headings, shape (count, 3)."""
    points = np.array([surface.project(p) for p in rng.uniform(-1.5, 1.5, (count, 3))
                       + np.array([0.0, 0.0, 0.3])])
    normals = surface.normal(points)
    raw = rng.normal(size=(count, 3))
    tangent = raw - np.sum(raw * normals, axis=1, keepdims=True) * normals
    return points, tangent / np.linalg.norm(tangent, axis=1, keepdims=True), normals


@pytest.mark.parametrize('window', [0.0, 0.005])
@pytest.mark.parametrize('surface, gravity', [
    (make_surface('plane', {'normal': (0.3, -0.4, 0.866)}), (0.0, 0.0, -G)),
    (make_surface('sphere', {'radius': 2.0}), (0.0, -G, 0.0)),
    (make_surface('torus', {'major_radius': 1.0, 'minor_radius': 0.4}), (1.0, 2.0, -G)),
])
def test_scalar_law_is_the_array_law_and_the_dynamic_models_exact_inverse(surface, gravity,
                                                                          window):
    # Two methods for one model: actuate_ahead (plain floats, one state: the bridge's) and the
    # array functions on every sample at once (numpy: plan_load's), with limits that some
    # samples exceed (magnet scaling, torque clamping) and some keep, and torques held over
    # 2 ``window`` or at the state itself.
    rng = np.random.default_rng(12)
    count = 200
    bot = robot(gravity, max_magnet_force=40.0, max_wheel_torque=1.5, max_steer_torque=0.05)
    x, gamma, n = random_states(surface, count, rng)
    w_r, w_s = rng.uniform(-30.0, 30.0, count), rng.uniform(-3.0, 3.0, count)
    w_r[:20], w_s[10:30] = 0.0, 0.0
    u1, u2 = rng.uniform(-300.0, 300.0, count), rng.uniform(-20.0, 20.0, count)
    sigma = np.cross(n, gamma)
    kappa = np.array([g @ surface.shape_operator(p) @ g for p, g in zip(x, gamma)])
    v = R * w_r
    turn = (v * w_s)[:, None] * sigma
    required = required_magnet_force(bot, n, R * u1[:, None] * gamma + turn, v, kappa)
    holding = holding_force(bot, n)
    need = np.maximum(np.maximum(required, holding), 0.0)
    magnet = np.minimum(need, bot.max_magnet_force)
    contact = contact_normal_force(bot, n, v, kappa, magnet)
    # Held over a window (actuate_ahead with a lead): the headings at the start and the end of
    # the hold give the gravity torque's mean (Simpson) and slope; the resistances are
    # held_sign's, scalars only, so the array law runs sample by sample there.
    first = gamma + 0.01 * np.cross(n, gamma)
    last = gamma - 0.02 * np.cross(n, gamma)
    mean_heading = (first + 4.0 * gamma + last) / 6.0
    slope = -M * R * ((last - first) @ np.asarray(gravity)) / (2.0 * window) if window else 0.0
    if window > 0.0:
        wheel = np.array([rolling_torque(bot, *args, window, s) for *args, s in
                          zip(mean_heading, u1, w_r, contact, slope)])
        steer = np.array([steering_torque(bot, *args, window) for args in
                          zip(u2, w_s, contact)])
        outs = [_actuate(bot, _contact(surface, bot, p, g, a, b), a, b, c, d, 0.0, window,
                         (f, g, e))
                for p, g, a, b, c, d, f, e in zip(x, gamma, w_r, w_s, u1, u2, first, last)]
    else:
        wheel = rolling_torque(bot, gamma, u1, w_r, contact)
        steer = steering_torque(bot, u2, w_s, contact)
        outs = [actuate(bot, surface, DiskState(*args), a, b)
                for *args, a, b in zip(x, gamma, w_r, w_s, u1, u2)]
    margin = limit_margin(bot, need, wheel, steer)

    def agree(field, expected, scale):
        actual = np.array([getattr(out, field) for out in outs])
        np.testing.assert_allclose(actual, expected, rtol=ROUND_OFF, atol=ROUND_OFF * scale,
                                   err_msg=field)

    force = bot.max_magnet_force
    agree('required_magnet_force', required, force)
    agree('holding_force', holding, force)
    agree('magnet_need', need, force)
    agree('magnet_force', magnet, force)
    agree('contact_force', contact, force)
    agree('wheel_torque_demand', wheel, bot.max_wheel_torque)
    agree('steer_torque_demand', steer, bot.max_steer_torque)
    agree('margin', margin, 1.0)
    limited = np.array([out.adhesion_limited for out in outs])
    np.testing.assert_array_equal(limited, required > force)
    scale = np.array([out.acceleration_scale for out in outs])
    assert np.all(scale[~limited] == 1.0)
    # Where the magnet cannot hold the command, the scaled one needs exactly F_max (or, when
    # no s in [0, 1] gets there, the array law needs more than F_max at the s found).
    scaled_required = required_magnet_force(bot, n, R * (scale * u1)[:, None] * gamma + turn,
                                            v, kappa)
    reached = limited & (scale > 0.0) & (scale < 1.0) & (scaled_required <= force * 1.001)
    assert 5 < np.count_nonzero(reached) < count - 5
    np.testing.assert_allclose(scaled_required[reached], force, rtol=1e-9)
    assert np.all(scaled_required[limited & ~reached] > force)
    scaled_wheel = [rolling_torque(bot, *args, window, s) for *args, s in
                    zip(mean_heading if window else gamma, scale * u1, w_r, contact,
                        np.broadcast_to(slope, (count,)))]
    scaled_steer = [steering_torque(bot, *args, window) for args in
                    zip(scale * u2, w_s, contact)]
    sent_wheel = np.clip(scaled_wheel, -bot.max_wheel_torque, bot.max_wheel_torque)
    sent_steer = np.clip(scaled_steer, -bot.max_steer_torque, bot.max_steer_torque)
    agree('wheel_torque', sent_wheel, bot.max_wheel_torque)
    agree('steer_torque', sent_steer, bot.max_steer_torque)
    saturated = np.array([out.torque_saturated for out in outs])
    assert 5 < np.count_nonzero(saturated) < count - 5
    if window > 0.0:
        return  # held torques are the mean need over the hold, not the inverse at the state
    # Whatever is neither scaled nor clamped, the dynamic model (sticking) turns back into the
    # command exactly, with the contact force the law computed.
    model = DynamicModel(surface, bot)
    exact = [i for i, out in enumerate(outs)
             if not out.adhesion_limited and not out.torque_saturated and out.contact_force > 0]
    assert len(exact) > 20
    for i in exact:
        out = outs[i]
        sticking = dynamic_state_from(DiskState(x[i], gamma[i], w_r[i], w_s[i]))
        inputs = DynamicInputs(out.wheel_torque, out.steer_torque, out.magnet_force)
        report = model.report(sticking, inputs)
        assert report.normal_force == pytest.approx(out.contact_force, rel=INVERSE)
        a1, a2 = model.accelerations(sticking, inputs)
        assert a1 == pytest.approx(u1[i], rel=INVERSE, abs=INVERSE * 300.0)
        assert a2 == pytest.approx(u2[i], rel=INVERSE, abs=INVERSE * 20.0)


@pytest.mark.parametrize('rate, spread', [(0.0, 0.004), (0.007, 0.003), (-0.02, 0.01),
                                          (3.0, 0.5), (0.004, 1e-9)])
def test_smooth_sign_spread_is_the_mean_of_tanh_over_the_swept_rates(rate, spread):
    from rolling_disk_ros.core.robot.smooth_sign import mean_smooth_sign
    # Reference: Gauss-Legendre quadrature of tanh(w / w_e) over [rate - spread, rate + spread].
    nodes, weights = np.polynomial.legendre.leggauss(40)
    mean = 0.5 * float(weights @ np.tanh((rate + spread * nodes) / EPS))
    assert mean_smooth_sign(rate, spread, EPS) == pytest.approx(mean, rel=1e-10, abs=1e-12)
    assert mean_smooth_sign(rate, 0.0, EPS) == math.tanh(rate / EPS)


def end_rate(inertia, resistance, w0, tau, period, need_slope=0.0, steps=4000):
    """Integrate the sticking rate I w' = tau - R tanh(w / w_e) - slope (t - T/2) to T."""
    w, h = w0, period / steps

    def f(t, w):
        return (tau - resistance * math.tanh(w / EPS) - need_slope * (t - period / 2)) / inertia

    for i in range(steps):
        t = i * h
        k1 = f(t, w)
        k2 = f(t + h / 2, w + h * k1 / 2)
        k3 = f(t + h / 2, w + h * k2 / 2)
        k4 = f(t + h, w + h * k3)
        w += h * (k1 + 2 * k2 + 2 * k3 + k4) / 6
    return w


@pytest.mark.parametrize('w0, u2, period', [
    (0.0, 0.4636, 1e-3), (-4.6e-4, 0.4636, 1e-3), (0.2, -0.5, 1e-3), (0.0, 0.4636, 1e-2),
    (0.003, -0.3, 5e-3)])
def test_a_steering_torque_held_for_a_period_ends_it_at_the_commanded_rate(w0, u2, period):
    # Integrated here (RK4, 4000 steps) under the torque computed for the mid-period state with
    # hold = T / 2, the dynamic model's steering must end the period at w0 + u2 T, where the
    # plain mid-period torque lags. The stiffness R / (I_s w_e) is 4000 / s here (a T = 4 at
    # 1 kHz, 40 at 100 Hz).
    r = robot()
    contact = 30.0
    inertia, scrub = r.steer_inertia, (2.0 / 3.0) * MU * contact * PATCH
    middle = w0 + u2 * period / 2.0
    target = w0 + u2 * period
    held = end_rate(inertia, scrub, w0,
                    float(steering_torque(r, u2, middle, contact, period / 2.0)), period)
    plain = end_rate(inertia, scrub, w0, float(steering_torque(r, u2, middle, contact)), period)
    # (The substeps keep h x stiffness <= 0.25: RK4 leaves about 1e-5 of the rate swept.)
    assert abs(held - target) <= 3e-5 * abs(u2) * period, (held, target, plain)
    assert abs(held - target) <= 1e-3 * abs(plain - target) or abs(plain - target) < 1e-12


@pytest.mark.parametrize('u1, slope', [(0.0, 0.25), (12.6, 0.25), (12.6, -3.0), (0.0, 0.0)])
def test_the_held_sign_absorbs_a_changing_gravity_torque(u1, slope):
    # The wheel, sticking: I w' = tau - R tanh(w / w_e) - slope (t - T / 2) (gravity along a
    # turning heading). With tau = I u1 + R m, m = held_sign(...), the period ends at w0 + u1 T.
    from rolling_disk_ros.core.robot.smooth_sign import held_sign
    inertia, resistance, period, w0 = 1.5 * M * R * R, ARM * 49.05, 1e-3, 1e-4
    middle = w0 + u1 * period / 2.0
    sign = held_sign(inertia, resistance, middle, u1, period / 2.0, EPS, slope)
    target = w0 + u1 * period
    miss = end_rate(inertia, resistance, w0, inertia * u1 + resistance * sign, period,
                    slope) - target
    # Without it (the mid-period sign) the rate drifts by about a slope T^3 / (12 I) per period.
    plain = end_rate(inertia, resistance, w0,
                     inertia * u1 + resistance * math.tanh(middle / EPS), period, slope) - target
    assert abs(miss) <= 1e-3 * abs(plain) or abs(plain) < 1e-15, (miss, plain)
    if u1 == 0.0 and slope == 0.0:
        assert sign == math.tanh(w0 / EPS)
