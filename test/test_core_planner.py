"""
The three-phase planner: every degenerate case, the error paths, and random start/goal pairs.

Expected phases are derived here from the geometry (the direction of the chord projected on the
tangent plane, the central angle by arccos, the signed angle between headings in a tangent basis),
and every plan is simulated to check that it really reaches the goal at rest.
"""

import math

from geometry_helpers import signed_angle, tangent_unit, unit
import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver, project_pose, steering_angle
from rolling_disk_ros.core.surfaces import make_surface

#: A simulated plan reaches its goal at rest: position and heading [m, 1], rates [rad/s] and the
#: invariants' residual.
GOAL_TOLERANCE = 1e-9
RATE_TOLERANCE = 1e-9
RESIDUAL_TOLERANCE = 1e-10
#: Angles of the plan derived here agree with the planner's to this [rad].
ANGLE_TOLERANCE = 1e-9
#: The planner's default: goals up to this far off the surface are projected [m].
DEFAULT_SURFACE_TOLERANCE = 0.01


def sphere_normal(sphere, x):
    return unit(x - sphere.center)


def check_reaches_goal(surface, radius, plan, goal_x, goal_gamma, closed_forms=True,
                       tolerance=GOAL_TOLERANCE):
    trajectory = simulate(surface, radius, plan.start, plan.segments, closed_forms=closed_forms)
    final = trajectory.final
    assert np.linalg.norm(final.position - goal_x) < tolerance
    assert np.linalg.norm(final.heading - goal_gamma) < tolerance
    assert abs(final.rolling_rate) < RATE_TOLERANCE
    assert abs(final.steering_rate) < RATE_TOLERANCE
    assert trajectory.max_residual < RESIDUAL_TOLERANCE
    # Every phase lasts T, they follow each other, and each is at rest at both ends.
    for k, phase in enumerate(plan.phases):
        assert phase.start == pytest.approx(k * phase.duration, rel=1e-14, abs=1e-14)
        assert phase.peak_rate == pytest.approx(2.0 * phase.angle / phase.duration, rel=1e-14)
        (end,) = np.flatnonzero(np.isclose(trajectory.times, phase.start + phase.duration,
                                           rtol=0.0, atol=1e-9))
        assert np.abs(trajectory.rates[end]).max() < RATE_TOLERANCE
    return trajectory


SPHERE = make_surface('sphere', {'radius': 2.0, 'center': (1.0, -1.0, 0.5)})
PLANE = make_surface('plane', {'point': (0.5, 1.0, -2.0), 'normal': (0.0, 3.0, 4.0)})
N_PLANE = np.array([0.0, 0.6, 0.8])


def sphere_point(direction):
    return SPHERE.center + 2.0 * unit(direction)


# ---------------------------------------------------------------------------------------------
# Degenerate cases


@pytest.mark.parametrize('surface', [SPHERE, PLANE], ids=['sphere', 'plane'])
def test_goal_at_start_with_another_heading_is_one_steer_phase(surface):
    x0 = surface.project(np.array([2.0, 1.0, 3.0]))
    n = surface.normal(x0)
    gamma0 = tangent_unit([1.0, 0.0, 0.0], n)
    gammaf = tangent_unit([0.2, -1.0, 0.4], n)
    plan = plan_maneuver(surface, 0.2, x0, gamma0, x0, gammaf * 3.0, phase_time=1.5)
    assert [p.kind for p in plan.phases] == ['steer']
    assert plan.phases[0].angle == pytest.approx(signed_angle(gamma0, gammaf, n),
                                                 abs=ANGLE_TOLERANCE)
    assert plan.duration == pytest.approx(1.5, rel=1e-15)
    assert len(plan.segments) == 2 and all(s.u1 == 0.0 for s in plan.segments)
    trajectory = check_reaches_goal(surface, 0.2, plan, x0, gammaf)
    np.testing.assert_allclose(trajectory.positions, np.tile(x0, (3, 1)), atol=1e-15)


@pytest.mark.parametrize('surface', [SPHERE, PLANE], ids=['sphere', 'plane'])
def test_goal_equal_to_start_is_an_empty_plan(surface):
    x0 = surface.project(np.array([-1.0, 2.0, 0.0]))
    n = surface.normal(x0)
    gamma0 = tangent_unit([0.3, 1.0, -0.2], n)
    # The same pose, written with a heading that is neither unit nor exactly tangent.
    plan = plan_maneuver(surface, 0.2, x0, gamma0, x0, 2.5 * gamma0 + 0.7 * n)
    assert plan.phases == () and plan.segments == ()
    assert plan.duration == 0.0
    assert plan.input_at(0.0) == (0.0, 0.0)
    trajectory = simulate(surface, 0.2, plan.start, plan.segments)
    np.testing.assert_allclose(trajectory.final.position, x0, atol=1e-15)
    np.testing.assert_allclose(trajectory.final.heading, gamma0, atol=1e-15)


def test_turn_in_place_by_180_degrees():
    x0 = np.array([0.5, 1.0, -2.0])
    gamma0 = np.array([1.0, 0.0, 0.0])
    plan = plan_maneuver(PLANE, 0.1, x0, gamma0, x0, -gamma0)
    assert [p.kind for p in plan.phases] == ['steer']
    assert abs(plan.phases[0].angle) == pytest.approx(math.pi, rel=1e-15)
    check_reaches_goal(PLANE, 0.1, plan, x0, -gamma0)


@pytest.mark.parametrize('surface', [SPHERE, PLANE], ids=['sphere', 'plane'])
def test_goal_behind_the_robot(surface):
    # The goal lies straight behind: turn by 180 degrees, roll, and turn again to face the
    # goal heading (here the start heading, another 180 degrees).
    x0 = surface.project(np.array([1.0, 0.0, 3.0]))
    n0 = surface.normal(x0)
    gamma0 = tangent_unit([1.0, 0.2, 0.0], n0)
    if surface is SPHERE:
        # 1.5 m back along the great circle through x0 along gamma0 (radius 2).
        a = -1.5 / 2.0
        xf = SPHERE.center + 2.0 * (math.cos(a) * n0 + math.sin(a) * gamma0)
        gammaf = math.cos(a) * gamma0 - math.sin(a) * n0
    else:
        xf, gammaf = x0 - 1.5 * gamma0, gamma0
    plan = plan_maneuver(surface, 0.2, x0, gamma0, xf, gammaf)
    assert [p.kind for p in plan.phases] == ['steer', 'roll', 'steer']
    assert abs(plan.phases[0].angle) == pytest.approx(math.pi, abs=1e-9)
    assert plan.phases[1].angle == pytest.approx(1.5 / 0.2, rel=1e-12)
    assert abs(plan.phases[2].angle) == pytest.approx(math.pi, abs=1e-9)
    check_reaches_goal(surface, 0.2, plan, xf, gammaf)
    check_reaches_goal(surface, 0.2, plan, xf, gammaf, closed_forms=False)


@pytest.mark.parametrize('heading, goal_heading', [
    ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
    ([1.0, 1.0, 5.0], [-1.0, 0.0, 0.0]),  # start heading not tangent: projected
    ([0.0, 1.0, 0.0], [0.0, 1.0, 0.0]),   # arrives heading -y: a half turn at the end
])
def test_antipodal_goal_follows_the_current_heading(heading, goal_heading):
    x0 = sphere_point([0.0, 0.0, 1.0])
    xf = sphere_point([0.0, 0.0, -1.0])
    plan = plan_maneuver(SPHERE, 0.25, x0, heading, xf, goal_heading)
    kinds = [p.kind for p in plan.phases]
    assert kinds[0] == 'roll', 'phase 1 must be absent: roll along the current heading'
    assert plan.phases[0].angle == pytest.approx(2.0 * math.pi / 0.25, rel=1e-14)
    gamma0 = tangent_unit(heading, np.array([0.0, 0.0, 1.0]))
    # The path is the great circle through x0 along gamma0.
    offsets = plan.path.points - SPHERE.center
    np.testing.assert_allclose(offsets @ np.cross([0.0, 0.0, 1.0], gamma0), 0.0, atol=1e-12)
    assert (offsets[len(offsets) // 2] @ gamma0) == pytest.approx(2.0, rel=1e-12)
    # Arrival heading -gamma0; the last phase turns it into the goal heading.
    nf = np.array([0.0, 0.0, -1.0])
    gammaf = tangent_unit(goal_heading, nf)
    turn = signed_angle(-gamma0, gammaf, nf)
    if abs(turn) > 1e-12:
        assert kinds == ['roll', 'steer']
        assert abs(plan.phases[1].angle) == pytest.approx(abs(turn), abs=1e-9)
    else:
        assert kinds == ['roll']
    check_reaches_goal(SPHERE, 0.25, plan, xf, gammaf)
    check_reaches_goal(SPHERE, 0.25, plan, xf, gammaf, closed_forms=False)


@pytest.mark.parametrize('gap', [1e-3, 1e-9, 1e-12, 1e-13, 1e-15, 0.0])
@pytest.mark.parametrize('near', ['antipode', 'start'])
def test_goals_near_the_antipode_or_the_start(near, gap):
    # Central angles pi - gap and gap, across the planner's parallel tolerance: the plan may
    # change shape (phase 1 or 2 left out) but must still reach the goal.
    x0 = sphere_point([0.0, 0.0, 1.0])
    angle = math.pi - gap if near == 'antipode' else gap
    nf = np.array([math.sin(angle) * math.cos(0.7), math.sin(angle) * math.sin(0.7),
                   math.cos(angle)])
    xf = SPHERE.center + 2.0 * nf
    gammaf = tangent_unit([0.3, 1.0, 0.2], nf)
    plan = plan_maneuver(SPHERE, 0.2, x0, [1.0, 0.5, 0.0], xf, gammaf)
    check_reaches_goal(SPHERE, 0.2, plan, xf, gammaf)
    check_reaches_goal(SPHERE, 0.2, plan, xf, gammaf, closed_forms=False)


def test_start_off_the_surface_within_tolerance_is_projected():
    x0 = sphere_point([1.0, 1.0, 1.0])
    plan = plan_maneuver(SPHERE, 0.2, x0 + 0.008 * unit([1.0, 1.0, 1.0]), [1.0, 0.0, 0.0],
                         sphere_point([0.0, -1.0, 0.0]), [0.0, 0.0, 1.0])
    np.testing.assert_allclose(plan.start.position, x0, atol=1e-14)
    np.testing.assert_allclose(plan.start.heading, tangent_unit([1.0, 0.0, 0.0],
                                                                unit([1.0, 1.0, 1.0])),
                               atol=1e-15)
    assert plan.start.rolling_rate == 0.0 and plan.start.steering_rate == 0.0
    check_reaches_goal(SPHERE, 0.2, plan, sphere_point([0.0, -1.0, 0.0]),
                       np.array([0.0, 0.0, 1.0]))


def test_exactly_90_degrees_central_angle_on_an_off_centre_sphere():
    x0, xf = sphere_point([0.0, 0.0, 1.0]), sphere_point([1.0, 0.0, 0.0])
    gamma0 = np.array([0.0, 1.0, 0.0])
    plan = plan_maneuver(SPHERE, 0.2, x0, gamma0, xf, [0.0, 1.0, 0.0], phase_time=3.0)
    # Turn from +y to +x about +z (clockwise, -pi/2); roll a quarter circle (pi R / 2); arrive
    # heading -z at xf (normal +x), and turn to +y: +x cross -z = +y, so +pi/2.
    np.testing.assert_allclose([p.angle for p in plan.phases],
                               [-math.pi / 2, math.pi * 2.0 / 2 / 0.2, math.pi / 2],
                               rtol=1e-14)
    np.testing.assert_allclose(plan.path.end_tangent, [0.0, 0.0, -1.0], atol=1e-15)
    check_reaches_goal(SPHERE, 0.2, plan, xf, np.array([0.0, 1.0, 0.0]))
    check_reaches_goal(SPHERE, 0.2, plan, xf, np.array([0.0, 1.0, 0.0]), closed_forms=False)


def test_tilted_plane_with_a_non_unit_normal():
    x0 = np.array([0.5, 1.0, -2.0])
    xf = x0 + np.array([3.0, 0.8, -0.6])  # (0, 0.8, -0.6) . (0, 3, 4) = 0: in the plane
    gamma0 = np.array([0.0, 0.8, -0.6])
    gammaf = np.array([-1.0, 0.0, 0.0])
    plan = plan_maneuver(PLANE, 0.2, x0, gamma0, xf, gammaf)
    direction = unit(xf - x0)
    np.testing.assert_allclose([p.angle for p in plan.phases],
                               [signed_angle(gamma0, direction, N_PLANE),
                                math.sqrt(10.0) / 0.2,
                                signed_angle(direction, gammaf, N_PLANE)], rtol=1e-13)
    check_reaches_goal(PLANE, 0.2, plan, xf, gammaf)


@pytest.mark.parametrize('surface', [SPHERE, PLANE], ids=['sphere', 'plane'])
def test_goal_heading_not_tangent_is_projected(surface):
    x0 = surface.project(np.array([0.0, 0.0, 5.0]))
    xf = surface.project(np.array([3.0, 1.0, 0.0]))
    nf = surface.normal(xf)
    tangent = tangent_unit([1.0, 2.0, 0.5], nf)
    raw = 4.0 * tangent + 30.0 * nf  # about 82 degrees from the tangent plane
    plan = plan_maneuver(surface, 0.2, x0, surface.normal(x0) + [1.0, 0.0, 0.0], xf, raw)
    np.testing.assert_allclose(plan.goal_heading, tangent, atol=1e-15)
    check_reaches_goal(surface, 0.2, plan, xf, tangent)


@pytest.mark.parametrize('which', ['start', 'goal'])
@pytest.mark.parametrize('degrees', [0.0, 0.5, 0.99])
def test_heading_along_the_normal_is_rejected(which, degrees):
    x0, xf = sphere_point([0.0, 0.0, 1.0]), sphere_point([1.0, 0.0, 0.0])
    n = {'start': np.array([0.0, 0.0, 1.0]), 'goal': np.array([1.0, 0.0, 0.0])}[which]
    other = {'start': np.array([0.0, 1.0, 0.0]), 'goal': np.array([0.0, 0.0, 1.0])}[which]
    a = math.radians(degrees)
    bad = -math.cos(a) * n + math.sin(a) * other
    headings = {'start': bad, 'goal': [0.0, 1.0, 0.0]}
    if which == 'goal':
        headings = {'start': [0.0, 1.0, 0.0], 'goal': bad}
    with pytest.raises(PlanningError) as info:
        plan_maneuver(SPHERE, 0.2, x0, headings['start'], xf, headings['goal'])
    assert f'{which} heading' in str(info.value)
    assert 'normal' in str(info.value)


def test_heading_just_beyond_one_degree_of_the_normal_is_accepted():
    x0 = np.array([0.5, 1.0, -2.0])
    gamma = np.array([1.0, 0.0, 0.0])
    a = math.radians(1.5)
    raw = math.cos(a) * N_PLANE + math.sin(a) * gamma
    plan = plan_maneuver(PLANE, 0.2, x0, gamma, x0 + [1.0, 0.0, 0.0], raw)
    np.testing.assert_allclose(plan.goal_heading, gamma, atol=1e-12)


@pytest.mark.parametrize('heading', [[0.0, 0.0, 0.0], [0.0, 0.6, 0.8]])
def test_zero_heading_is_rejected(heading):
    with pytest.raises(PlanningError, match='goal heading'):
        plan_maneuver(PLANE, 0.2, [0.5, 1.0, -2.0], [1.0, 0.0, 0.0], [1.5, 1.0, -2.0], heading)


@pytest.mark.parametrize('surface', [SPHERE, PLANE], ids=['sphere', 'plane'])
@pytest.mark.parametrize('offset', [0.004, -0.009])
def test_goal_off_the_surface_within_tolerance_is_projected(surface, offset):
    x0 = surface.project(np.array([0.0, 0.0, 5.0]))
    on = surface.project(np.array([2.0, -3.0, 1.0]))
    n = surface.normal(on)
    gammaf = tangent_unit([0.0, 1.0, 1.0], n)
    plan = plan_maneuver(surface, 0.2, x0, [1.0, 0.0, 0.0], on + offset * n, gammaf)
    # The closest point: radial on the sphere, orthogonal on the plane; the same point here.
    np.testing.assert_allclose(plan.goal_position, on, atol=1e-14)
    check_reaches_goal(surface, 0.2, plan, on, gammaf)


@pytest.mark.parametrize('surface', [SPHERE, PLANE], ids=['sphere', 'plane'])
def test_goal_off_the_surface_beyond_tolerance_is_rejected(surface):
    x0 = surface.project(np.array([0.0, 0.0, 5.0]))
    on = surface.project(np.array([2.0, -3.0, 1.0]))
    goal = on + 0.02 * surface.normal(on)
    with pytest.raises(PlanningError) as info:
        plan_maneuver(surface, 0.2, x0, [1.0, 0.0, 0.0], goal, [0.0, 1.0, 1.0])
    message = str(info.value)
    assert 'goal position' in message and '0.02' in message and '0.01' in message
    # A larger tolerance accepts it; a smaller one rejects a goal the default accepts.
    plan = plan_maneuver(surface, 0.2, x0, [1.0, 0.0, 0.0], goal, [0.0, 1.0, 1.0],
                         surface_tolerance=0.05)
    np.testing.assert_allclose(plan.goal_position, on, atol=1e-14)
    with pytest.raises(PlanningError):
        plan_maneuver(surface, 0.2, x0, [1.0, 0.0, 0.0], on + 0.004 * surface.normal(on),
                      [0.0, 1.0, 1.0], surface_tolerance=0.001)


def test_start_off_the_surface_beyond_tolerance_is_rejected():
    with pytest.raises(PlanningError, match='start position'):
        plan_maneuver(PLANE, 0.2, [0.5, 1.0, -1.0], [1.0, 0.0, 0.0], [0.5, 1.0, -2.0],
                      [1.0, 0.0, 0.0])


BAD_NUMBERS = [float('nan'), float('inf'), -float('inf')]


@pytest.mark.parametrize('argument', range(4))
@pytest.mark.parametrize('bad', BAD_NUMBERS)
def test_non_finite_poses_are_rejected(argument, bad):
    arguments = [np.array([0.5, 1.0, -2.0]), np.array([1.0, 0.0, 0.0]),
                 np.array([1.5, 1.0, -2.0]), np.array([1.0, 0.0, 0.0])]
    arguments[argument][argument % 3] = bad
    with pytest.raises(PlanningError) as info:
        plan_maneuver(PLANE, 0.2, *arguments)
    message = str(info.value)
    assert ('start', 'goal')[argument // 2] in message
    assert ('position', 'heading')[argument % 2] in message
    assert str(bad) in message


@pytest.mark.parametrize('value', [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], 'abc'])
def test_malformed_poses_are_rejected(value):
    with pytest.raises(PlanningError):
        plan_maneuver(PLANE, 0.2, [0.5, 1.0, -2.0], [1.0, 0.0, 0.0], value, [1.0, 0.0, 0.0])


@pytest.mark.parametrize('name', ['disk_radius', 'phase_time'])
@pytest.mark.parametrize('value', [0.0, -0.2, float('nan'), float('inf')])
def test_non_positive_radius_or_phase_time_is_rejected(name, value):
    kwargs = {'radius': 0.2, 'phase_time': 2.0}
    kwargs['radius' if name == 'disk_radius' else 'phase_time'] = value
    with pytest.raises(InvalidParameterError) as info:
        plan_maneuver(PLANE, kwargs['radius'], [0.5, 1.0, -2.0], [1.0, 0.0, 0.0],
                      [1.5, 1.0, -2.0], [1.0, 0.0, 0.0], phase_time=kwargs['phase_time'])
    assert info.value.name == name
    assert name in str(info.value) and str(value) in str(info.value)


def test_project_pose_and_steering_angle():
    x, gamma = project_pose(SPHERE, SPHERE.center + [0.0, 0.0, 2.005], [1.0, 1.0, 1.0])
    np.testing.assert_allclose(x, sphere_point([0.0, 0.0, 1.0]), atol=1e-15)
    np.testing.assert_allclose(gamma, [2 ** -0.5, 2 ** -0.5, 0.0], atol=1e-15)
    n = np.array([0.0, 0.0, 1.0])
    rng = np.random.default_rng(40)
    for angle in list(rng.uniform(-math.pi, math.pi, 20)) + [math.pi / 2, -math.pi / 2, 0.0]:
        a = np.array([math.cos(0.3), math.sin(0.3), 0.0])
        b = np.array([math.cos(0.3 + angle), math.sin(0.3 + angle), 0.0])
        assert steering_angle(a, b, n) == pytest.approx(angle, abs=1e-14)
    assert abs(steering_angle(np.array([1.0, 0, 0]), np.array([-1.0, 0, 0]), n)) == math.pi


# ---------------------------------------------------------------------------------------------
# Random start and goal pairs


def random_case(rng, kind):
    if kind == 'sphere':
        big_r = rng.uniform(0.5, 6.0)
        surface = make_surface('sphere', {'radius': big_r,
                                          'center': rng.uniform(-5.0, 5.0, 3)})

        def on_surface():
            return surface.center + big_r * unit(rng.normal(size=3))
    else:
        surface = make_surface('plane', {'point': rng.uniform(-5.0, 5.0, 3),
                                         'normal': rng.uniform(-3.0, 3.0, 3)})
        point = np.asarray(surface.describe()['point'])

        def on_surface():
            return surface.project(point + rng.uniform(-10.0, 10.0, 3))
    x0, xf = on_surface(), on_surface()
    while True:
        h0, hf = rng.normal(size=3), rng.normal(size=3)
        if all(np.linalg.norm(np.cross(h, surface.normal(x))) > 0.1 * np.linalg.norm(h)
               for h, x in ((h0, x0), (hf, xf))):
            break
    # The goal a few millimetres off the surface, as a user would give it.
    goal = xf + rng.uniform(-0.005, 0.005) * surface.normal(xf)
    return (surface, rng.uniform(0.02, 0.5), rng.uniform(0.5, 5.0), x0, h0, goal, hf, xf,
            tangent_unit(hf, surface.normal(xf)))


def expected_phase_angles(surface, radius, x0, h0, xf, gammaf):
    """Steer, roll and steer angles from the geometry, computed here."""
    n0, nf = surface.normal(x0), surface.normal(xf)
    gamma0 = tangent_unit(h0, n0)
    chord = xf - x0
    start_direction = tangent_unit(chord, n0)
    end_direction = -tangent_unit(-chord, nf)
    if surface.kind == 'sphere':
        length = surface.radius * math.acos(float(np.clip(n0 @ nf, -1.0, 1.0)))
    else:
        length = float(np.linalg.norm(chord))
    return (signed_angle(gamma0, start_direction, n0), length / radius,
            signed_angle(end_direction, gammaf, nf))


@pytest.mark.parametrize('kind', ['sphere', 'plane'])
def test_random_plans_reach_their_goals(kind):
    rng = np.random.default_rng({'sphere': 41, 'plane': 42}[kind])
    for case in range(60):
        surface, radius, phase_time, x0, h0, goal, hf, xf, gammaf = random_case(rng, kind)
        plan = plan_maneuver(surface, radius, x0, h0, goal, hf, phase_time=phase_time)
        np.testing.assert_allclose(plan.goal_position, xf, atol=1e-12)
        np.testing.assert_allclose(plan.goal_heading, gammaf, atol=1e-12)
        assert [p.kind for p in plan.phases] == ['steer', 'roll', 'steer']
        angles = expected_phase_angles(surface, radius, x0, h0, xf, gammaf)
        np.testing.assert_allclose([p.angle for p in plan.phases], angles,
                                   rtol=1e-9, atol=ANGLE_TOLERANCE)
        assert plan.duration == pytest.approx(3 * phase_time, rel=1e-14)
        check_reaches_goal(surface, radius, plan, xf, gammaf, closed_forms=(case % 6 != 0))
