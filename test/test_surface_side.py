"""
The inside of a surface (``side: inside``): flipped normal, same geometry, mirrored steering.

References: the outside surface of the same kind (phi, n and N negated exactly), the mirror
symmetry of (4)-(5) (with n -> -n and N -> -N, gamma' = w_s n x gamma - v kappa_n n keeps its
curvature term and turns the steering the other way, so the inside with w_s is the outside
with -w_s), the generic projected integrator against the closed forms, a circle on a plane
written out here, and the bridge's force balance worked by hand for a horizontal pipe.
"""

import math

import numpy as np
import pytest
from robots import strong_robot
from rolling_disk_ros.bags.surface_json import surface_from_json, surface_to_json
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment, simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.robot.actuation import actuate, hold
from rolling_disk_ros.core.surfaces import InsideSurface, make_surface

#: One surface of each kind (the implicit one a horizontal pipe along x).
SURFACES = {
    'plane': {'point': (0.1, 0.2, 0.3), 'normal': (0.0, 0.6, 0.8)},
    'sphere': {'radius': 1.7, 'center': (0.2, -0.1, 0.4)},
    'cylinder': {'radius': 1.3, 'center': (0.2, -0.1, 0.5)},
    'torus': {'major_radius': 2.0, 'minor_radius': 0.6, 'center': (0.1, 0.2, -0.3)},
    'ellipsoid': {'semi_axes': (2.0, 1.5, 1.0), 'center': (0.3, 0.0, -0.2)},
    'hyperboloid': {'semi_axes': (1.0, 1.4, 0.8), 'center': (0.0, 0.5, 0.0)},
    'cone': {'half_angle': 0.6, 'center': (0.1, 0.0, -0.4)},
    'implicit': {'phi': 'y**2 + z**2 - 0.25'},
}
#: Where on each surface the tests start (projected), and the start heading (projected).
STARTS = {
    'plane': ((0.5, 0.0, 0.0), (1.0, 0.0, 0.0)),
    'sphere': ((1.0, 0.5, 1.5), (0.0, 1.0, 0.0)),
    'cylinder': ((1.5, 0.0, 0.5), (0.0, 1.0, 1.0)),
    'torus': ((2.6, 0.2, 0.0), (0.0, 1.0, 0.5)),
    'ellipsoid': ((2.3, 0.0, 0.0), (0.0, 1.0, 0.3)),
    'hyperboloid': ((1.0, 0.5, 0.2), (0.0, 0.0, 1.0)),
    'cone': ((0.7, 0.0, 1.0), (0.0, 1.0, 0.0)),
    'implicit': ((0.3, 0.0, 0.5), (1.0, 1.0, 0.0)),
}
#: Identities that hold exactly up to round-off.
EXACT = 1e-12
#: The generic (projected Dormand-Prince) integrator against closed forms and each other [m].
INTEGRATION = 1e-9
G = 9.81


def pair(kind):
    """Return the (outside, inside) surfaces of a kind."""
    return (make_surface(kind, SURFACES[kind]),
            make_surface(kind, {**SURFACES[kind], 'side': 'inside'}))


def start_state(surface, kind, w_r=0.0, w_s=0.0):
    """Return the start state of ``kind`` on ``surface``, projected, with the given rates."""
    position, heading = STARTS[kind]
    x = surface.project(np.asarray(position, dtype=float))
    n = surface.normal(x)
    t = np.asarray(heading, dtype=float)
    t = t - (t @ n) * n
    return DiskState(x, t / np.linalg.norm(t), w_r, w_s)


@pytest.mark.parametrize('kind', sorted(SURFACES))
def test_inside_negates_phi_n_and_n_shape_operator_and_keeps_the_point_set(kind):
    outside, inside = pair(kind)
    assert isinstance(inside, InsideSurface) and inside.side == 'inside'
    assert outside.side == 'outside' and inside.kind == outside.kind == kind
    x = start_state(outside, kind).position
    near = x + np.array([0.01, -0.02, 0.015])
    assert float(inside.phi(near)) == -float(outside.phi(near))
    np.testing.assert_array_equal(inside.gradient(near), -outside.gradient(near))
    np.testing.assert_array_equal(inside.hessian(near), -outside.hessian(near))
    n_out, shape_out = outside.normal_and_shape_operator(x)
    n_in, shape_in = inside.normal_and_shape_operator(x)
    np.testing.assert_allclose(n_in, -n_out, atol=EXACT)
    np.testing.assert_allclose(shape_in, -shape_out, atol=EXACT)
    np.testing.assert_allclose(inside.normal(x), n_in, atol=EXACT)
    np.testing.assert_allclose(inside.shape_operator(x), shape_in, atol=EXACT)
    # The same N from the generic formula (I - n n^T) H / |grad phi| with the negated phi.
    g, h = inside.gradient(x), inside.hessian(x)
    n = g / np.linalg.norm(g)
    np.testing.assert_allclose(shape_in, (h - np.outer(n, n @ h)) / np.linalg.norm(g),
                               atol=1e-10)
    gamma = start_state(outside, kind).heading
    assert inside.normal_curvature(x, gamma) == pytest.approx(
        -outside.normal_curvature(x, gamma), abs=EXACT)
    np.testing.assert_allclose(inside.project(near), outside.project(near), atol=EXACT)
    assert float(inside.distance(near)) == float(outside.distance(near))


@pytest.mark.parametrize('kind', sorted(SURFACES))
def test_side_round_trips_through_describe_and_the_bag_json(kind):
    outside, inside = pair(kind)
    assert 'side' not in outside.describe()
    described = inside.describe()
    assert described == {**outside.describe(), 'side': 'inside'}
    again = make_surface(kind, {k: v for k, v in described.items() if k != 'kind'})
    assert again.describe() == described
    assert surface_from_json(surface_to_json(inside)).describe() == described
    assert make_surface(kind, {**SURFACES[kind], 'side': 'outside'}).describe() == \
        outside.describe()


def test_a_bad_side_is_refused_naming_it():
    with pytest.raises(InvalidParameterError) as info:
        make_surface('sphere', {'side': 'under'})
    assert info.value.name == 'side' and 'outside | inside' in str(info.value)


def test_a_circle_on_the_inside_of_a_plane_turns_clockwise_seen_from_plus_z():
    # Normal -z, sigma = n x gamma = -y for gamma = x: w_s > 0 turns towards -y.
    plane = make_surface('plane', {'side': 'inside'})
    w_r, w_s, r, t = 2.0, 0.5, 0.2, 3.0
    state = DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]), w_r, w_s)
    end = integrate_segment(plane, r, state, 0.0, 0.0, t)
    rho, angle = r * w_r / w_s, w_s * t
    np.testing.assert_allclose(end.position, [rho * math.sin(angle),
                                              -rho * (1.0 - math.cos(angle)), 0.0],
                               atol=INTEGRATION)
    np.testing.assert_allclose(end.heading, [math.cos(angle), -math.sin(angle), 0.0],
                               atol=INTEGRATION)


@pytest.mark.parametrize('kind', sorted(SURFACES))
def test_the_inside_with_w_s_is_the_outside_with_minus_w_s(kind):
    outside, inside = pair(kind)
    segments = [Segment(0.0, 0.6, 1.5, 0.8), Segment(0.6, 0.5, -0.5, -2.0),
                Segment(1.1, 0.4, 0.0, 0.0)]
    mirrored = [Segment(s.start, s.duration, s.u1, -s.u2) for s in segments]
    state = start_state(outside, kind, 0.5, 0.3)
    inside_run = simulate(inside, 0.2, state, segments)
    outside_run = simulate(outside, 0.2, DiskState(state.position, state.heading, 0.5, -0.3),
                           mirrored)
    np.testing.assert_allclose(inside_run.positions, outside_run.positions, atol=INTEGRATION)
    np.testing.assert_allclose(inside_run.headings, outside_run.headings, atol=INTEGRATION)
    np.testing.assert_allclose(inside_run.rates[:, 1], -outside_run.rates[:, 1], atol=EXACT)
    assert inside_run.max_residual < 1e-12


@pytest.mark.parametrize('kind', sorted(SURFACES))
@pytest.mark.parametrize('motion', ['roll', 'turn'])
def test_inside_closed_forms_agree_with_the_generic_integrator(kind, motion):
    inside = pair(kind)[1]
    u1, u2, w_r, w_s = (0.8, 0.0, 1.0, 0.0) if motion == 'roll' else (0.0, 1.5, 0.0, 0.4)
    state = start_state(inside, kind, w_r, w_s)
    exact = integrate_segment(inside, 0.2, state, u1, u2, 1.2, closed_forms=True)
    generic = integrate_segment(inside, 0.2, state, u1, u2, 1.2, closed_forms=False)
    np.testing.assert_allclose(exact.position, generic.position, atol=INTEGRATION)
    np.testing.assert_allclose(exact.heading, generic.heading, atol=INTEGRATION)


@pytest.mark.parametrize('kind, path', [('sphere', 'geodesic'), ('sphere', 'plane_section'),
                                        ('plane', 'plane_section'), ('cylinder', 'geodesic'),
                                        ('cylinder', 'plane_section'), ('torus', 'geodesic'),
                                        ('implicit', 'geodesic')])
def test_inside_plans_mirror_the_outside_ones_and_reach_the_goal(kind, path):
    outside, inside = pair(kind)
    x0, gamma0 = start_state(outside, kind).position, start_state(outside, kind).heading
    rng = np.random.default_rng(7)
    xf = outside.project(x0 + 0.8 * rng.normal(size=3) * [1.0, 1.0, 0.3])
    nf = outside.normal(xf)
    gammaf = np.cross(nf, rng.normal(size=3))
    gammaf /= np.linalg.norm(gammaf)
    segments = 200 if path == 'plane_section' else 2000
    plans = [plan_maneuver(s, 0.2, x0, gamma0, xf, gammaf, 2.0, path=path,
                           section_segments=segments) for s in (outside, inside)]
    assert [p.kind for p in plans[1].phases] == [p.kind for p in plans[0].phases]
    for a, b in zip(plans[0].phases, plans[1].phases):
        assert b.angle == pytest.approx(-a.angle if a.kind == 'steer' else a.angle, abs=1e-9)
    assert plans[1].path.length == pytest.approx(plans[0].path.length, abs=1e-9)
    final = simulate(inside, 0.2, plans[1].start, plans[1].segments).final
    reach = 1e-4 if path == 'plane_section' and kind == 'cylinder' else 1e-6
    assert np.linalg.norm(final.position - plans[1].goal_position) < reach
    assert np.linalg.norm(final.heading - plans[1].goal_heading) < reach


@pytest.mark.parametrize('kind, params, top, along_axis, gravity', [
    ('cylinder', {'radius': 0.5}, (0.0, 0.5, 0.0), (0.0, 0.0, 1.0), (0.0, -G, 0.0)),
    ('implicit', {'phi': 'y**2 + z**2 - 0.25'}, (0.3, 0.0, 0.5), (1.0, 0.0, 0.0),
     (0.0, 0.0, -G)),
])
def test_magnet_at_the_top_of_a_horizontal_pipe_interior_carries_the_hanging_weight(
        kind, params, top, along_axis, gravity):
    m, sf, mu, a, r = 2.0, 1.25, 0.5, 0.5, 0.05
    robot = strong_robot(gravity)
    inside = make_surface(kind, {**params, 'side': 'inside'})
    outside = make_surface(kind, params)
    x = np.asarray(top, dtype=float)
    axis = np.asarray(along_axis, dtype=float)
    around = np.cross(np.asarray(gravity) / G, axis)
    for heading in (axis, around):
        at_rest = DiskState(x, heading)
        assert hold(robot, inside, at_rest).magnet_force == pytest.approx(sf * m * G, rel=1e-12)
        # On top of the same pipe from outside, gravity alone presses the robot on.
        assert hold(robot, outside, at_rest).magnet_force == 0.0
    # Rolling around the pipe at v: the centripetal load now presses the robot on as well,
    # F_req = SF m (|a_t - g_t| / mu + |g| - v^2 / a) with a_t = r u1 gamma, g_t = 0.
    w_r, u1 = 20.0, 30.0
    v = r * w_r
    moving = actuate(robot, inside, DiskState(x, around, w_r, 0.0), u1, 0.0)
    expected = sf * m * (r * u1 / mu + G - v * v / a)
    assert moving.required_magnet_force == pytest.approx(expected, rel=1e-12)
    assert moving.contact_force == pytest.approx(moving.magnet_force - m * G + m * v * v / a,
                                                 rel=1e-12)


def test_a_point_off_the_inside_surface_is_still_projected_and_refused_alike():
    outside, inside = pair('cylinder')
    with pytest.raises(PlanningError):
        outside.project(np.array([0.2, -0.1, 0.0]))
    with pytest.raises(PlanningError):
        inside.project(np.array([0.2, -0.1, 0.0]))
