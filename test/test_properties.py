"""
Property-based tests of the core, bounded and seeded.

For random surfaces of every kind and side (random valid parameters), random start poses and
goals: planning and simulating either ends at the goal within tolerance, with the invariants
phi = 0, |gamma| = 1 and gamma . n = 0 holding along the way (computed here from phi and its
gradient, not with the core's residual), or raises one of the core's domain errors (ValueError
subclasses of core/base/errors.py) with a one-line message. Surfaces with closed-form paths (plane,
sphere, cylinder) must always be planned. Parameters drawn over their whole documented ranges
give finite geometry or a domain error, never a non-finite number.

Hypothesis runs derandomized (a fixed seed), without its example database, with few examples
per kind (the numerical geodesic kinds take about a second per example). At least one
maneuver of every kind must be planned, so that the property is not met by refusing everything.
"""

import math

from hypothesis import given, HealthCheck, settings, strategies as st
import numpy as np
import pytest
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import MAX_COORDINATE
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import LENGTH_RANGE, make_surface, SIDES, surface_kinds
from rolling_disk_ros.core.surfaces.quadrics import HALF_ANGLE_RANGE

#: Final position [m] and heading [rad] errors of a successful maneuver (the numerical
#: geodesics are verified to 1e-10; the example configs reach 1e-6).
POSITION_TOLERANCE = 1e-6
HEADING_TOLERANCE = 1e-6
#: Final rates [rad/s].
RATE_TOLERANCE = 1e-9
#: Invariant residuals along the trajectory (distance from M [m], | |gamma| - 1 |, gamma . n).
INVARIANT_TOLERANCE = 1e-9
#: Kinds whose shortest path is in closed form: every drawn maneuver must be planned.
MUST_PLAN = ('plane', 'sphere', 'cylinder')
#: Kinds planned with the numerical geodesic solver (slow): fewer examples.
NUMERICAL = ('ellipsoid', 'hyperboloid', 'torus', 'implicit')

DOMAIN_ERRORS = (InvalidParameterError, PlanningError)


def seeded(examples):
    return settings(max_examples=examples, derandomize=True, database=None, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


def uniform(low, high):
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


def vectors(low, high):
    return st.tuples(uniform(low, high), uniform(low, high), uniform(low, high))


def moderate_parameters(kind):
    """Random valid parameters of a kind, within sizes a robot meets (0.5 m to 5 m)."""
    center = vectors(-3.0, 3.0)
    if kind == 'plane':
        normal = vectors(-1.0, 1.0).filter(lambda v: np.linalg.norm(v) > 0.1)
        return st.fixed_dictionaries({'point': center, 'normal': normal})
    if kind in ('sphere', 'cylinder'):
        return st.fixed_dictionaries({'radius': uniform(0.5, 5.0), 'center': center})
    if kind in ('ellipsoid', 'hyperboloid'):
        return st.fixed_dictionaries({'semi_axes': vectors(0.7, 3.0), 'center': center})
    if kind == 'cone':
        return st.fixed_dictionaries({'half_angle': uniform(0.3, 1.2), 'center': center})
    if kind == 'torus':
        return st.tuples(uniform(1.5, 4.0), uniform(0.15, 0.6), center).map(
            lambda t: {'major_radius': t[0], 'minor_radius': t[0] * t[1], 'center': t[2]})
    assert kind == 'implicit', f'a new kind {kind!r} needs a strategy here'
    return st.tuples(vectors(0.3, 1.5), uniform(-0.2, 0.2)).map(
        lambda t: {'phi': f'{t[0][0]!r}*x**2 + {t[0][1]!r}*y**2 + {t[0][2]!r}*z**2 '
                          f'+ {t[1]!r}*sin(x*y) - 1'})


def full_range_parameters(kind):
    """Random valid parameters over the whole documented ranges (log-uniform lengths)."""
    low, high = math.log10(LENGTH_RANGE[0]), math.log10(LENGTH_RANGE[1])
    length = uniform(low, high).map(lambda e: 10.0 ** e)
    center = vectors(-MAX_COORDINATE, MAX_COORDINATE)
    if kind == 'plane':
        direction = vectors(-1.0, 1.0).filter(lambda v: max(map(abs, v)) > 0.0)
        normal = st.tuples(direction, uniform(-300.0, 300.0)).map(
            lambda t: tuple(c * 10.0 ** t[1] for c in t[0]))
        return st.fixed_dictionaries({'point': center, 'normal': normal})
    if kind in ('sphere', 'cylinder'):
        return st.fixed_dictionaries({'radius': length, 'center': center})
    if kind in ('ellipsoid', 'hyperboloid'):
        return st.fixed_dictionaries({'semi_axes': st.tuples(length, length, length),
                                      'center': center})
    if kind == 'cone':
        return st.fixed_dictionaries({'half_angle': uniform(*HALF_ANGLE_RANGE),
                                      'center': center})
    if kind == 'torus':
        major = uniform(low + math.log10(2.0), high).map(lambda e: 10.0 ** e)
        return st.tuples(major, uniform(0.01, 0.99), center).map(
            lambda t: {'major_radius': t[0], 'minor_radius': max(t[0] * t[1], LENGTH_RANGE[0]),
                       'center': t[2]})
    return moderate_parameters(kind)


def surface_point(surface, offset):
    """Project a point near the surface's centre (or the plane's point) onto it."""
    anchor = np.asarray(surface.describe().get('center', surface.describe().get('point',
                                                                                [0.0] * 3)))
    return surface.project(anchor + np.asarray(offset))


def tangent(surface, x, direction):
    """Return the unit tangent part of ``direction`` at x (another tangent if along n)."""
    n = surface.normal(x)
    t = np.asarray(direction) - float(np.asarray(direction) @ n) * n
    if np.linalg.norm(t) < 1e-3:
        t = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    return t / np.linalg.norm(t)


def invariant_residuals(surface, positions, headings):
    """Distance from M to first order, | |gamma| - 1 | and |gamma . n|, from phi directly."""
    gradients = surface.gradient(positions)
    norms = np.linalg.norm(gradients, axis=-1)
    return (np.abs(surface.phi(positions)) / norms,
            np.abs(np.linalg.norm(headings, axis=-1) - 1.0),
            np.abs(np.einsum('ij,ij->i', headings, gradients / norms[:, None])))


def assert_domain_error(error):
    assert isinstance(error, DOMAIN_ERRORS), repr(error)
    assert str(error) and '\n' not in str(error)


def check_maneuver(kind, params, offsets, headings, radius, phase_time):
    """Plan and simulate one maneuver; return 'planned' or the domain error's class name."""
    surface = make_surface(kind, params)
    try:
        x0 = surface_point(surface, offsets[0])
        xf = surface_point(surface, offsets[1])
    except ValueError as error:
        # A sampled point at the centre or on the axis: no point of M is nearest to it.
        assert_domain_error(error)
        return 'unprojectable'
    try:
        gamma0, gammaf = tangent(surface, x0, headings[0]), tangent(surface, xf, headings[1])
        plan = plan_maneuver(surface, radius, x0, gamma0, xf, gammaf, phase_time)
    except ValueError as error:
        assert kind not in MUST_PLAN, f'{kind} {params}: {error}'
        assert_domain_error(error)
        return type(error).__name__
    trajectory = simulate(surface, radius, plan.start, plan.segments)
    final = trajectory.final
    assert np.linalg.norm(final.position - plan.goal_position) < POSITION_TOLERANCE
    heading_error = math.atan2(float(np.linalg.norm(np.cross(final.heading, plan.goal_heading))),
                               float(final.heading @ plan.goal_heading))
    assert heading_error < HEADING_TOLERANCE
    assert max(abs(final.rolling_rate), abs(final.steering_rate)) < RATE_TOLERANCE
    for residual in invariant_residuals(surface, trajectory.positions, trajectory.headings):
        assert np.all(np.isfinite(residual))
        assert float(np.max(residual)) < INVARIANT_TOLERANCE
    # The goal pose was projected within the tolerance and is a tangent unit heading.
    assert np.linalg.norm(plan.goal_position - xf) < 1e-9
    np.testing.assert_allclose(plan.goal_heading, gammaf, atol=1e-9)
    return 'planned'


def maneuver_test(kind, examples, outcomes):
    offsets = st.tuples(vectors(-2.5, 2.5), vectors(-2.5, 2.5))
    headings = st.tuples(vectors(-1.0, 1.0), vectors(-1.0, 1.0)).filter(
        lambda h: min(np.linalg.norm(h[0]), np.linalg.norm(h[1])) > 0.2)

    @seeded(examples)
    @given(params=moderate_parameters(kind), side=st.sampled_from(SIDES), offsets=offsets,
           headings=headings, radius=uniform(0.02, 0.5), phase_time=uniform(0.5, 5.0))
    def run(params, side, offsets, headings, radius, phase_time):
        outcome = check_maneuver(kind, {**params, 'side': side}, offsets, headings, radius,
                                 phase_time)
        outcomes[outcome] = outcomes.get(outcome, 0) + 1
    return run


@pytest.mark.parametrize('kind', surface_kinds())
def test_random_maneuvers_reach_the_goal_or_raise_a_domain_error(kind):
    outcomes = {}
    maneuver_test(kind, 3 if kind in NUMERICAL else 12, outcomes)()
    assert outcomes.get('planned', 0) > 0, outcomes


@pytest.mark.parametrize('kind', surface_kinds())
def test_parameters_over_their_whole_ranges_give_finite_geometry(kind):
    @seeded(15)
    @given(params=full_range_parameters(kind), side=st.sampled_from(SIDES),
           offset=vectors(-1.0, 1.0))
    def run(params, side, offset):
        surface = make_surface(kind, {**params, 'side': side})
        scale = params.get('radius', params.get('major_radius', 1.0))
        if 'semi_axes' in params:
            scale = max(params['semi_axes'])
        try:
            x = surface_point(surface, np.asarray(offset) * 2.0 * scale)
        except ValueError as error:
            assert_domain_error(error)
            return
        n, shape = surface.normal_and_shape_operator(x)
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(n)) and np.all(np.isfinite(shape))
        assert abs(float(np.linalg.norm(n)) - 1.0) < 1e-12
        if kind in ('plane', 'sphere', 'cylinder', 'cone'):
            # Closed forms: a short maneuver plans and simulates to finite numbers or refuses.
            try:
                plan = plan_maneuver(surface, 0.05, x, tangent(surface, x, [0.3, -0.5, 0.8]), x,
                                     tangent(surface, x, [-0.5, 0.8, 0.3]), 1.0)
            except ValueError as error:
                assert_domain_error(error)
                return
            final = simulate(surface, 0.05, plan.start, plan.segments).final
            assert np.all(np.isfinite(final.position)) and np.all(np.isfinite(final.heading))
    run()
