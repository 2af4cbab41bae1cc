"""
Cylinder, torus, ellipsoid, hyperboloid, cone and implicit surfaces.

References are independent of the code under test: finite differences of phi, closed forms of
the reference notes (section 0.2) written out here, the projected integrator of (4)-(5), and
the same surfaces written as implicit expressions.
"""

import math
import os

import numpy as np
import pytest
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.model.controllability import controllability_rank
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment, simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import make_surface, surface_kinds, surface_parameters

NEW_KINDS = ('cylinder', 'torus', 'ellipsoid', 'hyperboloid', 'cone', 'implicit')
#: One surface of each kind with non-default, off-centre parameters.
SURFACES = {
    'cylinder': {'radius': 1.3, 'center': (0.2, -0.1, 0.5)},
    'torus': {'major_radius': 2.0, 'minor_radius': 0.6, 'center': (0.1, 0.2, -0.3)},
    'ellipsoid': {'semi_axes': (2.0, 1.5, 1.0), 'center': (0.3, 0.0, -0.2)},
    'hyperboloid': {'semi_axes': (1.0, 1.4, 0.8), 'center': (0.0, 0.5, 0.0)},
    'cone': {'half_angle': 0.6, 'center': (0.1, 0.0, -0.4)},
    'implicit': {'phi': 'x**2 + y**2/4 + z**2 + 0.3*sin(x*y) - 1'},
}
#: Built-in surfaces and the same phi written out as an expression.
EQUIVALENT = [
    ('sphere', {'radius': 2.0}, 'x**2 + y**2 + z**2 - 4'),
    ('cylinder', {'radius': 1.5}, 'x**2 + y**2 - 2.25'),
    ('ellipsoid', {'semi_axes': (2.0, 1.5, 1.0)}, 'x**2/4 + y**2/2.25 + z**2 - 1'),
    ('hyperboloid', {'semi_axes': (1.0, 1.0, 1.0)}, 'x**2 + y**2 - z**2 - 1'),
    ('cone', {'half_angle': math.pi / 6}, 'x**2 + y**2 - tan(pi/6)**2*z**2'),
    ('torus', {'major_radius': 2.0, 'minor_radius': 0.5},
     '(sqrt(x**2 + y**2) - 2)**2 + z**2 - 0.25'),
]
RNG_SEED = 20180706


def surface_points(surface, count, rng, scale=1.5):
    """Random points on the surface (projections of points near it), away from degeneracies."""
    points = []
    while len(points) < count:
        guess = rng.normal(size=3) * scale
        if surface.kind == 'cone':
            guess[2] = abs(guess[2]) + 0.5
        try:
            x = surface.project(guess + getattr(surface, 'center', np.zeros(3)))
        except PlanningError:
            continue
        if np.linalg.norm(surface.gradient(x)) > 1e-3:
            points.append(x)
    return np.array(points)


def tangent(surface, x, rng):
    n = surface.normal(x)
    t = np.cross(n, rng.normal(size=3))
    return t / np.linalg.norm(t)


@pytest.fixture
def rng():
    return np.random.default_rng(RNG_SEED)


def test_kinds_are_registered_with_their_parameters():
    assert set(NEW_KINDS) | {'plane', 'sphere'} <= set(surface_kinds())
    names = {kind: [spec.name for spec in surface_parameters(kind)][:-1] for kind in NEW_KINDS}
    assert all(surface_parameters(kind)[-1].name == 'side' for kind in NEW_KINDS)
    assert names == {'cylinder': ['radius', 'center'],
                     'torus': ['major_radius', 'minor_radius', 'center'],
                     'ellipsoid': ['semi_axes', 'center'],
                     'hyperboloid': ['semi_axes', 'center'],
                     'cone': ['half_angle', 'center'],
                     'implicit': ['phi']}
    (phi, _) = surface_parameters('implicit')
    assert phi.is_string and not phi.is_vector
    assert not any(spec.is_string for kind in NEW_KINDS[:-1]
                   for spec in surface_parameters(kind)[:-1])


@pytest.mark.parametrize('kind', NEW_KINDS)
def test_describe_round_trips_through_make_surface(kind):
    surface = make_surface(kind, SURFACES[kind])
    described = surface.describe()
    assert described['kind'] == kind
    again = make_surface(kind, {k: v for k, v in described.items() if k != 'kind'})
    assert again.describe() == described


@pytest.mark.parametrize('kind', NEW_KINDS)
def test_gradient_and_hessian_match_finite_differences(kind, rng):
    surface = make_surface(kind, SURFACES[kind])
    step = 1e-5
    for x in surface_points(surface, 5, rng):
        eye = np.eye(3) * step
        fd_gradient = np.array([(surface.phi(x + e) - surface.phi(x - e)) / (2 * step)
                                for e in eye])
        fd_hessian = np.array([(surface.gradient(x + e) - surface.gradient(x - e)) / (2 * step)
                               for e in eye])
        scale = 1.0 + np.abs(fd_hessian).max()
        np.testing.assert_allclose(surface.gradient(x), fd_gradient, atol=1e-8 * scale)
        np.testing.assert_allclose(surface.hessian(x), fd_hessian, atol=1e-7 * scale)
    points = surface_points(surface, 4, rng)
    np.testing.assert_allclose(surface.hessians(points),
                               np.array([surface.hessian(p) for p in points]), atol=1e-14)
    np.testing.assert_allclose(surface.gradient(points),
                               np.array([surface.gradient(p) for p in points]), atol=1e-14)


@pytest.mark.parametrize('kind', NEW_KINDS)
def test_projection_lands_on_the_surface_along_the_normal(kind, rng):
    surface = make_surface(kind, SURFACES[kind])
    for x in surface_points(surface, 5, rng):
        n = surface.normal(x)
        off = x + 0.01 * n
        y = surface.project(off)
        assert abs(float(surface.phi(y))) < 1e-12
        np.testing.assert_allclose(y, x, atol=1e-4)
        # First order |phi| / |grad phi| in general: off by O(d^2 kappa).
        assert float(surface.distance(off)) == pytest.approx(0.01, rel=0.05)
        if kind in ('cylinder', 'torus', 'cone'):
            # Exact closest points: the offset along the normal comes straight back.
            np.testing.assert_allclose(y, x, atol=1e-12)
            assert float(surface.distance(off)) == pytest.approx(0.01, abs=1e-12)


@pytest.mark.parametrize('kind, params, name', [
    ('torus', {'major_radius': 1.0, 'minor_radius': 1.0}, 'minor_radius'),
    ('torus', {'major_radius': 1.0, 'minor_radius': 2.0}, 'minor_radius'),
    ('torus', {'major_radius': -1.0}, 'major_radius'),
    ('cylinder', {'radius': 0.0}, 'radius'),
    ('cone', {'half_angle': math.pi / 2}, 'half_angle'),
    ('cone', {'half_angle': 0.0}, 'half_angle'),
    ('ellipsoid', {'semi_axes': (1.0, -1.0, 1.0)}, 'semi_axes'),
    ('hyperboloid', {'semi_axes': (1.0, 1.0, 0.0)}, 'semi_axes'),
    ('hyperboloid', {'semi_axes': (1.0, 1.0)}, 'semi_axes'),
    ('implicit', {'phi': 3.0}, 'phi'),
    ('implicit', {'phi': '2 + pi'}, 'phi'),
])
def test_bad_parameters_are_refused_naming_the_parameter(kind, params, name):
    with pytest.raises(InvalidParameterError) as caught:
        make_surface(kind, params)
    assert caught.value.name == name


def test_small_circle_on_an_implicit_sphere():
    """Constant rates trace a small circle: cot(rho) = R w_s / v, period 2 pi R sin(rho) / v."""
    sphere = make_surface('implicit', {'phi': 'x**2 + y**2 + z**2 - 4'})
    radius, speed, w_s = 0.2, 2.0, 0.8
    rho = math.atan2(speed, 2.0 * w_s)
    period = 2.0 * math.pi * 2.0 * math.sin(rho) / speed
    assert rho == pytest.approx(0.896055, abs=1e-6)
    assert period == pytest.approx(4.906343, abs=1e-6)
    start = DiskState(np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]), speed / radius, w_s)
    half = integrate_segment(sphere, radius, start, 0.0, 0.0, 0.5 * period)
    # Half way round, the point is the far end of the circle's diameter through the start; the
    # circle's centre lies to the left (n x gamma = +y) since w_s > 0 turns counter-clockwise.
    far = 2.0 * np.array([0.0, math.sin(2 * rho), math.cos(2 * rho)])
    np.testing.assert_allclose(half.position, far, atol=1e-9)
    end = integrate_segment(sphere, radius, half, 0.0, 0.0, 0.5 * period)
    np.testing.assert_allclose(end.position, start.position, atol=1e-9)
    np.testing.assert_allclose(end.heading, start.heading, atol=1e-9)


@pytest.mark.parametrize('closed_forms', [True, False])
def test_helix_on_the_cylinder(closed_forms):
    a, beta, r = 1.5, 0.7, 0.2
    cylinder = make_surface('cylinder', {'radius': a})
    x0 = np.array([a, 0.0, 0.0])
    gamma0 = np.array([0.0, math.sin(beta), math.cos(beta)])
    kappa = math.sin(beta) ** 2 / a
    assert cylinder.normal_curvature(x0, gamma0) == pytest.approx(kappa, rel=1e-14)
    s = 7.0
    state = integrate_segment(cylinder, r, DiskState(x0, gamma0, s / r / 2.0), 0.0, 0.0, 2.0,
                              closed_forms=closed_forms)
    helix = np.array([a * math.cos(s * math.sin(beta) / a), a * math.sin(s * math.sin(beta) / a),
                      s * math.cos(beta)])
    angle = s * math.sin(beta) / a
    heading = np.array([-math.sin(beta) * math.sin(angle), math.sin(beta) * math.cos(angle),
                        math.cos(beta)])
    np.testing.assert_allclose(state.position, helix, atol=1e-9)
    np.testing.assert_allclose(state.heading, heading, atol=1e-9)


@pytest.mark.parametrize('closed_forms', [True, False])
def test_ruling_of_the_hyperboloid(closed_forms):
    hyperboloid = make_surface('hyperboloid', {'semi_axes': (1.0, 1.0, 1.0)})
    x0 = np.array([1.0, 0.0, 0.0])
    gamma = np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0)
    assert hyperboloid.normal_curvature(x0, gamma) == pytest.approx(0.0, abs=1e-15)
    r, time = 0.2, 2.0
    state = integrate_segment(hyperboloid, r, DiskState(x0, gamma, math.sqrt(2.0) / r / time),
                              0.0, 0.0, time, closed_forms=closed_forms)
    np.testing.assert_allclose(state.position, [1.0, 1.0, 1.0], atol=1e-9)
    np.testing.assert_allclose(state.heading, gamma, atol=1e-9)


@pytest.mark.parametrize('circle', ['outer equator', 'inner equator', 'meridian'])
def test_equators_and_meridians_of_the_torus_are_geodesics(circle):
    big, small, r = 2.0, 0.5, 0.2
    torus = make_surface('torus', {'major_radius': big, 'minor_radius': small})
    if circle == 'meridian':
        x0, gamma0, length = np.array([big + small, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]), 2.0
    else:
        rho = big + small if circle == 'outer equator' else big - small
        x0, gamma0, length = np.array([rho, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), 5.0
    trajectory = simulate(torus, r, DiskState(x0, gamma0),
                          [_roll_segment(length, r)], sample_time=0.05)
    p = trajectory.positions
    if circle == 'meridian':
        np.testing.assert_allclose(p[:, 1], 0.0, atol=1e-9)
        angle = length / small
        np.testing.assert_allclose(trajectory.final.position,
                                   [big + small * math.cos(angle), 0.0, small * math.sin(angle)],
                                   atol=1e-9)
    else:
        np.testing.assert_allclose(p[:, 2], 0.0, atol=1e-9)
        np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), x0[0], atol=1e-9)
        angle = length / x0[0]
        np.testing.assert_allclose(trajectory.final.position,
                                   [x0[0] * math.cos(angle), x0[0] * math.sin(angle), 0.0],
                                   atol=1e-9)
    assert trajectory.max_residual < 1e-12


def _roll_segment(length, r):
    """One constant-acceleration roll from rest over ``length`` metres in 2 s (not to rest)."""
    return Segment(0.0, 2.0, 2.0 * (length / r) / 4.0, 0.0)


def test_cone_geodesics_are_straight_lines_of_the_unrolled_cone(rng):
    alpha = 0.6
    cone = make_surface('cone', {'half_angle': alpha})
    x0 = np.array([2.0 * math.sin(alpha), 0.0, 2.0 * math.cos(alpha)])
    theta = 2.0
    xf = 1.5 * np.array([math.sin(alpha) * math.cos(theta), math.sin(alpha) * math.sin(theta),
                         math.cos(alpha)])
    heading = np.array([0.0, 1.0, 0.0])
    path = shortest_geodesic(cone, x0, xf, heading)
    # Unrolled: slant distances 2 and 1.5, developed angle theta sin(alpha).
    chord = math.sqrt(4.0 + 2.25 - 6.0 * math.cos(theta * math.sin(alpha)))
    assert path.length == pytest.approx(chord, rel=1e-13)
    polyline = np.sum(np.linalg.norm(np.diff(path.points, axis=0), axis=1))
    assert polyline == pytest.approx(chord, rel=1e-3)
    assert polyline <= chord + 1e-12
    np.testing.assert_allclose(cone.phi(path.points), 0.0, atol=1e-12)
    # The flow and the projected integrator of (4)-(5) agree with the path.
    flow_end, flow_heading = cone.geodesic_flow(x0, path.start_tangent, chord)
    np.testing.assert_allclose(flow_end, xf, atol=1e-12)
    np.testing.assert_allclose(flow_heading, path.end_tangent, atol=1e-12)
    r = 0.2
    state = integrate_segment(cone, r, DiskState(x0, path.start_tangent, chord / r), 0.0, 0.0,
                              1.0, closed_forms=False)
    np.testing.assert_allclose(state.position, xf, atol=1e-9)
    np.testing.assert_allclose(state.heading, path.end_tangent, atol=1e-9)


def test_cone_apex_is_rejected_everywhere():
    cone = make_surface('cone', {'half_angle': 0.5})
    with pytest.raises(PlanningError, match='apex'):
        cone.project(np.array([1e-8, 0.0, 1e-8]))
    x0 = np.array([math.sin(0.5), 0.0, math.cos(0.5)])
    heading_in = -x0 / np.linalg.norm(x0)
    with pytest.raises(PlanningError, match='apex'):
        cone.geodesic_flow(x0, heading_in, 2.0)
    lower = np.array([math.sin(0.5), 0.0, -math.cos(0.5)])
    with pytest.raises(PlanningError, match='nappes'):
        plan_maneuver(cone, 0.2, x0, [0.0, 1.0, 0.0], lower, [0.0, 1.0, 0.0])
    with pytest.raises(PlanningError, match='apex'):
        plan_maneuver(cone, 0.2, [0.0, 0.0, 1e-7], [1.0, 0.0, 0.0], x0, [0.0, 1.0, 0.0])


@pytest.mark.parametrize('text', [
    "__import__('os').system('touch {marker}')",
    'x.__class__',
    'lambda: x',
    'x[0]',
    'y if x else z',
    'exec("1")',
    'os',
    'w + x',
    'x^2 + y',
    '1j*x',
    "'x'",
    'sin(x, y)',
    'sin',
    'x = 1',
    'x; y',
    'x\n+ y',
    'x == y',
    'abs(x)',
    'x + ',
    '0x10*x',
    '',
    'x' + ' + x' * 1000,
])
def test_unsafe_or_invalid_expressions_are_rejected_before_evaluation(text, tmp_path):
    marker = tmp_path / 'pwned'
    with pytest.raises(InvalidParameterError) as caught:
        make_surface('implicit', {'phi': text.format(marker=marker)})
    assert caught.value.name == 'phi'
    assert not marker.exists()
    assert not os.path.exists(str(marker))


def test_power_hint_for_caret():
    with pytest.raises(InvalidParameterError, match=r'use \*\* for powers'):
        make_surface('implicit', {'phi': 'x^2 + y^2 + z^2 - 1'})


def test_degenerate_points_of_an_implicit_surface_are_refused():
    surface = make_surface('implicit', {'phi': 'x**2 + y**2 + z**2'})
    with pytest.raises(PlanningError, match='vanishes'):
        surface.project(np.zeros(3))
    with pytest.raises(PlanningError, match='vanishes'):
        plan_maneuver(surface, 0.2, np.zeros(3), [1.0, 0.0, 0.0], np.zeros(3), [0.0, 1.0, 0.0])
    cone = make_surface('implicit', {'phi': 'x**2 + y**2 - z**2'})
    with pytest.raises(PlanningError, match='vanishes'):
        cone.project(np.zeros(3))


@pytest.mark.parametrize('kind, params, expression', EQUIVALENT,
                         ids=[e[0] for e in EQUIVALENT])
def test_implicit_reproduces_the_built_in_surface(kind, params, expression, rng):
    built_in = make_surface(kind, params)
    implicit = make_surface('implicit', {'phi': expression})
    for x in surface_points(built_in, 6, rng):
        assert float(implicit.phi(x)) == pytest.approx(float(built_in.phi(x)), abs=1e-12)
        n, shape = built_in.normal_and_shape_operator(x)
        n_i, shape_i = implicit.normal_and_shape_operator(x)
        np.testing.assert_allclose(n_i, n, atol=1e-12)
        np.testing.assert_allclose(shape_i, shape, atol=1e-12)
    x0, xf = surface_points(built_in, 2, rng)
    heading0, headingf = tangent(built_in, x0, rng), tangent(built_in, xf, rng)
    plans = [plan_maneuver(s, 0.2, x0, heading0, xf, headingf) for s in (built_in, implicit)]
    assert [p.kind for p in plans[0].phases] == [p.kind for p in plans[1].phases]
    for a, b in zip(plans[0].phases, plans[1].phases):
        assert b.angle == pytest.approx(a.angle, abs=1e-9)
        assert b.duration == a.duration
    assert plans[1].path.length == pytest.approx(plans[0].path.length, abs=1e-9)
    np.testing.assert_allclose(plans[1].path.end_tangent, plans[0].path.end_tangent, atol=1e-9)
    for a, b in zip(plans[0].segments, plans[1].segments):
        assert (b.start, b.duration) == pytest.approx((a.start, a.duration), abs=1e-12)
        assert (b.u1, b.u2) == pytest.approx((a.u1, a.u2), abs=1e-9)


@pytest.mark.parametrize('kind', NEW_KINDS)
def test_controllability_rank_is_five_at_sampled_equilibria(kind, rng):
    surface = make_surface(kind, SURFACES[kind])
    for x in surface_points(surface, 6, rng):
        for _ in range(3):
            assert controllability_rank(surface, 0.2, x, tangent(surface, x, rng)) == 5


@pytest.mark.parametrize('name', NEW_KINDS)
def test_example_config_reaches_its_goal(name):
    values = read_parameters(config_path(name))
    kind = values['surface.kind']
    assert kind == name
    surface = make_surface(kind, {key[len('surface.'):]: value for key, value in values.items()
                                  if key.startswith('surface.') and key != 'surface.kind'})
    radius = values['disk_radius']
    plan = plan_maneuver(surface, radius, values['initial_position'], values['initial_heading'],
                         values['example.goal_position'], values['example.goal_heading'],
                         values['phase_time'])
    assert len(plan.phases) == 3 and plan.phases[1].kind == 'roll'
    trajectory = simulate(surface, radius, plan.start, plan.segments)
    final = trajectory.final
    assert np.linalg.norm(final.position - plan.goal_position) < 1e-6
    assert np.linalg.norm(final.heading - plan.goal_heading) < 1e-6
    assert abs(final.rolling_rate) < 1e-9 and abs(final.steering_rate) < 1e-9
    assert trajectory.max_residual < 1e-9
