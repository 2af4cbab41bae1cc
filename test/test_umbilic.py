"""
Rolling and steering at once on the plane and the sphere (core/model/umbilic.py).

References independent of the code under test: (4)-(7) written out again here and integrated
by scipy's solve_ivp (DOP853 at its tightest tolerance); the circle of radius v / w_s on the
plane and the small circle cot rho = R w_s / v on the sphere at constant rates; the exactness
whatever the step (one long segment against many short ones).
"""

import math

import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import IntegrationError
from rolling_disk_ros.core.model.dynamics import DiskState, invariant_residuals, project_state
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.model.umbilic import umbilic_segment
from rolling_disk_ros.core.surfaces import make_surface
from scipy.integrate import solve_ivp

#: solve_ivp's tolerances for the reference (its floor: rtol 2.3e-14).
REFERENCE_TOLERANCE = 1e-13
#: The exact flow and the reference agree to this [m] over a segment (measured 3e-13).
AGREEMENT = 3e-12
#: Round-off of the closed forms over one segment [m].
EXACT = 1e-13
#: The invariant set holds to this (distance in m).
INVARIANT_TOLERANCE = 1e-14

SURFACES = {
    'tilted plane': ('plane', {'point': (1.0, 2.0, 0.5), 'normal': (0.3, -0.2, 1.0)}),
    'sphere': ('sphere', {'radius': 2.0, 'center': (0.5, -1.0, 0.2)}),
    'inside of a sphere': ('sphere', {'radius': 1.5, 'side': 'inside'}),
}


def reference(surface, radius, state, u1, u2, duration):
    """(x, gamma) at ``duration`` by solve_ivp on (4)-(5), written out with n and N."""
    def rhs(t, z):
        x, gamma = z[:3], z[3:6]
        w_r, w_s = state.rolling_rate + u1 * t, state.steering_rate + u2 * t
        n, shape = surface.normal_and_shape_operator(x)
        dgamma = w_s * np.cross(n, gamma) - radius * w_r * (gamma @ shape @ gamma) * n
        return np.concatenate((radius * w_r * gamma, dgamma))

    z0 = np.concatenate((state.position, state.heading))
    solution = solve_ivp(rhs, (0.0, duration), z0, method='DOP853', rtol=REFERENCE_TOLERANCE,
                         atol=REFERENCE_TOLERANCE)
    return solution.y[:3, -1], solution.y[3:, -1]


def random_state(surface, rng, rates=(5.0, 3.0)):
    x, gamma = project_state(surface, rng.normal(size=3) * 2.0, rng.normal(size=3))
    return DiskState(x, gamma, rng.uniform(-rates[0], rates[0]),
                     rng.uniform(-rates[1], rates[1]))


@pytest.mark.parametrize('name', sorted(SURFACES))
@pytest.mark.parametrize('duration', [0.001, 0.01, 0.3, 1.7])
def test_rolling_and_steering_agree_with_solve_ivp(name, duration):
    surface = make_surface(*SURFACES[name])
    rng = np.random.default_rng(round(duration * 1e4))
    for _ in range(5):
        state = random_state(surface, rng)
        u1, u2 = rng.uniform(-20.0, 20.0), rng.uniform(-10.0, 10.0)
        moved = integrate_segment(surface, 0.2, state, u1, u2, duration)
        x, gamma = reference(surface, 0.2, state, u1, u2, duration)
        np.testing.assert_allclose(moved.position, x, rtol=0.0, atol=AGREEMENT)
        np.testing.assert_allclose(moved.heading, gamma, rtol=0.0, atol=AGREEMENT)
        assert max(float(np.max(r)) for r in invariant_residuals(
            surface, moved.position, moved.heading)) < INVARIANT_TOLERANCE


@pytest.mark.parametrize('name', sorted(SURFACES))
def test_many_substeps_agree_with_solve_ivp(name):
    # 6 s at up to 40 rad/s of steering: hundreds of Taylor substeps or quadrature pieces.
    surface = make_surface(*SURFACES[name])
    state = random_state(surface, np.random.default_rng(7))
    moved = integrate_segment(surface, 0.2, state, 3.0, 6.0, 6.0)
    x, gamma = reference(surface, 0.2, state, 3.0, 6.0, 6.0)
    np.testing.assert_allclose(moved.position, x, rtol=0.0, atol=50 * AGREEMENT)
    np.testing.assert_allclose(moved.heading, gamma, rtol=0.0, atol=50 * AGREEMENT)


def test_constant_rates_trace_a_circle_on_the_plane():
    # v = r w_r, curvature w_s / v: the centre is at x0 + (v / w_s) sigma0.
    plane = make_surface('plane', {})
    w_r, w_s, radius = 3.0, 0.7, 0.2
    state = DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0]), w_r, w_s)
    rho = radius * w_r / w_s
    for t in (0.01, 1.0, 7.3):
        moved = integrate_segment(plane, radius, state, 0.0, 0.0, t)
        angle = w_s * t
        expected = np.array([rho * math.sin(angle), rho * (1.0 - math.cos(angle)), 0.0])
        np.testing.assert_allclose(moved.position, expected, rtol=0.0, atol=EXACT)
        np.testing.assert_allclose(moved.heading, [math.cos(angle), math.sin(angle), 0.0],
                                   rtol=0.0, atol=EXACT)


@pytest.mark.parametrize('side', ['outside', 'inside'])
def test_constant_rates_trace_a_small_circle_on_the_sphere(side):
    # Geodesic curvature w_s / v about n: a circle of angular radius rho, cot rho = R w_s / v,
    # whose centre lies towards sigma0 = n0 x gamma0 on either side (n0 = -x0 / R inside).
    big_r, radius, w_r, w_s = 2.0, 0.2, 4.0, 0.9
    sphere = make_surface('sphere', {'radius': big_r, 'side': side})
    state = DiskState(np.array([0.0, 0.0, big_r]), np.array([1.0, 0.0, 0.0]), w_r, w_s)
    v = radius * w_r
    rho = math.atan2(v, big_r * w_s)
    sigma0 = np.cross(sphere.normal(state.position), state.heading)
    axis = math.cos(rho) * np.array([0.0, 0.0, 1.0]) + math.sin(rho) * sigma0
    period = 2.0 * math.pi * big_r * math.sin(rho) / v
    for t in (0.01, 0.37 * period, period):
        moved = integrate_segment(sphere, radius, state, 0.0, 0.0, t)
        assert moved.position @ axis / big_r == pytest.approx(math.cos(rho), abs=EXACT)
        assert abs(moved.position @ moved.heading) < EXACT
    np.testing.assert_allclose(integrate_segment(sphere, radius, state, 0.0, 0.0,
                                                 period).position, state.position, atol=EXACT)


@pytest.mark.parametrize('name', sorted(SURFACES))
def test_exact_whatever_the_step(name):
    surface = make_surface(*SURFACES[name])
    state = random_state(surface, np.random.default_rng(11))
    u1, u2 = -4.0, 2.5
    whole = integrate_segment(surface, 0.2, state, u1, u2, 2.0)
    pieces = state
    for k in range(200):
        t = 0.01 * k
        # The rates are exact polynomials from the start (as the command schedule sets them).
        pieces = integrate_segment(surface, 0.2, DiskState(
            pieces.position, pieces.heading, state.rolling_rate + u1 * t,
            state.steering_rate + u2 * t), u1, u2, 0.01)
    np.testing.assert_allclose(pieces.position, whole.position, rtol=0.0, atol=10 * EXACT)
    np.testing.assert_allclose(pieces.heading, whole.heading, rtol=0.0, atol=10 * EXACT)


def test_only_the_plane_and_the_sphere_are_umbilic():
    assert make_surface('plane', {}).umbilic_curvature() == 0.0
    assert make_surface('sphere', {'radius': 4.0}).umbilic_curvature() == 0.25
    assert make_surface('sphere', {'radius': 4.0, 'side': 'inside'}).umbilic_curvature() == -0.25
    for kind in ('cylinder', 'torus', 'ellipsoid'):
        assert make_surface(kind, {}).umbilic_curvature() is None


def test_absurd_rates_are_refused():
    n = np.array([0.0, 0.0, 1.0])
    with pytest.raises(IntegrationError, match='substeps'):
        umbilic_segment(0.5, 0.2, np.array([0.0, 0.0, 2.0]), np.array([1.0, 0.0, 0.0]), n,
                        0.0, 1e3, 0.0, 0.0, 1e3)
