"""
Surfaces: the registry's error paths and phi, n, N, projection, geodesics against references.

References are computed here: finite differences of phi, the radial and orthogonal projections
in closed form, great-circle arcs from scipy rotations.
"""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.geodesics import shortest_geodesic
from rolling_disk_ros.core.surfaces import make_surface, Surface, surface_kinds, surface_parameters
from scipy.spatial.transform import Rotation

#: Step of the central differences [m].
FD_STEP = 1e-5
#: Central differences of smooth functions at FD_STEP agree to about this (relative).
FD_TOLERANCE = 1e-8
#: Closed forms computed two ways agree to this.
EXACT = 1e-13


def random_sphere(rng):
    return make_surface('sphere', {'radius': rng.uniform(0.3, 5.0),
                                   'center': rng.uniform(-5.0, 5.0, 3)})


def random_plane(rng):
    return make_surface('plane', {'point': rng.uniform(-5.0, 5.0, 3),
                                  'normal': rng.uniform(-3.0, 3.0, 3)})


def random_surfaces(seed, count=10):
    rng = np.random.default_rng(seed)
    return [random_sphere(rng) if i % 2 else random_plane(rng) for i in range(count)]


def point_on_sphere(rng, sphere):
    u = rng.normal(size=3)
    return sphere.center + sphere.radius * u / np.linalg.norm(u)


def central_difference(function, x, step=FD_STEP):
    """Jacobian d function / dx, shape (m, 3) (or (3,) for a scalar function)."""
    columns = []
    for i in range(3):
        e = np.zeros(3)
        e[i] = step
        columns.append((np.asarray(function(x + e)) - np.asarray(function(x - e))) / (2 * step))
    return np.stack(columns, axis=-1)


# ---------------------------------------------------------------------------------------------
# Registry and parameter errors


def test_registry_lists_plane_and_sphere_with_their_parameters():
    assert {'plane', 'sphere'} <= set(surface_kinds())
    assert [p.name for p in surface_parameters('plane')] == ['point', 'normal', 'side']
    assert [p.name for p in surface_parameters('sphere')] == ['radius', 'center', 'side']
    by_name = {p.name: p for p in surface_parameters('sphere')}
    assert by_name['radius'].positive and not by_name['radius'].is_vector
    assert by_name['center'].is_vector


def test_defaults_are_the_unit_sphere_and_the_xy_plane():
    sphere = make_surface('sphere')
    assert sphere.radius == 1.0 and np.array_equal(sphere.center, np.zeros(3))
    plane = make_surface('plane', {})
    assert np.array_equal(plane.normal(np.ones(3)), [0.0, 0.0, 1.0])
    assert float(plane.phi(np.array([3.0, -2.0, 0.5]))) == 0.5


@pytest.mark.parametrize('kind, params, names', [
    ('klein_bottle', {}, ['surface', 'klein_bottle', 'plane', 'sphere']),
    ('', {}, ['surface', "''"]),
    ('sphere', {'radiuss': 2.0}, ['radiuss', 'radius', 'center']),
    ('plane', {'radius': 2.0}, ['radius', 'point', 'normal']),
    ('sphere', {'radius': 0.0}, ['radius', '0.0', '[1e-06, 1e+06] m']),
    ('sphere', {'radius': -2.5}, ['radius', '-2.5', '[1e-06, 1e+06] m']),
    ('sphere', {'radius': float('nan')}, ['radius', 'nan', 'finite']),
    ('sphere', {'radius': float('inf')}, ['radius', 'inf', 'finite']),
    ('sphere', {'radius': 'big'}, ['radius', 'big', 'number']),
    ('sphere', {'radius': [1.0, 2.0, 3.0]}, ['radius', '[1.0, 2.0, 3.0]', 'number']),
    ('plane', {'normal': (0.0, 0.0, 0.0)}, ['normal', '0.0', 'non-zero']),
    ('plane', {'normal': (1.0, 2.0)}, ['normal', '1.0, 2.0', 'three']),
    ('plane', {'point': (1.0, 2.0, 3.0, 4.0)}, ['point', '1.0, 2.0, 3.0, 4.0', 'three']),
    ('sphere', {'center': 5.0}, ['center', '5.0', 'three']),
    ('sphere', {'center': (0.0, float('nan'), 0.0)}, ['center', 'nan', 'finite']),
    ('sphere', {'center': ('a', 'b', 'c')}, ['center', "'a'", 'three']),
])
def test_make_surface_errors_name_the_parameter_and_value(kind, params, names):
    with pytest.raises(InvalidParameterError) as info:
        make_surface(kind, params)
    message = str(info.value)
    assert isinstance(info.value, ValueError)
    assert '\n' not in message
    for name in names:
        assert name in message, message


def test_surface_parameters_of_unknown_kind_raises():
    with pytest.raises(InvalidParameterError, match='klein_bottle'):
        surface_parameters('klein_bottle')


def test_vector_parameters_accept_any_sequence_and_integers():
    a = make_surface('sphere', {'radius': 3, 'center': [1, 2, 3]})
    b = make_surface('sphere', {'radius': 3.0, 'center': np.array([1.0, 2.0, 3.0])})
    assert a.describe() == b.describe() == {'kind': 'sphere', 'radius': 3.0,
                                            'center': [1.0, 2.0, 3.0]}


# ---------------------------------------------------------------------------------------------
# phi, grad phi, Hessian, n, N


@pytest.mark.parametrize('surface', random_surfaces(11))
def test_derivatives_match_finite_differences(surface):
    rng = np.random.default_rng(12)
    for _ in range(5):
        # Points near M (where n and N must be right) and some way off it.
        x = surface.project(rng.uniform(-4.0, 4.0, 3) + 0.5) + rng.normal(scale=0.3, size=3)
        scale = 1.0 + float(np.abs(x).max())
        grad = surface.gradient(x)
        np.testing.assert_allclose(grad, central_difference(surface.phi, x),
                                   atol=FD_TOLERANCE * scale ** 2)
        np.testing.assert_allclose(surface.hessian(x), central_difference(surface.gradient, x),
                                   atol=FD_TOLERANCE * scale)
        n = surface.normal(x)
        np.testing.assert_allclose(n, grad / np.linalg.norm(grad), atol=EXACT)
        # N = dn/dx, the Jacobian of the normal field.
        dn = central_difference(surface.normal, x)
        np.testing.assert_allclose(surface.shape_operator(x), dn, atol=FD_TOLERANCE)
        n2, shape2 = surface.normal_and_shape_operator(x)
        np.testing.assert_allclose(n2, n, atol=EXACT)
        np.testing.assert_allclose(shape2, dn, atol=FD_TOLERANCE)


def test_sphere_curvatures_are_one_over_radius():
    rng = np.random.default_rng(13)
    sphere = random_sphere(rng)
    x = point_on_sphere(rng, sphere)
    n = (x - sphere.center) / sphere.radius
    t = np.cross(n, rng.normal(size=3))
    t /= np.linalg.norm(t)
    assert sphere.normal_curvature(x, t) == pytest.approx(1.0 / sphere.radius, rel=1e-14)
    np.testing.assert_allclose(sphere.shape_operator(x),
                               (np.eye(3) - np.outer(n, n)) / sphere.radius, atol=EXACT)


def test_vectorised_phi_normal_and_distance():
    rng = np.random.default_rng(14)
    for surface in random_surfaces(15, 4):
        x = rng.uniform(-3.0, 3.0, (7, 3))
        assert surface.phi(x).shape == (7,)
        assert surface.distance(x).shape == (7,)
        assert surface.normal(x).shape == (7, 3)
        for k in range(7):
            assert surface.phi(x)[k] == pytest.approx(float(surface.phi(x[k])), abs=EXACT)
            np.testing.assert_allclose(surface.normal(x)[k], surface.normal(x[k]), atol=EXACT)


# ---------------------------------------------------------------------------------------------
# Projection and distance


def test_sphere_projection_and_distance_are_radial():
    rng = np.random.default_rng(16)
    for _ in range(20):
        sphere = random_sphere(rng)
        p = sphere.center + rng.normal(scale=3.0, size=3)
        d = p - sphere.center
        expected = sphere.center + sphere.radius * d / np.linalg.norm(d)
        np.testing.assert_allclose(sphere.project(p), expected, atol=EXACT * 10)
        assert float(sphere.distance(p)) == pytest.approx(
            abs(np.linalg.norm(d) - sphere.radius), abs=EXACT * 10)
        # The generic Newton projection of the base class finds the same point.
        np.testing.assert_allclose(Surface.project(sphere, p), expected, atol=1e-12)


def test_plane_projection_is_orthogonal():
    rng = np.random.default_rng(17)
    for _ in range(20):
        plane = random_plane(rng)
        normal = np.asarray(plane.describe()['normal'])
        point = np.asarray(plane.describe()['point'])
        p = rng.uniform(-6.0, 6.0, 3)
        q = plane.project(p)
        assert abs(float((q - point) @ normal)) < EXACT * 10
        # p - q is along the normal, so q is the closest point.
        assert np.linalg.norm(np.cross(p - q, normal)) < EXACT * 10
        assert float(plane.distance(p)) == pytest.approx(np.linalg.norm(p - q), abs=EXACT * 10)
        np.testing.assert_allclose(Surface.project(plane, p), q, atol=EXACT * 10)


def test_projecting_the_centre_of_a_sphere_fails():
    sphere = make_surface('sphere', {'radius': 2.0, 'center': (1.0, 2.0, 3.0)})
    with pytest.raises(PlanningError):
        sphere.project(np.array([1.0, 2.0, 3.0]))


# ---------------------------------------------------------------------------------------------
# Geodesics


def test_sphere_geodesic_flow_is_a_rotation_about_the_axle():
    rng = np.random.default_rng(18)
    for _ in range(20):
        sphere = random_sphere(rng)
        x = point_on_sphere(rng, sphere)
        n = (x - sphere.center) / sphere.radius
        gamma = np.cross(n, rng.normal(size=3))
        gamma /= np.linalg.norm(gamma)
        s = rng.uniform(-10.0, 10.0)
        rotation = Rotation.from_rotvec(np.cross(n, gamma) * s / sphere.radius)
        x1, gamma1 = sphere.geodesic_flow(x, gamma, s)
        np.testing.assert_allclose(x1, sphere.center + rotation.apply(x - sphere.center),
                                   atol=1e-12)
        np.testing.assert_allclose(gamma1, rotation.apply(gamma), atol=1e-12)


def test_sphere_shortest_geodesic_against_chord_geometry():
    rng = np.random.default_rng(19)
    for _ in range(30):
        sphere = random_sphere(rng)
        x0, xf = point_on_sphere(rng, sphere), point_on_sphere(rng, sphere)
        n0 = (x0 - sphere.center) / sphere.radius
        nf = (xf - sphere.center) / sphere.radius
        heading = np.cross(n0, rng.normal(size=3))
        path = shortest_geodesic(sphere, x0, xf, heading)
        central = math.acos(float(np.clip(n0 @ nf, -1.0, 1.0)))
        assert path.length == pytest.approx(sphere.radius * central, rel=1e-10)
        # The great circle leaves x0 toward xf: the chord's tangential part.
        chord = xf - x0
        t0 = chord - (chord @ n0) * n0
        np.testing.assert_allclose(path.start_tangent, t0 / np.linalg.norm(t0), atol=1e-10)
        tf = (x0 - xf) - ((x0 - xf) @ nf) * nf
        np.testing.assert_allclose(path.end_tangent, -tf / np.linalg.norm(tf), atol=1e-10)
        np.testing.assert_allclose(path.points[0], x0, atol=1e-12)
        np.testing.assert_allclose(path.points[-1], xf, atol=1e-12)
        np.testing.assert_allclose(sphere.distance(path.points), 0.0, atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(path.tangents, axis=1), 1.0, atol=1e-12)
        steps = np.linalg.norm(np.diff(path.points, axis=0), axis=1)
        np.testing.assert_allclose(steps, 2 * sphere.radius * math.sin(central / 128),
                                   rtol=1e-9, atol=1e-13)
        # Arriving tangents are the direction of travel along the polyline.
        middle = (path.points[2:] - path.points[:-2])
        middle /= np.linalg.norm(middle, axis=1)[:, None]
        np.testing.assert_allclose(path.tangents[1:-1], middle, atol=1e-3)


def test_sphere_shortest_geodesic_antipodal_follows_the_heading():
    sphere = make_surface('sphere', {'radius': 1.5, 'center': (1.0, -2.0, 0.5)})
    x0 = sphere.center + np.array([0.0, 0.0, 1.5])
    xf = sphere.center - np.array([0.0, 0.0, 1.5])
    heading = np.array([1.0, 1.0, 0.3])  # not tangent, not unit
    path = shortest_geodesic(sphere, x0, xf, heading)
    assert path.length == pytest.approx(1.5 * math.pi, rel=1e-14)
    np.testing.assert_allclose(path.start_tangent, [2 ** -0.5, 2 ** -0.5, 0.0], atol=EXACT)
    np.testing.assert_allclose(path.end_tangent, [-2 ** -0.5, -2 ** -0.5, 0.0], atol=1e-12)
    np.testing.assert_allclose(path.points[len(path.points) // 2],
                               sphere.center + 1.5 * np.array([2 ** -0.5, 2 ** -0.5, 0.0]),
                               atol=1e-12)


def test_plane_shortest_geodesic_is_the_segment():
    plane = make_surface('plane', {'normal': (0.0, 0.0, 2.0)})
    x0, xf = np.array([1.0, 1.0, 0.0]), np.array([4.0, 5.0, 0.0])
    path = shortest_geodesic(plane, x0, xf, np.array([0.0, 1.0, 0.0]))
    assert path.length == pytest.approx(5.0, rel=1e-15)
    np.testing.assert_allclose(path.start_tangent, [0.6, 0.8, 0.0], atol=EXACT)
    np.testing.assert_allclose(path.end_tangent, [0.6, 0.8, 0.0], atol=EXACT)
    np.testing.assert_allclose(path.points[[0, -1]], [x0, xf], atol=EXACT)
    same = shortest_geodesic(plane, x0, x0, np.array([0.0, 2.0, 0.0]))
    assert same.length == 0.0
    np.testing.assert_allclose(same.start_tangent, [0.0, 1.0, 0.0], atol=EXACT)
