"""
The numerical shortest geodesic of rolling_disk_ros.core.geodesics.solver.

Checked against closed forms (great circles, helices of the unrolled cylinder, straight lines of
the unrolled cone, rulings of the hyperboloid, torus equators) and, on the torus and the
ellipsoid, against an independent estimate: a graph search on a parametric grid of the surface
followed by minimisation of a discrete polyline energy, extrapolated in the number of segments;
where several geodesics compete, against the shortest of those a dense fan of scipy solve_ivp
rays finds (refined by least_squares).
"""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.geodesics import solver as geodesic
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.surfaces import make_surface
from scipy.optimize import minimize
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

RNG_SEED = 6
#: The solver's lengths and tangents against closed forms.
CLOSED_FORM_TOLERANCE = 1e-9
#: Relative agreement with the polyline estimate (its own error is about 1e-9).
REFERENCE_TOLERANCE = 1e-7


def torus_parametrisation(big, small):
    """(F, dF/du, dF/dv, inverse) of the torus, u the azimuth and v the tube angle."""
    def point(u, v):
        rho = big + small * np.cos(v)
        return np.stack((rho * np.cos(u), rho * np.sin(u), small * np.sin(v)), -1)

    def derivatives(u, v):
        rho = big + small * np.cos(v)
        du = np.stack((-rho * np.sin(u), rho * np.cos(u), 0 * u), -1)
        dv = np.stack((-small * np.sin(v) * np.cos(u), -small * np.sin(v) * np.sin(u),
                       small * np.cos(v)), -1)
        return du, dv

    def inverse(p):
        return (math.atan2(p[1], p[0]), math.atan2(p[2], math.hypot(p[0], p[1]) - big))

    return point, derivatives, inverse, (-math.pi, math.pi), True


def ellipsoid_parametrisation(a, b, c):
    """(F, dF/du, dF/dv, inverse) of the ellipsoid, u the longitude and v the latitude."""
    def point(u, v):
        return np.stack((a * np.cos(v) * np.cos(u), b * np.cos(v) * np.sin(u), c * np.sin(v)), -1)

    def derivatives(u, v):
        du = np.stack((-a * np.cos(v) * np.sin(u), b * np.cos(v) * np.cos(u), 0 * u), -1)
        dv = np.stack((-a * np.sin(v) * np.cos(u), -b * np.sin(v) * np.sin(u), c * np.cos(v)), -1)
        return du, dv

    def inverse(p):
        return (math.atan2(p[1] / b, p[0] / a), math.asin(max(-1.0, min(1.0, p[2] / c))))

    return point, derivatives, inverse, (-0.499 * math.pi, 0.499 * math.pi), False


def graph_path(parametrisation, p0, pf, nu=240, nv=120):
    """Dijkstra on a (u, v) grid with 16 neighbours; the (u, v) of the path from p0 to pf."""
    point, _, _, v_range, periodic = parametrisation
    u = np.linspace(-math.pi, math.pi, nu, endpoint=False)
    v = np.linspace(*v_range, nv, endpoint=not periodic)
    grid_u, grid_v = np.meshgrid(u, v, indexing='ij')
    flat = point(grid_u, grid_v).reshape(-1, 3)
    index = np.arange(nu * nv).reshape(nu, nv)
    rows, cols = [], []
    for du, dv in ((1, 0), (0, 1), (1, 1), (1, -1), (2, 1), (1, 2), (2, -1), (1, -2)):
        i = np.broadcast_to((np.arange(nu)[:, None] + du) % nu, (nu, nv))
        j = np.arange(nv)[None, :] + dv
        valid = np.broadcast_to((j >= 0) & (j < nv) | periodic, (nu, nv))
        j = np.broadcast_to(j % nv, (nu, nv))
        rows.append(index[valid])
        cols.append(index[i[valid], j[valid]])
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    weights = np.linalg.norm(flat[rows] - flat[cols], axis=1)
    graph = coo_matrix((weights, (rows, cols)), shape=(nu * nv,) * 2).tocsr()
    start = int(np.argmin(np.linalg.norm(flat - p0, axis=1)))
    end = int(np.argmin(np.linalg.norm(flat - pf, axis=1)))
    _, predecessors = dijkstra(graph, directed=False, indices=start, return_predecessors=True)
    path = [end]
    while path[-1] != start:
        path.append(predecessors[path[-1]])
    return grid_u.ravel()[path[::-1]], grid_v.ravel()[path[::-1]]


def polyline_length(parametrisation, p0, pf, us, vs, segments):
    """Length of the polyline of minimal discrete energy sum |P_i+1 - P_i|^2 near (us, vs)."""
    point, derivatives, inverse, _, _ = parametrisation
    u0, v0 = inverse(p0)
    uf, vf = inverse(pf)
    us = np.unwrap(np.concatenate(([u0], us, [uf])))
    vs = np.unwrap(np.concatenate(([v0], vs, [vf])))
    arc = np.concatenate(([0.0], np.cumsum(np.linalg.norm(np.diff(point(us, vs), axis=0),
                                                          axis=1))))
    t = np.linspace(0.0, arc[-1], segments + 1)
    u_end, v_end = np.interp(t, arc, us), np.interp(t, arc, vs)

    def unpack(z):
        return (np.concatenate(([u_end[0]], z[:segments - 1], [u_end[-1]])),
                np.concatenate(([v_end[0]], z[segments - 1:], [v_end[-1]])))

    def energy(z):
        u, v = unpack(z)
        d = np.diff(point(u, v), axis=0)
        du, dv = derivatives(u[1:-1], v[1:-1])
        g = 2.0 * (d[:-1] - d[1:])
        return float((d * d).sum()), np.concatenate((np.einsum('ki,ki->k', du, g),
                                                     np.einsum('ki,ki->k', dv, g)))

    result = minimize(energy, np.concatenate((u_end[1:-1], v_end[1:-1])), jac=True,
                      method='L-BFGS-B', options={'maxiter': 50000, 'maxfun': 100000,
                                                  'ftol': 1e-16, 'gtol': 1e-14, 'maxcor': 30})
    u, v = unpack(result.x)
    return float(np.linalg.norm(np.diff(point(u, v), axis=0), axis=1).sum())


def reference_length(parametrisation, p0, pf, segments=100):
    """Richardson extrapolation of the minimal polylines with ``segments`` and twice as many."""
    us, vs = graph_path(parametrisation, p0, pf)
    coarse = polyline_length(parametrisation, p0, pf, us, vs, segments)
    fine = polyline_length(parametrisation, p0, pf, us, vs, 2 * segments)
    return (4.0 * fine - coarse) / 3.0


def roll_along(surface, path, x0):
    """Roll the disk with w_s = 0 over the path's length with the projected integrator."""
    r = 0.2
    state = DiskState(x0, path.start_tangent, path.length / r)
    return integrate_segment(surface, r, state, 0.0, 0.0, 1.0, closed_forms=False)


def assert_same_geodesic(numerical, closed):
    assert numerical.length == pytest.approx(closed.length, abs=CLOSED_FORM_TOLERANCE)
    np.testing.assert_allclose(numerical.start_tangent, closed.start_tangent,
                               atol=CLOSED_FORM_TOLERANCE)
    np.testing.assert_allclose(numerical.end_tangent, closed.end_tangent,
                               atol=CLOSED_FORM_TOLERANCE)


@pytest.fixture
def rng():
    return np.random.default_rng(RNG_SEED)


def test_great_circles_of_the_sphere(rng):
    sphere = make_surface('sphere', {'radius': 2.0, 'center': (0.5, 0.0, -1.0)})
    for _ in range(3):
        x0, xf = (sphere.project(sphere.center + rng.normal(size=3)) for _ in range(2))
        heading = np.cross(sphere.normal(x0), rng.normal(size=3))
        assert_same_geodesic(geodesic.numerical_shortest_geodesic(sphere, x0, xf, heading),
                             shortest_geodesic(sphere, x0, xf, heading))


@pytest.mark.parametrize('turn', [0.4, 2.5, -3.0])
def test_helices_of_the_cylinder(turn):
    a = 1.2
    cylinder = make_surface('cylinder', {'radius': a})
    x0 = np.array([a, 0.0, 0.3])
    xf = np.array([a * math.cos(turn), a * math.sin(turn), 1.5])
    heading = np.array([0.0, 1.0, 0.0])
    closed = shortest_geodesic(cylinder, x0, xf, heading)
    # Unrolled: a straight line from (0, 0.3) to (a turn, 1.5).
    assert closed.length == pytest.approx(math.hypot(a * turn, 1.2), rel=1e-14)
    assert_same_geodesic(geodesic.numerical_shortest_geodesic(cylinder, x0, xf, heading), closed)


def test_cylinder_ties_go_the_way_of_the_heading():
    cylinder = make_surface('cylinder', {'radius': 1.0})
    x0, xf = np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 1.0])
    for side in (1.0, -1.0):
        path = shortest_geodesic(cylinder, x0, xf, np.array([0.0, side, 1.0]))
        assert path.length == pytest.approx(math.hypot(math.pi, 1.0), rel=1e-14)
        assert math.copysign(1.0, path.start_tangent[1]) == side
        numerical = geodesic.numerical_shortest_geodesic(cylinder, x0, xf,
                                                         np.array([0.0, side, 1.0]))
        assert_same_geodesic(numerical, path)


def test_straight_lines_of_the_cone():
    alpha = 0.5
    cone = make_surface('cone', {'half_angle': alpha, 'center': (0.0, 0.0, 1.0)})
    x0 = cone.center + 2.0 * np.array([math.sin(alpha), 0.0, math.cos(alpha)])
    theta = 2.8
    xf = cone.center + 1.2 * np.array([math.sin(alpha) * math.cos(theta),
                                       math.sin(alpha) * math.sin(theta), math.cos(alpha)])
    heading = np.array([0.0, 1.0, 0.0])
    closed = shortest_geodesic(cone, x0, xf, heading)
    assert closed.length == pytest.approx(
        math.sqrt(4.0 + 1.44 - 4.8 * math.cos(theta * math.sin(alpha))), rel=1e-13)
    assert_same_geodesic(geodesic.numerical_shortest_geodesic(cone, x0, xf, heading), closed)


def test_ruling_of_the_hyperboloid_is_the_shortest_path():
    hyperboloid = make_surface('hyperboloid', {'semi_axes': (1.0, 1.0, 1.0)})
    x0, xf = np.array([1.0, 0.0, 0.0]), np.array([1.0, 1.0, 1.0])
    path = shortest_geodesic(hyperboloid, x0, xf, np.array([0.0, 1.0, 0.0]))
    assert path.length == pytest.approx(math.sqrt(2.0), abs=CLOSED_FORM_TOLERANCE)
    np.testing.assert_allclose(path.start_tangent, [0.0, 1.0 / math.sqrt(2.0),
                                                    1.0 / math.sqrt(2.0)],
                               atol=CLOSED_FORM_TOLERANCE)
    np.testing.assert_allclose(path.points, x0 + np.linspace(0.0, 1.0, len(path.points))[:, None]
                               * (xf - x0), atol=1e-9)


def test_hyperboloid_geodesic_of_the_reference_notes():
    """Section 2.4: geodesic 1.172496 m, shorter than the plane section (1.178067 m)."""
    hyperboloid = make_surface('hyperboloid', {'semi_axes': (1.0, 1.0, 1.0)})
    x0 = np.array([1.0, 0.0, 0.0])
    xf = np.array([math.cosh(0.5) * math.cos(1.0), math.cosh(0.5) * math.sin(1.0),
                   math.sinh(0.5)])
    path = shortest_geodesic(hyperboloid, x0, xf, np.array([0.0, 1.0, 0.0]))
    assert path.length == pytest.approx(1.172496, abs=1e-6)
    assert 'shooting' in path.method
    end = roll_along(hyperboloid, path, x0)
    np.testing.assert_allclose(end.position, xf, atol=1e-9)
    np.testing.assert_allclose(end.heading, path.end_tangent, atol=1e-9)


def test_outer_equator_arc_of_the_torus():
    big, small = 2.0, 0.5
    torus = make_surface('torus', {'major_radius': big, 'minor_radius': small})
    angle = 0.5
    x0 = np.array([big + small, 0.0, 0.0])
    xf = (big + small) * np.array([math.cos(angle), math.sin(angle), 0.0])
    path = shortest_geodesic(torus, x0, xf, np.array([0.0, 0.0, 1.0]))
    assert path.length == pytest.approx((big + small) * angle, abs=CLOSED_FORM_TOLERANCE)
    np.testing.assert_allclose(path.points[:, 2], 0.0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize('surface_kind, params, parametrisation', [
    ('torus', {'major_radius': 2.0, 'minor_radius': 0.5}, torus_parametrisation(2.0, 0.5)),
    ('ellipsoid', {'semi_axes': (2.0, 1.5, 1.0)}, ellipsoid_parametrisation(2.0, 1.5, 1.0)),
])
def test_lengths_against_an_independent_polyline_estimate(surface_kind, params,
                                                          parametrisation, rng):
    surface = make_surface(surface_kind, params)
    point, _, _, v_range, _ = parametrisation
    pairs = [((0.0, 0.0), (math.radians(170.0), 0.0))] if surface_kind == 'torus' else []
    while len(pairs) < 3:
        pairs.append(tuple((rng.uniform(-math.pi, math.pi), rng.uniform(*v_range))
                           for _ in range(2)))
    for (u0, v0), (uf, vf) in pairs:
        x0, xf = point(np.array(u0), np.array(v0)), point(np.array(uf), np.array(vf))
        heading = np.cross(surface.normal(x0), rng.normal(size=3))
        path = shortest_geodesic(surface, x0, xf, heading)
        reference = reference_length(parametrisation, x0, xf)
        assert path.length == pytest.approx(reference, rel=REFERENCE_TOLERANCE)
        end = roll_along(surface, path, x0)
        np.testing.assert_allclose(end.position, xf, atol=1e-9)
        np.testing.assert_allclose(end.heading, path.end_tangent, atol=1e-9)


@pytest.mark.slow
def test_long_torus_path_takes_the_shorter_of_several_geodesics():
    """From the outer equator half way round: the equator itself is a longer geodesic."""
    torus = make_surface('torus', {'major_radius': 2.0, 'minor_radius': 0.5})
    x0 = np.array([2.5, 0.0, 0.0])
    xf = torus.project(np.array([-2.5, 0.01, 0.0]))
    path = shortest_geodesic(torus, x0, xf, np.array([0.0, 1.0, 0.0]))
    equator = 2.5 * (math.pi - math.atan2(xf[1], -xf[0]))
    assert path.length < equator - 1.0
    # Several geodesics of nearly equal length join these points; the polyline estimate
    # follows the one nearest its graph path, so it bounds the shortest from above.
    reference = reference_length(torus_parametrisation(2.0, 0.5), x0, xf)
    assert path.length <= reference * (1.0 + REFERENCE_TOLERANCE)
    assert path.length > 0.99 * reference
    np.testing.assert_allclose(path.points[0], x0, atol=1e-15)
    np.testing.assert_allclose(path.points[-1], xf, atol=1e-15)
    steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
    np.testing.assert_allclose(steps, path.length / (len(path.points) - 1), rtol=1e-3)


def test_coincident_points_give_a_zero_length_geodesic_along_the_heading():
    torus = make_surface('torus', {})
    x0 = np.array([2.5, 0.0, 0.0])
    path = geodesic.numerical_shortest_geodesic(torus, x0, x0.copy(), np.array([0.0, 2.0, 0.0]))
    assert path.length == 0.0
    np.testing.assert_allclose(path.start_tangent, [0.0, 1.0, 0.0])


def test_no_geodesic_between_components_is_an_error_not_a_path():
    two_spheres = make_surface('implicit', {
        'phi': '(x**2 + y**2 + z**2 - 1)*((x - 2.5)**2 + y**2 + z**2 - 1)'})
    x0, xf = np.array([1.0, 0.0, 0.0]), np.array([1.5, 0.0, 0.0])
    with pytest.raises(PlanningError, match='no geodesic found'):
        shortest_geodesic(two_spheres, x0, xf, np.array([0.0, 1.0, 0.0]))


def test_degenerate_start_is_an_error():
    cone = make_surface('implicit', {'phi': 'x**2 + y**2 - z**2'})
    with pytest.raises(PlanningError, match='gradient'):
        geodesic.numerical_shortest_geodesic(cone, np.zeros(3), np.array([1.0, 0.0, 1.0]),
                                             np.array([1.0, 0.0, 0.0]))


def test_rays_leaving_the_domain_of_phi_are_dropped_not_raised():
    # A shot that meets non-finite numbers is dropped: its internal exception (_ShotFailed)
    # once escaped from `simulate`. Here half of the fan leaves the domain of sqrt(x) (NaN from
    # there).
    surface = make_surface('implicit', {'phi': 'sqrt(x) - 1 + y**2'})
    x0 = surface.project(np.array([0.25, 0.8, 0.0]))
    xf = surface.project(np.array([0.25, -0.8, 0.3]))
    with np.errstate(invalid='ignore'):
        path = geodesic.numerical_shortest_geodesic(surface, x0, xf, np.array([0.0, 1.0, 1.0]))
    end = roll_along(surface, path, x0)
    np.testing.assert_allclose(end.position, xf, atol=1e-9)


def test_steep_surface_without_a_geodesic_is_one_line_planning_error():
    surface = make_surface('implicit', {'phi': 'exp(exp(x**2)) - 20 + y'})
    x0 = surface.project(np.array([1.0, 0.0, 0.0]))
    xf = surface.project(np.array([-1.0, 0.0, 0.5]))
    with np.errstate(all='ignore'), pytest.raises(PlanningError) as caught:
        geodesic.numerical_shortest_geodesic(surface, x0, xf, np.array([0.0, 1.0, 1.0]))
    assert '\n' not in str(caught.value)


@pytest.mark.slow
def test_thin_torus_finds_the_geodesic_past_the_inner_equator():
    """Half way round a thin torus the shortest geodesic grazes the inner equator."""
    torus = make_surface('torus', {'major_radius': 2.0, 'minor_radius': 0.2})
    x0 = np.array([2.2, 0.0, 0.0])
    xf = torus.project(np.array([-2.2, 0.05, 0.0]))
    path = shortest_geodesic(torus, x0, xf, np.array([0.0, 1.0, 0.0]))
    # 60 segments keep the reference cheap; it then lies about 7e-7 above the true length.
    reference = reference_length(torus_parametrisation(2.0, 0.2), x0, xf, segments=60)
    assert path.length <= reference
    assert path.length == pytest.approx(reference, rel=2e-6)
    end = roll_along(torus, path, x0)
    np.testing.assert_allclose(end.position, xf, atol=1e-9)


def dense_fan_geodesics(surface, x0, xf, heading, max_length, rays=240, wanted=3):
    """
    Return the lengths of the ``wanted`` shortest geodesics to xf that a dense fan finds.

    The second method: scipy's solve_ivp (DOP853, no projection) integrates all rays as one
    system. A ray's close approach to xf, nearer than the neighbouring rays are to it there,
    seeds a cluster (neighbouring rays, similar lengths); the clusters, shortest first, seed
    least_squares on (direction, length) with single solve_ivp shots at rtol 1e-12, until
    ``wanted`` distinct geodesics up to ``max_length`` have converged; shortest first.
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import least_squares

    n = surface.normal(x0)
    e1 = heading - (heading @ n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)

    def rhs(_, flat):
        y = flat.reshape(-1, 6)
        x, v = y[:, :3], y[:, 3:]
        g = surface.gradient(x)
        bend = surface.hessian_quadratic(x, v) / np.einsum('ki,ki->k', g, g)
        return np.concatenate((v, -bend[:, None] * g), axis=1).ravel()

    def start(theta):
        theta = np.atleast_1d(theta)
        tangent = np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2
        return np.concatenate((np.tile(x0, (len(theta), 1)), tangent), axis=1).ravel()

    theta = np.linspace(0.0, 2.0 * math.pi, rays, endpoint=False)
    samples = np.linspace(0.0, max_length, 2001)
    fan = solve_ivp(rhs, (0.0, max_length), start(theta), method='DOP853', rtol=1e-8,
                    atol=1e-10, t_eval=samples)
    points = fan.y.reshape(rays, 6, -1)[:, :3]
    distance = np.linalg.norm(points - xf[None, :, None], axis=1)
    gap = np.linalg.norm(points - np.roll(points, -1, axis=0), axis=1)
    near = np.maximum(gap, np.roll(gap, 1, axis=0))
    spacing = 2.0 * math.pi / rays
    seeds = []
    for ray in range(rays):
        d = distance[ray]
        minima = np.nonzero((d[1:-1] <= d[:-2]) & (d[1:-1] < d[2:]))[0] + 1
        seeds += [(samples[i], theta[ray], d[i]) for i in minima if d[i] < near[ray, i]]
    clusters = []
    for length, angle, miss in sorted(seeds):
        for cluster in clusters:
            other_length, other_angle, other_miss = cluster[0]
            if (abs(length - other_length) < 0.05 * length
                    and abs(math.remainder(angle - other_angle, 2.0 * math.pi)) < 6 * spacing):
                if miss < other_miss:
                    cluster[0] = (length, angle, miss)
                break
        else:
            clusters.append([(length, angle, miss)])

    def residual(z):
        shot = solve_ivp(rhs, (0.0, z[1]), start(z[0]), method='DOP853', rtol=1e-12, atol=1e-13)
        return shot.y[:3, -1] - xf

    lengths = []
    for (length, angle, _), in sorted(clusters):
        result = least_squares(residual, [angle, length], method='lm', xtol=1e-14, ftol=1e-14)
        if np.linalg.norm(result.fun) < 1e-9 and not any(
                abs(result.x[1] - other) < 1e-7 for other in lengths):
            lengths.append(float(result.x[1]))
            if len(lengths) == wanted:
                break
    return sorted(lengths)


@pytest.mark.parametrize('kind, params, start, goal', [
    ('torus', {'major_radius': 2.0, 'minor_radius': 0.5}, (2.5, 0.0, 0.0), (-2.4, 0.3, 0.2)),
    ('ellipsoid', {'semi_axes': (1.0, 0.95, 0.9)}, (1.0, 0.0, 0.1), (-1.0, 0.1, -0.05)),
])
def test_the_shortest_of_competing_geodesics_against_a_dense_fan(kind, params, start, goal):
    """Nearly antipodal goals: several geodesics; the solver returns the dense fan's shortest."""
    surface = make_surface(kind, params)
    x0, xf = surface.project(np.array(start)), surface.project(np.array(goal))
    heading = np.cross(surface.normal(x0), [0.0, 0.0, 1.0])
    path = shortest_geodesic(surface, x0, xf, heading)
    lengths = dense_fan_geodesics(surface, x0, xf, heading, 1.3 * path.length)
    assert len(lengths) >= 2 and lengths[1] - lengths[0] > 1e-6, lengths
    assert path.length == pytest.approx(lengths[0], abs=1e-8)
