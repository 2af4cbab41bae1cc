"""
The reachability search on arrays of maneuvers (core/feasibility: reachability, goal_grid).

Checked against a second method, the scalar planner and search
(:func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`, which
integrates each plan and samples it 200 times per phase), on random goals of a grid on the plane
and the sphere, and on a small grid of the torus (numerical geodesics); against a closed form on a
floor; and
for the reasons of unreachable goals.
"""

from dataclasses import replace
import math

import numpy as np
import pytest
from robots import bridge_robot, NO_RESISTANCES
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.limits import check_plan, MotionLimits
from rolling_disk_ros.core.feasibility.goal_grid import goal_grid
from rolling_disk_ros.core.feasibility.maneuver_layout import plan_maneuvers
from rolling_disk_ros.core.feasibility.phase_time import DEFAULT_PLAN_MARGIN, \
    PHASE_TIME_TOLERANCE, plan_load, shortest_feasible_phase_time
from rolling_disk_ros.core.feasibility.reachability import reach
from rolling_disk_ros.core.surfaces import make_surface

#: Both searches stop within PHASE_TIME_TOLERANCE above the true shortest T, so they agree to
#: twice that (relative).
SAME_PHASE_TIME = 2.0 * PHASE_TIME_TOLERANCE
#: Margins where the loads are monotone between the sampled instants (a plane): round-off.
SAME_MARGIN_PLANE = 1e-9
#: Margins on a curved surface: the scalar samples 200 times per phase in time, the arrays 64
#: times per roll in arc length, and each search stops anywhere in its last bracket.
SAME_MARGIN_CURVED = 2e-3
#: Random goals compared with the scalar search per surface (about 40 ms of CPU each).
SAMPLES = 12
G = 9.81


def robot(mass=1.0, radius=0.2, max_wheel_torque=6.0, max_magnet_force=60.0,
          gravity=(0.0, 0.0, -G), resistances=True):
    """Build the bridge's default robot, 1 kg as in config/flat.yaml, with the changes given."""
    return bridge_robot(mass, radius, gravity, max_wheel_torque=max_wheel_torque,
                        max_magnet_force=max_magnet_force,
                        **({} if resistances else NO_RESISTANCES))


def compare_with_scalar(surface, bot, x0, gamma0, extent, heading=None, samples=SAMPLES,
                        seed=0, size=12, margin_tolerance=SAME_MARGIN_CURVED):
    """Map a grid, then check random goals of it with the scalar search; return the verdicts."""
    grid = goal_grid(surface, x0, gamma0, size, extent)
    maneuvers = plan_maneuvers(surface, x0, gamma0, grid.points.reshape(-1, 3), heading)
    result = reach(bot, surface, maneuvers)
    verdicts = []
    for i in np.random.default_rng(seed).choice(len(result.reasons), samples, replace=False):
        if result.phases[i] == 0:
            continue
        goal, goal_heading = maneuvers.goal_positions[i], maneuvers.goal_headings[i]
        try:
            phase_time, plan, load = shortest_feasible_phase_time(
                bot, surface, x0, gamma0, goal, goal_heading, DEFAULT_PLAN_MARGIN)
            # As the planner node does after the search: a plan beyond its limits is refused.
            check_plan(plan.segments, MotionLimits())
        except PlanningError as error:
            assert not result.reachable[i], (i, str(error))
            verdicts.append(False)
            continue
        assert result.reachable[i], (i, result.reasons[i])
        verdicts.append(True)
        assert len(plan.phases) == result.phases[i]
        assert result.phase_time[i] == pytest.approx(phase_time, rel=SAME_PHASE_TIME)
        # The margins at the same T: the scalar's own plan at the arrays' phase time.
        same_t = plan_load(bot, surface, shortest_plan(surface, bot, x0, gamma0, goal,
                                                       goal_heading, result.phase_time[i]))
        assert result.min_margin[i] == pytest.approx(same_t.min_margin, abs=margin_tolerance)
        assert result.adhesion_margin[i] == pytest.approx(
            1.0 - same_t.peak_magnet_force / bot.max_magnet_force, abs=margin_tolerance)
        assert result.duration[i] == pytest.approx(len(plan.phases) * result.phase_time[i])
    return verdicts


def shortest_plan(surface, bot, x0, gamma0, goal, goal_heading, phase_time):
    """Plan as the planner does at a given phase time."""
    from rolling_disk_ros.core.planning.maneuver import plan_maneuver
    return plan_maneuver(surface, bot.disk_radius, x0, gamma0, goal, goal_heading, phase_time)


def test_plane_goals_match_the_scalar_search():
    surface = make_surface('plane', {})
    verdicts = compare_with_scalar(surface, robot(), np.zeros(3), np.array([0.0, 1.0, 0.0]),
                                   12.0, margin_tolerance=SAME_MARGIN_PLANE)
    assert verdicts and all(verdicts)


def test_a_law_compensating_part_of_the_resistances_matches_the_scalar_search():
    # With friction_compensation below 1 the bridge's law carries only that share of the
    # rolling resistance in the wheel torque, whose long lever arm here makes it bind: both
    # searches must evaluate that same law.
    bot = replace(robot(mass=2.0), friction_compensation=0.9, rolling_resistance_arm=0.02)
    verdicts = compare_with_scalar(make_surface('plane', {}), bot, np.zeros(3),
                                   np.array([1.0, 0.0, 0.0]), 3.0,
                                   margin_tolerance=SAME_MARGIN_PLANE)
    assert verdicts and all(verdicts)


def test_wall_goals_with_a_goal_heading_match_the_scalar_search():
    # A 2 kg climber with 50 mm wheels on a vertical wall (config/wall.yaml), every goal
    # reached heading up: three phases, gravity in the tangent plane.
    surface = make_surface('plane', {'normal': [1.0, 0.0, 0.0]})
    verdicts = compare_with_scalar(surface, robot(mass=2.0, radius=0.05),
                                   np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0]), 1.5,
                                   heading=np.array([0.0, 1.0, 0.0]),
                                   margin_tolerance=SAME_MARGIN_PLANE)
    assert verdicts and all(verdicts)


def test_sphere_goals_match_the_scalar_search_both_verdicts():
    # A 2 kg robot on the paper's sphere: held on the upper half, not under the overhangs of
    # the lower half (SF m g sqrt(1 + 1 / mu^2) = 54.8 N > 0.9 x 60 N), so both verdicts occur.
    surface = make_surface('sphere', {'radius': 2.0})
    x0, gamma0 = np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0])
    verdicts = compare_with_scalar(surface, robot(mass=2.0), x0, gamma0, 3.0, samples=16)
    assert True in verdicts and False in verdicts
    verdicts = compare_with_scalar(surface, robot(), x0, gamma0, 3.0,
                                   heading=np.array([0.0, 1.0, 0.0]), seed=1)
    assert True in verdicts


def test_tank_goals_match_the_scalar_search():
    # Inside a vertical tank (config/tank.yaml): helices, negative normal curvature, gravity in
    # every tangent plane; the cylinder's closed-form geodesics are taken goal by goal.
    surface = make_surface('cylinder', {'radius': 2.0, 'side': 'inside'})
    verdicts = compare_with_scalar(surface, robot(mass=2.0, radius=0.05),
                                   np.array([2.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0]), 2.0,
                                   samples=8)
    assert True in verdicts


def test_a_pure_roll_on_a_floor_against_its_closed_form():
    """
    Roll a distance d straight ahead on a floor (no steering phase): T from the binding limit.

    Floor: n = +z, g = (0, 0, -g), so g_t = 0 and g . n = -g; no resistances. The bang-bang
    profile (9) over the distance d in time T accelerates by a = 4 d / T^2 along gamma, so
    a_t - g_t = +-a gamma and the magnet must pull F = SF m (a / mu - g) (the holding force on a
    floor is 0), and the wheel needs tau = (I_a + m r^2) a / r = (3/2) m r a (solid disk). With the
    margin M kept on both limits:

        a <= mu ((1 - M) F_max / (SF m) + g)          (magnet)
        a <= (1 - M) tau_max / ((3/2) m r)            (wheel)

    and T* = sqrt(4 d / a_max); at T* the binding limit keeps exactly the margin M. With 1 kg,
    r = 0.2 m, mu = 0.5, SF = 1.25, F_max = 60 N and M = 0.1 the magnet allows
    0.5 (43.2 + 9.81) = 26.505 m/s^2, a 6 N m wheel 5.4 / 0.3 = 18 m/s^2 (it binds), a 100 N m
    wheel 300 m/s^2 (then the magnet binds).
    """
    m, r, mu, sf, f_max, keep = 1.0, 0.2, 0.5, 1.25, 60.0, 1.0 - DEFAULT_PLAN_MARGIN
    surface = make_surface('plane', {})
    for distance in (0.5, 5.0):
        for tau_max in (6.0, 100.0):
            bot = robot(m, r, max_wheel_torque=tau_max, resistances=False)
            maneuvers = plan_maneuvers(surface, np.zeros(3), np.array([0.0, 1.0, 0.0]),
                                       np.array([[0.0, distance, 0.0]]))
            result = reach(bot, surface, maneuvers)
            magnet_a = mu * (keep * f_max / (sf * m) + G)
            wheel_a = keep * tau_max / (1.5 * m * r)
            expected = math.sqrt(4.0 * distance / min(magnet_a, wheel_a))
            assert result.phases[0] == 1
            assert 1.0 <= result.phase_time[0] / expected <= 1.0 + PHASE_TIME_TOLERANCE
            a = 4.0 * distance / result.phase_time[0] ** 2
            assert result.adhesion_margin[0] == pytest.approx(
                1.0 - sf * m * (a / mu - G) / f_max, abs=1e-12)
            assert result.limit[0] == ('wheel torque' if wheel_a < magnet_a else 'magnet')
            # The binding load scales with 1 / T^2, T is at most PHASE_TIME_TOLERANCE long.
            assert DEFAULT_PLAN_MARGIN <= result.min_margin[0] \
                <= 1.0 - keep / (1.0 + PHASE_TIME_TOLERANCE) ** 2


def test_unreachable_goals_say_why():
    # A 2 kg climber on a wall with a 40 N magnet: holding at rest needs SF m g / mu = 49 N.
    wall = make_surface('plane', {'normal': [1.0, 0.0, 0.0]})
    goals = np.array([[0.0, 1.0, 1.5], [np.nan, 0.0, 0.0], [3.0, 0.0, 0.0]])
    maneuvers = plan_maneuvers(wall, np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0]),
                               goals)
    result = reach(robot(mass=2.0, radius=0.05, max_magnet_force=40.0), wall, maneuvers)
    assert not result.reachable.any()
    assert 'no phase time can be feasible' in result.reasons[0]
    assert 'magnet force of 49.05 N' in result.reasons[0]
    assert 'off the plane' in result.reasons[2]
    assert result.reasons[1]
    assert np.isnan(result.phase_time).all()
    # The cone's other nappe: no geodesic joins them.
    cone = make_surface('cone', {})
    x0 = np.array([math.sin(math.pi / 6), 0.0, math.cos(math.pi / 6)])
    maneuvers = plan_maneuvers(cone, x0, np.array([0.0, 1.0, 0.0]), np.array([-x0]))
    assert 'nappes' in maneuvers.reasons[0]
    assert 'nappes' in reach(robot(), cone, maneuvers).reasons[0]


def test_auto_plans_what_the_planner_accepts():
    # A half turn in place and a short roll: the torques alone would allow a tiny T, whose
    # steering rate 2 pi / T the planner refuses above max_steer_rate (20 rad/s); auto slows to
    # T = 2 pi / 20 s instead (test_auto_motion_limits.py has the closed forms).
    surface = make_surface('plane', {})
    x0, gamma0, goal = np.zeros(3), np.array([0.0, 1.0, 0.0]), np.array([0.0, -0.01, 0.0])
    maneuvers = plan_maneuvers(surface, x0, gamma0, np.array([goal]))
    result = reach(robot(), surface, maneuvers)
    assert result.reachable[0], result.reasons[0]
    assert 1.0 <= result.phase_time[0] / (2.0 * math.pi / 20.0) <= 1.0 + SAME_PHASE_TIME
    plan = shortest_plan(surface, robot(), x0, gamma0, goal, maneuvers.goal_headings[0],
                         result.phase_time[0])
    check_plan(plan.segments, MotionLimits())
    # A plan longer than the command horizon is refused.
    result = reach(robot(), surface, maneuvers, command_horizon=0.5)
    assert 'command_horizon = 0.5 s' in result.reasons[0]


@pytest.mark.parametrize('kind, params', [
    ('plane', {'normal': [1.0, 2.0, 3.0]}), ('sphere', {'radius': 2.0}),
    ('cylinder', {'radius': 2.0, 'side': 'inside'}), ('cone', {}), ('torus', {}),
    ('ellipsoid', {}), ('hyperboloid', {}), ('implicit', {'phi': 'x**2 + y**2/4 + z**2 - 1'})])
def test_every_grid_point_lies_on_the_surface(kind, params):
    surface = make_surface(kind, params)
    start = surface.project(np.array([1.0, 0.3, 0.7]))
    grid = goal_grid(surface, start, np.array([0.0, 0.0, 1.0]), 9, 1.5)
    points = grid.points.reshape(-1, 3)
    assert grid.points.shape == (9, 9, 3)
    assert np.isfinite(points).all()
    assert np.max(surface.distance(points)) < 1e-9
    assert len({tuple(np.round(p, 9)) for p in points}) == len(points)


def test_a_torus_grid_with_numerical_geodesics_matches_the_scalar_search():
    surface = make_surface('torus', {})
    x0, gamma0 = np.array([2.5, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    calls = []
    grid = goal_grid(surface, x0, gamma0, 3, 1.0)
    maneuvers = plan_maneuvers(surface, x0, gamma0, grid.points.reshape(-1, 3),
                               progress=lambda done, total: calls.append((done, total)))
    assert calls == [(i + 1, 9) for i in range(9)]
    result = reach(robot(), surface, maneuvers)
    reachable = np.flatnonzero(result.reachable & (result.phases > 0))
    assert len(reachable) >= 2
    for i in reachable[:2]:
        phase_time, _, load = shortest_feasible_phase_time(
            robot(), surface, x0, gamma0, maneuvers.goal_positions[i],
            maneuvers.goal_headings[i])
        assert result.phase_time[i] == pytest.approx(phase_time, rel=SAME_PHASE_TIME)
        assert result.min_margin[i] == pytest.approx(load.min_margin, abs=SAME_MARGIN_CURVED)


def test_a_pool_of_two_processes_plans_the_same_maneuvers():
    # The tank's cylinder (inside): geodesics goal by goal, here in two forked processes.
    surface = make_surface('cylinder', {'radius': 2.0, 'side': 'inside'})
    x0, gamma0 = np.array([2.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0])
    goals = goal_grid(surface, x0, gamma0, 5, 1.0).points.reshape(-1, 3)
    goals[3] = np.nan
    alone = plan_maneuvers(surface, x0, gamma0, goals)
    calls = []
    pooled = plan_maneuvers(surface, x0, gamma0, goals, jobs=2,
                            progress=lambda done, total: calls.append(done))
    assert calls == list(range(1, 26))
    assert pooled.reasons == alone.reasons and alone.reasons[3]
    for name in ('goal_positions', 'goal_headings', 'lengths', 'path_points', 'start_turns'):
        np.testing.assert_array_equal(getattr(pooled, name), getattr(alone, name))


@pytest.mark.parametrize('kind, params', [('plane', {'normal': [1.0, 2.0, 3.0]}),
                                          ('sphere', {'radius': 2.0}),
                                          ('sphere', {'radius': 2.0, 'side': 'inside'})])
def test_vectorised_normal_curvature_terms_match_the_hessians(kind, params):
    # v^T H v at many points at once (what the reachability's normal curvatures use) against the
    # Hessians point by point.
    surface = make_surface(kind, params)
    rng = np.random.default_rng(3)
    x, v = rng.normal(size=(4, 5, 3)), rng.normal(size=(4, 5, 3))
    expected = np.array([[vj @ surface.hessian(xj) @ vj for xj, vj in zip(xr, vr)]
                         for xr, vr in zip(x, v)])
    np.testing.assert_allclose(surface.hessian_quadratic(x, v), expected, rtol=1e-14,
                               atol=1e-14)


def test_searching_in_chunks_changes_nothing(monkeypatch):
    import rolling_disk_ros.core.feasibility.reachability as reachability
    surface = make_surface('sphere', {'radius': 2.0})
    x0, gamma0 = np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0])
    maneuvers = plan_maneuvers(surface, x0, gamma0,
                               goal_grid(surface, x0, gamma0, 12, 3.0).points.reshape(-1, 3))
    whole = reach(robot(mass=2.0), surface, maneuvers)
    monkeypatch.setattr(reachability, 'CHUNK', 25)
    chunked = reach(robot(mass=2.0), surface, maneuvers)
    assert chunked.reasons == whole.reasons and chunked.limit == whole.limit
    assert 0 < whole.reachable.sum() < len(whole.reasons)
    for name in ('phase_time', 'min_margin', 'adhesion_margin', 'hold_margin'):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))
