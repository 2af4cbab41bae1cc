"""
Integration of (4)-(7): invariants, a second method, closed forms and the geometry of the path.

The references are independent of the code under test: (4)-(7) written out again here and
integrated with scipy's solve_ivp (DOP853, rtol = atol = 1e-12) segment by segment; the small
circle on the sphere (cot rho = R w_s / v); on a plane the heading in closed form and
the position by quadrature; the geodesic curvature w_s / (r w_r) from finite differences.
"""

import math
import time

import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import IntegrationError
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.model.dynamics import DiskState, invariant_residuals, vector_field
from rolling_disk_ros.core.model.integrator import integrate_segment, simulate
from rolling_disk_ros.core.surfaces import make_surface
from scipy.integrate import quad, solve_ivp

#: The invariant set must hold to this over long runs (distance in m).
INVARIANT_TOLERANCE = 1e-12
#: solve_ivp's own tolerances for the reference solution.
REFERENCE_TOLERANCE = 1e-12
#: The core's integrator and the reference agree to this [m] (a maneuver, or tens of seconds).
AGREEMENT = 1e-9
#: Over a minute of fast random steering the error builds up to a few 1e-9 m (measured 2e-9).
LONG_RUN_AGREEMENT = 1e-8

OFF_CENTRE_SPHERE = ('sphere', {'radius': 1.3, 'center': (1.5, -2.0, 0.7)})
TILTED_PLANE = ('plane', {'point': (1.0, 2.0, 3.0), 'normal': (1.0, -2.0, 0.5)})


def geometry(kind, params):
    """Return x -> (n(x), N(x)) of the surface, written out here (not the core's)."""
    if kind == 'sphere':
        center = np.asarray(params['center'], dtype=float)

        def normal_and_shape(x):
            d = x - center
            rho = np.linalg.norm(d)
            n = d / rho
            return n, (np.eye(3) - np.outer(n, n)) / rho
    else:
        unit = np.asarray(params['normal'], dtype=float)
        unit = unit / np.linalg.norm(unit)

        def normal_and_shape(x):
            return unit, np.zeros((3, 3))
    return normal_and_shape


def reference_run(kind, params, radius, state, segments):
    """Solve (4)-(7) with solve_ivp over each segment; returns the state vector at each end."""
    normal_and_shape = geometry(kind, params)

    def rhs(t, z, u1, u2):
        x, gamma, w_r, w_s = z[:3], z[3:6], z[6], z[7]
        n, shape = normal_and_shape(x)
        v = radius * w_r
        dgamma = w_s * np.cross(n, gamma) - v * (gamma @ shape @ gamma) * n
        return np.concatenate((v * gamma, dgamma, [u1, u2]))

    z = state.as_vector()
    ends = []
    for segment in segments:
        solution = solve_ivp(rhs, (0.0, segment.duration), z, method='DOP853',
                             rtol=REFERENCE_TOLERANCE, atol=REFERENCE_TOLERANCE,
                             args=(segment.u1, segment.u2))
        z = solution.y[:, -1]
        ends.append(z)
    return np.array(ends)


def random_segments(rng, total_time, radius, speed, steer_rate, w_r0=0.0, w_s0=0.0):
    """
    Contiguous random constant-acceleration segments whose rates stay bounded.

    Each segment drives the rates linearly to a random target (|r w_r| <= speed,
    |w_s| <= steer_rate); about one in six coasts (zero input). Returns the segments and the
    exact rates at their ends, shape (k, 2).
    """
    segments, rates = [], []
    t, w = 0.0, np.array([w_r0, w_s0])
    while t < total_time:
        duration = rng.uniform(0.2, 3.0)
        if rng.uniform() < 1.0 / 6.0:
            u = np.zeros(2)
        else:
            target = np.array([rng.uniform(-speed, speed) / radius,
                               rng.uniform(-steer_rate, steer_rate)])
            u = (target - w) / duration
        segments.append(Segment(t, duration, float(u[0]), float(u[1])))
        w = w + u * duration
        rates.append(w)
        t += duration
    return segments, np.array(rates)


def own_residuals(kind, params, positions, headings):
    """Return the three residuals of the invariant set, computed here, shape (k,) each."""
    n = geometry(kind, params)
    normals = np.array([n(x)[0] for x in positions])
    if kind == 'sphere':
        distance = np.abs(np.linalg.norm(positions - np.asarray(params['center']), axis=1)
                          - params['radius'])
    else:
        distance = np.abs((positions - np.asarray(params['point'])) @ normals[0])
    return (distance, np.abs(np.linalg.norm(headings, axis=1) - 1.0),
            np.abs(np.einsum('ij,ij->i', headings, normals)))


def start_state(surface, rng, w_r0=0.0, w_s0=0.0):
    x = surface.project(rng.uniform(-3.0, 3.0, 3))
    n = surface.normal(x)
    gamma = np.cross(n, rng.normal(size=3))
    return DiskState(x, gamma / np.linalg.norm(gamma), w_r0, w_s0)


@pytest.mark.parametrize('surface_spec', [OFF_CENTRE_SPHERE, TILTED_PLANE],
                         ids=['off-centre-sphere', 'tilted-plane'])
def test_invariants_over_1000_s_of_random_inputs(surface_spec):
    rng = np.random.default_rng(31)
    surface = make_surface(*surface_spec)
    radius = 0.2
    state = start_state(surface, rng)
    segments, rates = random_segments(rng, 1000.0, radius, speed=0.8, steer_rate=1.5)
    trajectory = simulate(surface, radius, state, segments, closed_forms=False)
    assert trajectory.times[-1] == pytest.approx(segments[-1].end, abs=1e-9)
    assert trajectory.times[-1] >= 1000.0
    assert trajectory.max_residual <= INVARIANT_TOLERANCE
    for residual in own_residuals(*surface_spec, trajectory.positions, trajectory.headings):
        assert residual.max() <= INVARIANT_TOLERANCE
    for residual in invariant_residuals(surface, trajectory.positions, trajectory.headings):
        assert residual.max() <= INVARIANT_TOLERANCE
    # Rates and joint angles: exact piecewise polynomials.
    np.testing.assert_allclose(trajectory.rates[1:], rates, rtol=0.0, atol=1e-11)
    w_start = np.vstack(([0.0, 0.0], rates[:-1]))
    durations = np.array([s.duration for s in segments])
    angles = (w_start + 0.5 * np.array([[s.u1, s.u2] for s in segments])
              * durations[:, None]) * durations[:, None]
    total = angles.sum(axis=0)
    assert trajectory.final.roll_angle == pytest.approx(total[0], rel=1e-12, abs=1e-9)
    assert trajectory.final.steer_angle == pytest.approx(total[1], rel=1e-12, abs=1e-9)


def test_plane_run_matches_closed_form_heading_and_quadrature():
    # On a plane N = 0: the heading turns about n by the steering angle exactly, and
    # x(t) = x0 + int r w_r(t) gamma(t) dt, computed here by adaptive quadrature.
    rng = np.random.default_rng(32)
    kind, params = TILTED_PLANE
    plane = make_surface(kind, params)
    radius = 0.15
    state = start_state(plane, rng)
    segments, _ = random_segments(rng, 60.0, radius, speed=0.8, steer_rate=1.5)
    trajectory = simulate(plane, radius, state, segments)
    n = geometry(kind, params)(state.position)[0]
    e1 = state.heading
    e2 = np.cross(n, e1)
    x, w, psi = state.position.copy(), np.zeros(2), 0.0
    for k, segment in enumerate(segments):
        u = np.array([segment.u1, segment.u2])

        def component(t, axis, w=w, u=u, psi=psi):
            angle = psi + w[1] * t + 0.5 * u[1] * t * t
            return radius * (w[0] + u[0] * t) * (math.cos(angle), math.sin(angle))[axis]
        for axis, e in ((0, e1), (1, e2)):
            x = x + quad(component, 0.0, segment.duration, args=(axis,), epsabs=1e-14,
                         epsrel=1e-13, limit=200)[0] * e
        psi += (w[1] + 0.5 * u[1] * segment.duration) * segment.duration
        w = w + u * segment.duration
        gamma = math.cos(psi) * e1 + math.sin(psi) * e2
        np.testing.assert_allclose(trajectory.positions[k + 1], x, rtol=0.0,
                                   atol=LONG_RUN_AGREEMENT)
        np.testing.assert_allclose(trajectory.headings[k + 1], gamma, rtol=0.0,
                                   atol=LONG_RUN_AGREEMENT)


@pytest.mark.parametrize('closed_forms', [True, False])
def test_agrees_with_solve_ivp_on_a_random_run(closed_forms):
    rng = np.random.default_rng(33)
    surface = make_surface(*OFF_CENTRE_SPHERE)
    radius = 0.25
    state = start_state(surface, rng, w_r0=2.0, w_s0=-0.5)
    segments, _ = random_segments(rng, 40.0, radius, speed=1.5, steer_rate=2.0,
                                  w_r0=2.0, w_s0=-0.5)
    trajectory = simulate(surface, radius, state, segments, closed_forms=closed_forms)
    reference = reference_run(*OFF_CENTRE_SPHERE, radius, state, segments)
    np.testing.assert_allclose(trajectory.positions[1:], reference[:, :3], rtol=0.0,
                               atol=AGREEMENT)
    np.testing.assert_allclose(trajectory.headings[1:], reference[:, 3:6], rtol=0.0,
                               atol=AGREEMENT)
    np.testing.assert_allclose(trajectory.rates[1:], reference[:, 6:], rtol=0.0, atol=1e-10)


def test_short_sample_steps_agree_with_solve_ivp():
    # Sampling every millisecond splits every segment into many short integrations (the
    # simulator's ticks); the result must still be the same solution.
    rng = np.random.default_rng(34)
    surface = make_surface(*OFF_CENTRE_SPHERE)
    radius = 0.2
    state = start_state(surface, rng, w_r0=3.0, w_s0=0.4)
    segments, _ = random_segments(rng, 3.0, radius, speed=1.0, steer_rate=1.0,
                                  w_r0=3.0, w_s0=0.4)
    trajectory = simulate(surface, radius, state, segments, sample_time=1e-3)
    ends = [np.flatnonzero(np.isclose(trajectory.times, s.end, rtol=0.0, atol=1e-9))[0]
            for s in segments]
    np.testing.assert_allclose(np.diff(trajectory.times).max(), 1e-3, rtol=1e-9)
    reference = reference_run(*OFF_CENTRE_SPHERE, radius, state, segments)
    np.testing.assert_allclose(trajectory.positions[ends], reference[:, :3], rtol=0.0,
                               atol=AGREEMENT)
    np.testing.assert_allclose(trajectory.headings[ends], reference[:, 3:6], rtol=0.0,
                               atol=AGREEMENT)
    assert trajectory.max_residual <= INVARIANT_TOLERANCE


@pytest.mark.parametrize('closed_forms', [True, False])
def test_small_circle_on_the_sphere(closed_forms):
    # Constant rates: the contact point runs on a small circle of angular radius rho with
    # cot rho = R w_s / v, around the axis a = cos rho n0 + sin rho (n0 x gamma0), with the
    # period 2 pi R sin rho / v.
    big_r, radius, v, w_s = 2.0, 0.2, 2.0, 0.8
    center = np.array([0.3, -0.4, 1.0])
    sphere = make_surface('sphere', {'radius': big_r, 'center': center})
    rho = math.atan2(v, big_r * w_s)
    assert rho == pytest.approx(0.896055, abs=1e-6)
    period = 2 * math.pi * big_r * math.sin(rho) / v
    assert period == pytest.approx(4.906343, abs=1e-6)
    n0 = np.array([0.0, 0.6, 0.8])
    gamma0 = np.array([1.0, 0.0, 0.0])
    axis = math.cos(rho) * n0 + math.sin(rho) * np.cross(n0, gamma0)
    e = (n0 - math.cos(rho) * axis) / math.sin(rho)
    omega = v / (big_r * math.sin(rho))
    state = DiskState(center + big_r * n0, gamma0, v / radius, w_s)
    trajectory = simulate(sphere, radius, state, [Segment(0.0, period, 0.0, 0.0)],
                          sample_time=period / 16, closed_forms=closed_forms)
    assert len(trajectory.times) == 17
    for t, x, gamma in zip(trajectory.times, trajectory.positions, trajectory.headings):
        c, s = math.cos(omega * t), math.sin(omega * t)
        expected_x = center + big_r * (math.cos(rho) * axis + math.sin(rho) * (c * e + s * gamma0))
        np.testing.assert_allclose(x, expected_x, rtol=0.0, atol=AGREEMENT)
        np.testing.assert_allclose(gamma, -s * e + c * gamma0, rtol=0.0, atol=AGREEMENT)
    assert np.linalg.norm(trajectory.final.position - state.position) < 1e-10
    assert np.linalg.norm(trajectory.final.heading - gamma0) < 1e-10
    np.testing.assert_array_equal(trajectory.final.rolling_rate, v / radius)
    np.testing.assert_array_equal(trajectory.final.steering_rate, w_s)


@pytest.mark.parametrize('surface_spec', [OFF_CENTRE_SPHERE, TILTED_PLANE],
                         ids=['off-centre-sphere', 'tilted-plane'])
def test_path_geometry_from_finite_differences(surface_spec):
    # x' is parallel to gamma with speed r w_r, the geodesic curvature of the contact path is
    # w_s / (r w_r), and gamma' . n = -r w_r kappa_n (kappa_n = 1/R on the sphere, 0 on the
    # plane): all from central differences of the sampled trajectory.
    kind, params = surface_spec
    surface = make_surface(kind, params)
    radius, w_r0, w_s0, u1, u2 = 0.2, 4.0, 0.5, 1.5, -0.4
    rng = np.random.default_rng(35)
    state = start_state(surface, rng, w_r0, w_s0)
    dt = 2e-3
    trajectory = simulate(surface, radius, state, [Segment(0.0, 2.0, u1, u2)], sample_time=dt)
    t = trajectory.times[1:-1]
    x, gamma = trajectory.positions, trajectory.headings[1:-1]
    velocity = (x[2:] - x[:-2]) / (2 * dt)
    acceleration = (x[2:] - 2 * x[1:-1] + x[:-2]) / dt ** 2
    w_r, w_s = w_r0 + u1 * t, w_s0 + u2 * t
    normal_and_shape = geometry(kind, params)
    n = np.array([normal_and_shape(p)[0] for p in x[1:-1]])
    speed = np.linalg.norm(velocity, axis=1)
    np.testing.assert_allclose(speed, radius * w_r, rtol=1e-6)
    parallel = np.linalg.norm(np.cross(velocity / speed[:, None], gamma), axis=1)
    assert parallel.max() < 1e-6
    kappa_g = np.einsum('ij,ij->i', np.cross(velocity, acceleration), n) / speed ** 3
    np.testing.assert_allclose(kappa_g, w_s / (radius * w_r), rtol=1e-4, atol=1e-6)
    dgamma = (trajectory.headings[2:] - trajectory.headings[:-2]) / (2 * dt)
    kappa_n = 1.0 / params['radius'] if kind == 'sphere' else 0.0
    np.testing.assert_allclose(np.einsum('ij,ij->i', dgamma, n), -radius * w_r * kappa_n,
                               rtol=0.0, atol=1e-5)
    np.testing.assert_allclose(np.einsum('ij,ij->i', dgamma, np.cross(n, gamma)), w_s,
                               rtol=0.0, atol=1e-5)


def test_closed_forms_agree_with_the_explicit_runge_kutta():
    rng = np.random.default_rng(36)
    surface = make_surface(*OFF_CENTRE_SPHERE)
    for _ in range(5):
        state = start_state(surface, rng)
        cases = ((0.0, rng.uniform(-2.0, 2.0), DiskState(state.position, state.heading, 0.0,
                                                         rng.uniform(-1.0, 1.0))),
                 (rng.uniform(-20.0, 20.0), 0.0, DiskState(state.position, state.heading,
                                                           rng.uniform(-5.0, 5.0), 0.0)))
        for u1, u2, start in cases:
            exact = integrate_segment(surface, 0.2, start, u1, u2, 1.7, closed_forms=True)
            numerical = integrate_segment(surface, 0.2, start, u1, u2, 1.7, closed_forms=False)
            np.testing.assert_allclose(exact.position, numerical.position, atol=AGREEMENT)
            np.testing.assert_allclose(exact.heading, numerical.heading, atol=AGREEMENT)
            assert exact.rolling_rate == numerical.rolling_rate
            assert exact.steering_rate == numerical.steering_rate


def test_turn_in_place_is_a_rotation_about_the_normal():
    surface = make_surface(*TILTED_PLANE)
    n = geometry(*TILTED_PLANE)(np.zeros(3))[0]
    rng = np.random.default_rng(37)
    state = start_state(surface, rng)
    end = integrate_segment(surface, 0.3, state, 0.0, 0.8, 2.5)
    angle = 0.5 * 0.8 * 2.5 ** 2
    expected = math.cos(angle) * state.heading + math.sin(angle) * np.cross(n, state.heading)
    np.testing.assert_allclose(end.heading, expected, atol=1e-15)
    np.testing.assert_array_equal(end.position, state.position)
    assert end.steer_angle == pytest.approx(angle, rel=1e-15)
    assert end.steering_rate == pytest.approx(2.0, rel=1e-15)


def test_zero_duration_and_gaps():
    surface = make_surface(*OFF_CENTRE_SPHERE)
    state = start_state(surface, np.random.default_rng(38), w_r0=1.0)
    assert integrate_segment(surface, 0.2, state, 5.0, 5.0, 0.0) is state
    # A gap before the first segment is integrated with zero input: here the disk coasts
    # along a great circle for 1 s at r w_r = 0.2 m/s, then the segment stops it.
    trajectory = simulate(surface, 0.2, state, [Segment(1.0, 0.5, -2.0, 0.0)])
    np.testing.assert_allclose(trajectory.times, [0.0, 1.0, 1.5])
    np.testing.assert_allclose(trajectory.inputs, [[0.0, 0.0], [-2.0, 0.0], [0.0, 0.0]])
    coast = surface.geodesic_flow(state.position, state.heading, 0.2)
    np.testing.assert_allclose(trajectory.positions[1], coast[0], atol=1e-12)
    assert trajectory.final.rolling_rate == pytest.approx(0.0, abs=1e-15)
    assert trajectory.final.roll_angle == pytest.approx(1.0 + 0.25, rel=1e-14)


def test_vector_field_is_equations_4_to_7():
    rng = np.random.default_rng(39)
    for spec in (OFF_CENTRE_SPHERE, TILTED_PLANE):
        surface = make_surface(*spec)
        normal_and_shape = geometry(*spec)
        for _ in range(5):
            z = np.concatenate((rng.normal(size=6) + 2.0, rng.normal(size=2)))
            n, shape = normal_and_shape(z[:3])
            v = 0.3 * z[6]
            gamma = z[3:6]
            expected = np.concatenate((v * gamma, z[7] * np.cross(n, gamma)
                                       - v * (gamma @ shape @ gamma) * n, [0.7, -0.2]))
            np.testing.assert_allclose(vector_field(surface, 0.3, z, 0.7, -0.2), expected,
                                       rtol=1e-13, atol=1e-14)


@pytest.mark.parametrize('u1, u2', [(1e20, 0.0), (1e20, 1e20), (-1e308, 30.0), (0.0, 1e300)])
def test_absurd_inputs_end_in_an_integration_error_not_a_crawl(u1, u2):
    # Such an input must not crawl: u1 = 1e20 once kept the simulator at 100 % CPU inside the
    # integrator.
    surface = make_surface(*OFF_CENTRE_SPHERE)
    x0 = surface.project(surface.center + np.array([0.0, 0.0, 2.0]))
    state = DiskState(x0, np.array([1.0, 0.0, 0.0]))
    begin = time.process_time()
    with pytest.raises(IntegrationError, match='more than 100000 steps'):
        integrate_segment(surface, 0.2, state, u1, u2, 1.0, closed_forms=False)
    with pytest.raises(IntegrationError):
        simulate(surface, 0.2, state, [Segment(0.0, 1.0, u1, u2)], closed_forms=False)
    # Refused up front: far from the crawl (generous bound for a loaded machine).
    assert time.process_time() - begin < 5.0


def test_curvature_singularity_ends_at_the_minimum_step():
    # z = x log x has curvature 1/x: rolling towards x = 0 the steps shrink without bound.
    surface = make_surface('implicit', {'phi': 'z - x*log(x)'})
    x0 = surface.project(np.array([1.0, 0.0, 0.0]))
    n = surface.normal(x0)
    heading = np.array([-1.0, 0.0, 0.0]) + n[0] * n
    state = DiskState(x0, heading / np.linalg.norm(heading), 10.0)
    with pytest.raises(IntegrationError, match='step fell below') as caught:
        integrate_segment(surface, 0.2, state, 0.0, 0.0, 1.0, closed_forms=False)
    assert '\n' not in str(caught.value)


def test_surface_that_turns_complex_is_an_integration_error():
    # sqrt(x) of a negative x: Python floats turn complex, which must not escape as TypeError.
    surface = make_surface('implicit', {'phi': 'z - sqrt(x)'})
    x0 = surface.project(np.array([1.0, 0.0, 1.0]))
    n = surface.normal(x0)
    heading = np.array([-1.0, 0.0, 0.0]) + n[0] * n
    state = DiskState(x0, heading / np.linalg.norm(heading), 10.0)
    with np.errstate(invalid='ignore'), pytest.raises(IntegrationError,
                                                      match='cannot be evaluated'):
        integrate_segment(surface, 0.2, state, 0.0, 0.0, 1.0, closed_forms=False)
