"""
Physical input domains of the core: the ranges it accepts, and how it refuses the rest.

Every surface parameter, the disk radius, the phase time and the start and goal positions are
finite numbers within documented ranges, and an implicit phi is bounded before sympy sees it.

The ranges are read from the specs (so a new parameter is covered), and the refusals are
checked for naming the parameter, the value and the range.
"""

import math
import time

import numpy as np
import pytest
from robots import strong_robot
from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.base.limits import MAX_COORDINATE
from rolling_disk_ros.core.planning.maneuver import DISK_RADIUS_RANGE, PHASE_TIME_RANGE, \
    plan_maneuver
from rolling_disk_ros.core.surfaces import LENGTH_RANGE, make_surface, safe_unit, \
    surface_kinds, surface_parameters
from rolling_disk_ros.core.surfaces.implicit import MAX_CONSTANT, MAX_EXPONENT, MAX_NESTING, \
    MAX_NODES

PLANE = make_surface('plane', {})
#: A refusal of a bounded phi must come quickly [s] (generous: a loaded 2-core machine).
REFUSAL_TIME = 5.0


def numeric_specs():
    for kind in surface_kinds():
        for spec in surface_parameters(kind):
            if not spec.is_string:
                yield kind, spec


def out_of_range(spec):
    """Values just and far beyond each end of the spec's range."""
    values = []
    for end, outward in ((spec.minimum, -1.0), (spec.maximum, 1.0)):
        if math.isfinite(end):
            values += [end + outward * max(abs(end), 1.0) * 1e-3, end + outward * 1e300]
    return values


@pytest.mark.parametrize('kind, spec', list(numeric_specs()),
                         ids=[f'{k}.{s.name}' for k, s in numeric_specs()])
def test_every_numeric_surface_parameter_has_a_finite_documented_range(kind, spec):
    assert spec.direction or (math.isfinite(spec.minimum) and math.isfinite(spec.maximum))
    assert spec.allowed in str(InvalidParameterError(spec.name, 0, spec.allowed))
    bad = out_of_range(spec) + [math.nan, math.inf, -math.inf]
    for value in bad:
        given = (value, 0.5, 0.5) if spec.is_vector else value
        with pytest.raises(InvalidParameterError) as info:
            make_surface(kind, {spec.name: given})
        message = str(info.value)
        assert info.value.name == spec.name
        assert repr(value) in message or repr(float(value)) in message, message
        if not spec.direction:
            assert f'{spec.minimum:g}' in message and f'{spec.maximum:g}' in message, message
    # The ends themselves are allowed (the torus needs minor < major: take a large major).
    if not spec.direction and kind not in ('implicit',):
        for end in (spec.minimum, spec.maximum):
            given = {spec.name: (end, end, end) if spec.is_vector else end}
            if kind == 'torus' and spec.name == 'minor_radius':
                if end >= LENGTH_RANGE[1]:
                    continue
                given['major_radius'] = LENGTH_RANGE[1]
            if kind == 'torus' and spec.name == 'major_radius' and end <= LENGTH_RANGE[0]:
                continue
            make_surface(kind, given)


@pytest.mark.parametrize('vector, expected', [
    ((0.0, 0.0, 1e300), (0.0, 0.0, 1.0)),
    ((1e-300, 0.0, 0.0), (1.0, 0.0, 0.0)),
    ((-1e308, 1e308, 0.0), (-math.sqrt(0.5), math.sqrt(0.5), 0.0)),
    ((5e-324, 5e-324, 0.0), (math.sqrt(0.5), math.sqrt(0.5), 0.0)),
    ((3.0, 4.0, 0.0), (0.6, 0.8, 0.0)),
])
def test_directions_are_normalised_without_overflow_or_underflow(vector, expected):
    np.testing.assert_allclose(safe_unit('normal', vector), expected, rtol=0, atol=1e-15)
    plane = make_surface('plane', {'normal': vector})
    np.testing.assert_allclose(plane.normal(np.zeros(3)), expected, rtol=0, atol=1e-15)


@pytest.mark.parametrize('vector', [(0.0, 0.0, 0.0), (math.nan, 0.0, 1.0),
                                    (0.0, math.inf, 0.0)])
def test_zero_or_non_finite_directions_are_refused(vector):
    with pytest.raises(InvalidParameterError, match='normal'):
        make_surface('plane', {'normal': vector})


@pytest.mark.parametrize('name, allowed', [('disk_radius', DISK_RADIUS_RANGE),
                                           ('phase_time', PHASE_TIME_RANGE)])
def test_disk_radius_and_phase_time_ranges(name, allowed):
    low, high = allowed

    def plan(value):
        radius, phase_time = (value, 2.0) if name == 'disk_radius' else (0.2, value)
        return plan_maneuver(PLANE, radius, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0],
                             [0.01, 0.0, 0.0], [1.0, 0.0, 0.0], phase_time)

    for value in (low, high):
        # Only the rolling phase (the start heading points at the goal): one phase time long.
        assert plan(value).duration == (value if name == 'phase_time' else 2.0)
    for value in (low / 2.0, high * 2.0, 1e300, 1e-300):
        with pytest.raises(InvalidParameterError) as info:
            plan(value)
        assert info.value.name == name
        assert f'{low:g}' in str(info.value) and f'{high:g}' in str(info.value)


@pytest.mark.parametrize('which', ['start', 'goal'])
@pytest.mark.parametrize('distance', [2.0 * MAX_COORDINATE, 1e15, 1e200, 1e308])
def test_far_away_starts_and_goals_are_refused_not_planned(which, distance):
    far = [distance, 0.0, 0.0]
    near = [0.0, 0.0, 0.0]
    x0, xf = (far, near) if which == 'start' else (near, far)
    with pytest.raises(PlanningError) as info:
        plan_maneuver(PLANE, 0.2, x0, [1.0, 0.0, 0.0], xf, [1.0, 0.0, 0.0])
    assert which in str(info.value) and f'{MAX_COORDINATE:g}' in str(info.value)


def test_a_goal_at_the_edge_of_the_working_range_is_planned():
    plan = plan_maneuver(PLANE, 0.2, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0],
                         [MAX_COORDINATE, 0.0, 0.0], [1.0, 0.0, 0.0], 2.0)
    assert plan.path.length == MAX_COORDINATE
    assert all(math.isfinite(s.u1) and math.isfinite(s.u2) for s in plan.segments)


def refused_quickly(text, *words):
    started = time.monotonic()
    with pytest.raises(InvalidParameterError) as info:
        make_surface('implicit', {'phi': text})
    assert time.monotonic() - started < REFUSAL_TIME
    message = str(info.value)
    assert info.value.name == 'phi' and '\n' not in message
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize('text, words', [
    ('9**9**9*x + y + z', ['exponent', f'{MAX_EXPONENT:g}']),
    ('x**(10**10) + y**2 + z**2 - 1', ['exponent']),
    ('x**17 + y**2 + z**2 - 1', ['exponent']),
    ('x**y + z', ['exponent', 'exp()']),
    ('2**x + y + z', ['exponent']),
    ('1e13*x + y + z', [f'{MAX_CONSTANT:g}']),
    ('1e400*x + y', ['finite']),
    ('(1e6*1e6*10)*x + y', ['constant part']),
    ('sqrt(-1)*x + y', ['cannot be evaluated']),
    ('log(0)*x + y', ['cannot be evaluated']),
    ('(1/0)*x + y', ['cannot be evaluated']),
    ('(-8)**(1/3)*x + y', ['real']),
    ('1/(x - x) + y', ['not finite']),
    ('sin(' * (MAX_NESTING + 1) + 'x' + ')' * (MAX_NESTING + 1) + ' + y', ['nested']),
    (' + '.join(['x*y'] * (MAX_NODES // 3 + 1)), [f'{MAX_NODES}']),
    ('-' * 1500 + 'x', []),
    ('(' * 300 + 'x' + ')' * 300, []),
])
def test_expressions_beyond_the_bounds_are_refused_before_sympy(text, words):
    refused_quickly(text, *words)


@pytest.mark.parametrize('text', [
    'acos(x + 5) + y',          # never finite: acos of more than 1 everywhere near the probes
    'sqrt(-(x**2) - y**2 - z**2 - 1)',
])
def test_expressions_never_finite_at_the_probes_are_refused(text):
    refused_quickly(text, 'not finite')


def test_abs_is_supported_with_exact_derivatives_away_from_the_kink():
    # Abs(x)**3 is C2: its gradient 3 x |x| and second derivative 6 |x| are exact.
    surface = make_surface('implicit', {'phi': 'Abs(x)**3 + y**2 + z**2 - 1'})
    for x in (-0.7, -0.2, 0.3, 0.9):
        point = np.array([x, 0.4, -0.2])
        np.testing.assert_allclose(surface.gradient(point), [3 * x * abs(x), 0.8, -0.4],
                                   rtol=1e-14)
        np.testing.assert_allclose(surface.hessian(point), np.diag([6 * abs(x), 2.0, 2.0]),
                                   rtol=1e-14)
    # Abs(x) itself: gradient sign(x), Hessian 0 in x away from the kink (the Dirac delta
    # dropped), and the surface plans and is a finite function.
    ridge = make_surface('implicit', {'phi': 'Abs(x) + y**2 + z**2 - 1'})
    np.testing.assert_allclose(ridge.gradient(np.array([-0.5, 0.1, 0.2])), [-1.0, 0.2, 0.4])
    np.testing.assert_allclose(ridge.hessian(np.array([0.5, 0.1, 0.2])),
                               np.diag([0.0, 2.0, 2.0]))
    start = ridge.project(np.array([0.5, 0.7, 0.0]))
    goal = ridge.project(np.array([0.6, 0.0, 0.6]))
    plan = plan_maneuver(ridge, 0.2, start, [0.0, 0.0, 1.0], goal, [1.0, 0.0, 0.0])
    assert plan.path.length > 0.0


@pytest.mark.parametrize('text', [
    'x**2 + y**2 + z**2 - 4',
    '(sqrt(x**2 + y**2) - 2)**2 + z**2 - 0.25',
    'x**2/4 + y**2/2.25 + z**2 + 0.3*sin(x*y) - 1',
    'log(x) + y**2 + z**2',           # finite only where x > 0: accepted (some probes are)
    'x**16 + y**16 + z**16 - 1',
    'x**(-2) + y**2 - 3',
    'exp(-x**2) + z',
    'x**2 + y**2 - tan(pi/6)**2*z**2',
])
def test_ordinary_expressions_are_still_accepted(text):
    surface = make_surface('implicit', {'phi': text})
    assert surface.describe() == {'kind': 'implicit', 'phi': text}


@pytest.mark.parametrize('value', [0, -3, 100001, 2.5, True, 'many'])
def test_section_segments_outside_its_range_are_refused(value):
    with pytest.raises(InvalidParameterError) as info:
        plan_maneuver(PLANE, 0.2, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0],
                      [1.0, 0.0, 0.0], 2.0, path='plane_section', section_segments=value)
    assert info.value.name == 'section_segments' and '100000' in str(info.value)


@pytest.mark.parametrize('value', [-0.1, 2e6, math.nan])
def test_surface_tolerance_outside_its_range_is_refused(value):
    with pytest.raises(InvalidParameterError) as info:
        plan_maneuver(PLANE, 0.2, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0],
                      [1.0, 0.0, 0.0], 2.0, surface_tolerance=value)
    assert info.value.name == 'surface_tolerance'


@pytest.mark.parametrize('distance', [1e-6, 1e-9])
def test_auto_phase_time_of_a_tiny_move_is_the_shortest_allowed(distance):
    from rolling_disk_ros.core.feasibility.phase_time import shortest_feasible_phase_time
    bot = strong_robot()
    phase_time, plan, load = shortest_feasible_phase_time(
        bot, PLANE, [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [distance, 0.0, 0.0], [1.0, 0.0, 0.0],
        0.1)
    assert phase_time == PHASE_TIME_RANGE[0] and plan.duration == PHASE_TIME_RANGE[0]
    assert load.min_margin >= 0.1
