"""
Controllability: rank 5 at equilibria, and the analytic brackets against numerical ones.

The numerical Lie brackets [X, Y] = DY X - DX Y use central-difference directional derivatives
of the vector fields of (4)-(7), nested up to three levels for [g2, [f, [g1, f]]].

The drift f, g1 = e_{w_r} and g2 = e_{w_s} are tangent to the invariant set
Q = {phi = 0, |gamma| = 1, gamma . n = 0} (times R^2), so on Q their brackets depend only on
their values on Q, not on how the fields are extended off it. The brackets must therefore agree
in full (not only modulo the normals of Q) even with a field extended differently off Q; the
test uses both the core's vector field and one of its own that differs off Q, and also checks
that every bracket is tangent to Q.
"""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.model.controllability import controllability_rank, equilibrium_brackets
from rolling_disk_ros.core.model.dynamics import vector_field
from rolling_disk_ros.core.surfaces import make_surface, Surface

#: Step of the directional central differences, per nesting level.
STEP = 1e-3
#: Nested central differences at STEP agree with the exact brackets to about this.
BRACKET_TOLERANCE = 1e-6


class Ellipsoid(Surface):
    """
    Ellipsoid x^T A x = 1 with A = diag(1/a^2): a non-umbilic surface of a user's own kind.

    On the plane and the sphere N is a multiple of I - n n^T, which makes the heading part of
    [g2, [f, [g1, f]]] vanish; an ellipsoid exercises the general formula.
    """

    kind = 'test_ellipsoid'

    def __init__(self, semi_axes):
        self.a = np.diag(1.0 / np.asarray(semi_axes, dtype=float) ** 2)

    def phi(self, x):
        return np.einsum('...i,ij,...j->...', x, self.a, x) - 1.0

    def gradient(self, x):
        return 2.0 * np.asarray(x) @ self.a

    def hessian(self, x):
        return 2.0 * self.a

    def describe(self):
        return {'kind': self.kind}


def random_surface(rng, kind):
    if kind == 'ellipsoid':
        return Ellipsoid(rng.uniform(0.5, 3.0, 3))
    if kind == 'sphere':
        return make_surface('sphere', {'radius': rng.uniform(0.5, 4.0),
                                       'center': rng.uniform(-3.0, 3.0, 3)})
    return make_surface('plane', {'point': rng.uniform(-3.0, 3.0, 3),
                                  'normal': rng.uniform(-2.0, 2.0, 3)})


def random_equilibrium(rng, surface):
    x = surface.project(rng.uniform(-3.0, 3.0, 3) + np.array([0.1, 0.2, 0.3]))
    n = surface.normal(x)
    gamma = np.cross(n, rng.normal(size=3))
    return x, gamma / np.linalg.norm(gamma)


def drift_from(normal_and_shape, radius):
    """
    Return the drift field of (4)-(7) on z = (x, gamma, w_r, w_s), shape (8,).

    ``normal_and_shape(x)`` gives the unit normal n (3,) and the shape operator N (3, 3) at x;
    off Q the heading enters normalised: kappa = gamma^T N gamma / |gamma|^2.
    """
    def field(z):
        x, gamma, w_r, w_s = z[:3], z[3:6], z[6], z[7]
        n, shape = normal_and_shape(x)
        kappa = gamma @ shape @ gamma / (gamma @ gamma)
        v = radius * w_r
        return np.concatenate((v * gamma, w_s * np.cross(n, gamma) - v * kappa * n, [0.0, 0.0]))
    return field


def own_drift(surface, radius):
    """
    Drift of (4)-(7) with n and N written out here, extended off Q differently.

    Off Q the heading enters normalised (kappa = gamma^T N gamma / |gamma|^2), and the sphere's
    normal is (x - c) / |x - c| without going through phi; on Q this is the same field.
    """
    if surface.kind == 'test_ellipsoid':
        def normal_and_shape(x):
            grad = 2.0 * surface.a @ x
            norm = np.linalg.norm(grad)
            n = grad / norm
            return n, (np.eye(3) - np.outer(n, n)) @ (2.0 * surface.a) / norm
    elif surface.kind == 'sphere':
        def normal_and_shape(x):
            d = x - surface.center
            rho = np.linalg.norm(d)
            n = d / rho
            return n, (np.eye(3) - np.outer(n, n)) / rho
    else:
        unit = np.asarray(surface.describe()['normal'])

        def normal_and_shape(x):
            return unit, np.zeros((3, 3))

    return drift_from(normal_and_shape, radius)


def constant(index):
    e = np.zeros(8)
    e[index] = 1.0
    return lambda z: e


def bracket(fx, fy, step=STEP):
    """[X, Y](z) = DY(z) X(z) - DX(z) Y(z) by central differences along X(z) and Y(z)."""
    def field(z):
        x, y = fx(z), fy(z)
        dy_x = (fy(z + step * x) - fy(z - step * x)) / (2 * step)
        dx_y = (fx(z + step * y) - fx(z - step * y)) / (2 * step)
        return dy_x - dx_y
    return field


def numerical_brackets(drift, z):
    g1, g2 = constant(6), constant(7)
    g1f = bracket(g1, drift)
    return np.array([g1(z), g2(z), g1f(z), bracket(g2, drift)(z),
                     bracket(g2, bracket(drift, g1f))(z)])


def constraint_gradients(surface, z):
    """Rows: gradients in R^8 of phi, |gamma|^2 and gamma . n(x) (the normals of Q)."""
    x, gamma = z[:3], z[3:6]
    n, shape = surface.normal_and_shape_operator(x)
    rows = np.zeros((3, 8))
    rows[0, :3] = surface.gradient(x)
    rows[1, 3:6] = 2 * gamma
    rows[2, :3] = shape.T @ gamma
    rows[2, 3:6] = n
    return rows


CASES = [(kind, seed) for kind in ('plane', 'sphere', 'ellipsoid') for seed in range(6)]


@pytest.mark.parametrize('kind, seed', CASES)
def test_rank_is_five_at_random_equilibria(kind, seed):
    rng = np.random.default_rng(100 + seed)
    surface = random_surface(rng, kind)
    radius = rng.uniform(0.05, 1.0)
    for _ in range(5):
        x, gamma = random_equilibrium(rng, surface)
        assert controllability_rank(surface, radius, x, gamma) == 5
        fields = equilibrium_brackets(surface, radius, x, gamma)
        assert fields.shape == (5, 8)
        # Not only rank 5 by the tolerance: well conditioned (the smallest singular value is
        # of the order of the disk radius or more).
        singular = np.linalg.svd(fields, compute_uv=False)
        assert singular[-1] > 0.1 * min(radius, 1.0)


@pytest.mark.parametrize('kind, seed', CASES)
def test_analytic_brackets_match_numerical_lie_brackets(kind, seed):
    rng = np.random.default_rng(200 + seed)
    surface = random_surface(rng, kind)
    radius = rng.uniform(0.1, 1.0)
    x, gamma = random_equilibrium(rng, surface)
    z = np.concatenate((x, gamma, [0.0, 0.0]))
    analytic = equilibrium_brackets(surface, radius, x, gamma)
    core_drift = lambda w: vector_field(surface, radius, w, 0.0, 0.0)  # noqa: E731
    for drift in (core_drift, own_drift(surface, radius)):
        numerical = numerical_brackets(drift, z)
        np.testing.assert_allclose(analytic, numerical, rtol=0.0, atol=BRACKET_TOLERANCE)
    if kind == 'ellipsoid':
        # The general term is really exercised: the heading part of the last bracket is not 0.
        assert np.linalg.norm(analytic[4, 3:6]) > 100 * BRACKET_TOLERANCE
    # Every bracket is tangent to the invariant set Q.
    np.testing.assert_allclose(constraint_gradients(surface, z) @ analytic.T, 0.0, atol=1e-12)


def test_plane_brackets_are_the_papers_section_iv_fields():
    rng = np.random.default_rng(300)
    plane = make_surface('plane', {'point': (1.0, -2.0, 0.0)})
    e3 = np.array([0.0, 0.0, 1.0])
    for _ in range(5):
        radius = rng.uniform(0.1, 1.0)
        x = np.append(rng.uniform(-5.0, 5.0, 2), 0.0)
        angle = rng.uniform(-math.pi, math.pi)
        gamma = np.array([math.cos(angle), math.sin(angle), 0.0])
        fields = equilibrium_brackets(plane, radius, x, gamma)
        zero = np.zeros(3)
        expected = [np.concatenate((radius * gamma, zero, [0, 0])),
                    np.concatenate((zero, np.cross(e3, gamma), [0, 0])),
                    np.concatenate((radius * np.cross(e3, gamma), zero, [0, 0]))]
        np.testing.assert_allclose(fields[2:], expected, atol=1e-15)


def test_sphere_brackets_are_the_papers_section_v_fields():
    # Sphere |x| = R: [g1, f] = (r gamma, -r x / R^2), [g2, f] = (0, S(x / R) gamma),
    # [g2, [f, [g1, f]]] = (r S(x / R) gamma, 0).
    rng = np.random.default_rng(301)
    for _ in range(5):
        big_r, radius = rng.uniform(0.5, 5.0), rng.uniform(0.05, 0.5)
        sphere = make_surface('sphere', {'radius': big_r})
        x, gamma = random_equilibrium(rng, sphere)
        turn = np.cross(x / big_r, gamma)
        expected = [np.concatenate((radius * gamma, -radius * x / big_r ** 2, [0, 0])),
                    np.concatenate((np.zeros(3), turn, [0, 0])),
                    np.concatenate((radius * turn, np.zeros(3), [0, 0]))]
        np.testing.assert_allclose(equilibrium_brackets(sphere, radius, x, gamma)[2:], expected,
                                   atol=1e-14)


# Off the plane and the sphere (torus, cone, hyperboloid, implicit: CURVED below): the rank of
# the analytic brackets is 5 by
# construction (g1, g2, r gamma, S(n) gamma and r S(n) gamma are independent on any surface),
# so the brackets themselves are checked against numerical Lie brackets of (4)-(7), with n and
# N written out here in a second way for each surface, and the numerical brackets must span the
# whole 5-dimensional tangent space of the invariant set.
TORUS = {'major_radius': 2.0, 'minor_radius': 0.6, 'center': (0.1, 0.2, -0.3)}
CONE = {'half_angle': 0.6, 'center': (0.1, 0.0, -0.4)}
HYPERBOLOID = {'semi_axes': (1.0, 1.4, 0.8), 'center': (0.0, 0.5, 0.0)}
#: An implicit surface with a non-quadric term; its derivatives are written out below.
IMPLICIT = 'x**2 + y**2/4 + z**2 + 0.3*sin(x*y) - 1'
#: Nested differences on these more curved surfaces agree with the exact brackets to this.
CURVED_BRACKET_TOLERANCE = 1e-5


def torus_normal_and_shape(x):
    """Return n and N of the torus from geometry: n = w / |w|, w = d - R u."""
    c, big_r = np.asarray(TORUS['center']), TORUS['major_radius']
    d = x - c
    rho = np.hypot(d[0], d[1])
    u = np.array([d[0], d[1], 0.0]) / rho
    du = (np.diag([1.0, 1.0, 0.0]) - np.outer(u, u)) / rho
    w = d - big_r * u
    n = w / np.linalg.norm(w)
    return n, (np.eye(3) - np.outer(n, n)) @ (np.eye(3) - big_r * du) / np.linalg.norm(w)


def quadric_normal_and_shape(weights, center):
    """Return n and N of phi = d^T W d - k: grad phi = 2 W d, Hessian 2 W."""
    w = np.diag(weights)

    def normal_and_shape(x):
        grad = 2.0 * w @ (x - np.asarray(center))
        norm = np.linalg.norm(grad)
        n = grad / norm
        return n, (np.eye(3) - np.outer(n, n)) @ (2.0 * w) / norm
    return normal_and_shape


def implicit_normal_and_shape(x):
    """Return n and N of IMPLICIT, its derivatives written by hand."""
    a, b, c = x
    s, k = math.sin(a * b), math.cos(a * b)
    grad = np.array([2 * a + 0.3 * b * k, b / 2 + 0.3 * a * k, 2 * c])
    hessian = np.array([[2 - 0.3 * b * b * s, 0.3 * k - 0.3 * a * b * s, 0.0],
                        [0.3 * k - 0.3 * a * b * s, 0.5 - 0.3 * a * a * s, 0.0],
                        [0.0, 0.0, 2.0]])
    norm = np.linalg.norm(grad)
    n = grad / norm
    return n, (np.eye(3) - np.outer(n, n)) @ hessian / norm


CURVED = {
    'torus': (TORUS, torus_normal_and_shape),
    'cone': (CONE, quadric_normal_and_shape(
        (1.0, 1.0, -math.tan(CONE['half_angle']) ** 2), CONE['center'])),
    'hyperboloid': (HYPERBOLOID, quadric_normal_and_shape(
        np.array([1.0, 1.0, -1.0]) / np.array(HYPERBOLOID['semi_axes']) ** 2,
        HYPERBOLOID['center'])),
    'implicit': ({'phi': IMPLICIT}, implicit_normal_and_shape),
}


def curved_equilibrium(rng, surface):
    while True:
        guess = rng.normal(size=3) * 1.5 + np.asarray(surface.describe().get('center', [0] * 3))
        if surface.kind == 'cone':
            guess[2] = abs(guess[2]) + 0.5
        try:
            x = surface.project(guess)
        except ValueError:
            continue
        n = surface.normal(x)
        gamma = np.cross(n, rng.normal(size=3))
        return x, gamma / np.linalg.norm(gamma)


@pytest.mark.parametrize('kind', sorted(CURVED))
@pytest.mark.parametrize('seed', range(4))
def test_brackets_off_the_plane_and_sphere_match_numerical_lie_brackets(kind, seed):
    params, normal_and_shape = CURVED[kind]
    surface = make_surface(kind, params)
    rng = np.random.default_rng(400 + seed)
    radius = rng.uniform(0.1, 0.5)
    x, gamma = curved_equilibrium(rng, surface)
    z = np.concatenate((x, gamma, [0.0, 0.0]))
    # The second way of writing n and N agrees with the surface's own at this point.
    n, shape = surface.normal_and_shape_operator(x)
    n_own, shape_own = normal_and_shape(x)
    np.testing.assert_allclose(n_own, n, atol=1e-12)
    np.testing.assert_allclose(shape_own, shape, atol=1e-12)
    analytic = equilibrium_brackets(surface, radius, x, gamma)
    core_drift = lambda w: vector_field(surface, radius, w, 0.0, 0.0)  # noqa: E731
    for drift in (core_drift, drift_from(normal_and_shape, radius)):
        numerical = numerical_brackets(drift, z)
        np.testing.assert_allclose(analytic, numerical, rtol=0.0,
                                   atol=CURVED_BRACKET_TOLERANCE)
        # The numerical brackets span the whole tangent space of Q x R^2 (dimension 8 - 3):
        # they are tangent to Q and of rank 5, with a margin far above the difference error.
        np.testing.assert_allclose(constraint_gradients(surface, z) @ numerical.T, 0.0,
                                   atol=CURVED_BRACKET_TOLERANCE)
        singular = np.linalg.svd(numerical, compute_uv=False)
        assert singular[4] > 1e3 * CURVED_BRACKET_TOLERANCE
    # The general curvature terms are exercised: the heading part of [g2, [f, [g1, f]]] is not
    # the plane's or the sphere's zero, and [g1, f] has a normal-curvature part.
    assert np.linalg.norm(analytic[4, 3:6]) > 100 * CURVED_BRACKET_TOLERANCE
    assert abs(float(gamma @ shape @ gamma)) > 0.0
