"""The ``rolling-disk simulate`` contract: JSON results and one-line errors with exit code 2."""

import json
import math

from cli_runner import simulate, simulate_json
import numpy as np
import pytest

SQRT2 = math.sqrt(2.0)


def assert_reached(result: dict, goal_position, goal_heading) -> None:
    """Assert the goal is reached at rest: 1e-9 m, 1e-9 rad, rates below 1e-9, residual 1e-10."""
    heading = np.asarray(goal_heading, float) / np.linalg.norm(goal_heading)
    assert np.linalg.norm(np.subtract(result['final_position'], goal_position)) < 1e-9
    assert np.linalg.norm(np.subtract(result['final_heading'], heading)) < 1e-9
    assert result['position_error'] < 1e-9 and result['heading_error'] < 1e-9
    assert max(abs(w) for w in result['final_rates']) < 1e-9
    assert result['max_residual'] < 1e-10


@pytest.mark.parametrize('generic', [False, True])
def test_flat_example(generic):
    result = simulate_json('--example', 'flat', *(['--no-closed-forms'] if generic else []))
    assert_reached(result, (5.0, 10.0, 0.0), (1.0, 0.0, 0.0))
    # The paper, section III: atan2 angles of the paper's steps.
    angles = [p['angle'] for p in result['phases']]
    expected = [math.atan2(-1.0, 2.0), math.sqrt(125.0) / 0.2, -math.atan2(2.0, 1.0)]
    np.testing.assert_allclose(angles, expected, rtol=0, atol=1e-12)
    assert [p['kind'] for p in result['phases']] == ['steer', 'roll', 'steer']
    np.testing.assert_allclose([p['peak_rate'] for p in result['phases']],
                               [2 * a / 2.0 for a in expected], atol=1e-12)
    roll_end = result['phases'][1]['end']
    np.testing.assert_allclose(roll_end['position'], (5.0, 10.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(roll_end['heading'], np.array([1.0, 2.0, 0.0]) / math.sqrt(5.0),
                               atol=1e-9)


@pytest.mark.parametrize('generic', [False, True])
def test_sphere_example(generic):
    result = simulate_json('--example', 'sphere', *(['--no-closed-forms'] if generic else []))
    assert_reached(result, (SQRT2, -SQRT2, 0.0), (1.0, 1.0, 0.0))
    np.testing.assert_allclose([p['angle'] for p in result['phases']],
                               [-math.pi / 4, 5 * math.pi, math.pi / 2], atol=1e-12)
    np.testing.assert_allclose(result['phases'][1]['end']['heading'], (0.0, 0.0, -1.0),
                               atol=1e-9)
    assert math.isclose(result['path_length'], math.pi, abs_tol=1e-12)


@pytest.mark.parametrize('args, goal', [
    # Turn in place (goal = start): steer only.
    (['--surface', 'plane', '--start', '1', '2', '0', '1', '0', '0',
      '--goal', '1', '2', '0', '-1', '0', '0'], ((1, 2, 0), (-1, 0, 0))),
    # Goal behind the robot on a tilted plane with a non-unit normal.
    (['--surface', 'plane', '--param', 'point=1,0,0', '--param', 'normal=1,1,1',
      '--start', '1', '0', '0', '1', '-1', '0', '--goal', '-1', '2', '0', '-1', '0', '1'],
     ((-1, 2, 0), (-1, 0, 1))),
    # Antipodal points on an off-centre sphere.
    (['--surface', 'sphere', '--param', 'radius=1.5', '--param', 'center=1,-2,0.5',
      '--start', '1', '-2', '2', '0', '1', '0', '--goal', '1', '-2', '-1', '1', '0', '0'],
     ((1, -2, -1), (1, 0, 0))),
])
def test_degenerate_cases_reach_the_goal(args, goal):
    assert_reached(simulate_json(*args), *goal)


def test_human_summary_names_the_errors():
    done = simulate('--example', 'sphere')
    assert done.returncode == 0, done.stderr
    assert 'phase 3' in done.stdout and 'error' in done.stdout


@pytest.mark.parametrize('args, words', [
    (['--example', 'flat', '--goal', '5', '10', '0.5', '1', '0', '0'], ['off the plane', '0.5']),
    (['--example', 'flat', '--goal', '5', '10', '0', '0', '0', '2'], ['normal', '2.0']),
    (['--example', 'flat', '--goal', 'nan', '10', '0', '1', '0', '0'], ['finite', 'nan']),
    (['--example', 'flat', '--start', '0', 'inf', '0', '1', '0', '0'], ['finite', 'inf']),
    (['--surface', 'paraboloid', '--start', '0', '0', '0', '1', '0', '0',
      '--goal', '1', '0', '0', '1', '0', '0'], ['paraboloid']),
    (['--surface', 'sphere', '--param', 'radius=0', '--start', '0', '0', '0', '1', '0', '0',
      '--goal', '1', '0', '0', '1', '0', '0'], ['radius', '0']),
    (['--surface', 'sphere', '--param', 'radius=-2', '--start', '0', '0', '0', '1', '0', '0',
      '--goal', '1', '0', '0', '1', '0', '0'], ['radius', '-2']),
    (['--example', 'flat', '--phase-time', '0'], ['phase_time', '0']),
    (['--example', 'flat', '--phase-time', '-1'], ['phase_time', '-1']),
    (['--example', 'flat', '--disk-radius', '-0.1'], ['disk_radius', '-0.1']),
    (['--example', 'sphere', '--param', 'colour=3'], ['colour']),
    (['--surface', 'plane', '--start', '0', '0', '0', '1', '0', '0'], ['--goal']),
])
def test_invalid_input_exits_2_with_one_line(args, words):
    done = simulate(*args, '--json')
    assert done.returncode == 2
    assert done.stdout == ''
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    for word in words:
        assert word in lines[0], lines[0]


# Extreme numbers and hostile implicit surfaces: each ends with exit code 2 and one line, or a
# finite result.
IMPLICIT_POSE = ['--start', '1', '0', '0', '0', '1', '0', '--goal', '0', '1', '0', '1', '0', '0']


@pytest.mark.parametrize('args, words', [
    (['--example', 'flat', '--phase-time', '1e300'], ['phase_time', '1e+300', '3600']),
    (['--example', 'flat', '--phase-time', '1e-300'], ['phase_time', '1e-300', '0.001']),
    (['--example', 'flat', '--disk-radius', '1e300'], ['disk_radius', '1e+300']),
    (['--example', 'flat', '--goal', '1e200', '0', '0', '1', '0', '0'],
     ['goal position', '1e+200', 'working range']),
    (['--example', 'flat', '--start', '0', '1e15', '0', '1', '0', '0'],
     ['start position', 'working range']),
    (['--example', 'flat', '--goal', '1e6', '0', '0', '1', '0', '0'],
     ['rolling rate', 'max_roll_rate']),
    (['--example', 'flat', '--max-acceleration', '10'], ['acceleration', 'max_acceleration']),
    (['--example', 'flat', '--max-steer-rate', '0'], ['--max-steer-rate']),
    (['--example', 'flat', '--param', 'normal=0,0,0'], ['normal', 'non-zero']),
    (['--example', 'flat', '--param', 'point=1e7,0,0'], ['point', '1e+06']),
    (['--example', 'sphere', '--param', 'radius=1e300'], ['radius', '1e+300', '1e+06']),
    (['--example', 'flat', '--surface-tolerance', '-1'], ['surface_tolerance', '-1']),
    (['--surface', 'implicit', '--param', 'phi=1/(x-x)', *IMPLICIT_POSE], ['phi', 'not finite']),
    (['--surface', 'implicit', '--param', 'phi=x**(10**10)+y**2+z**2-1', *IMPLICIT_POSE],
     ['phi', 'exponent']),
    (['--surface', 'implicit', '--param', 'phi=9**9**9*x+y+z', *IMPLICIT_POSE],
     ['phi', 'exponent']),
    (['--surface', 'implicit', '--param', 'phi=sin(x', *IMPLICIT_POSE], ['phi']),
    (['--example', 'nowhere'], ['nowhere.yaml']),
])
def test_extreme_input_exits_2_with_one_line(args, words):
    test_invalid_input_exits_2_with_one_line(args, words)


def assert_finite_json(result):
    text = json.dumps(result, allow_nan=False)  # raises on NaN or infinity
    assert 'NaN' not in text and 'Infinity' not in text


def test_huge_plane_normal_is_normalised_and_reaches_the_goal():
    result = simulate_json('--example', 'flat', '--param', 'normal=0,0,1e300')
    assert_finite_json(result)
    assert result['surface']['normal'] == [0.0, 0.0, 1.0]
    assert_reached(result, (5.0, 10.0, 0.0), (1.0, 0.0, 0.0))


def test_implicit_with_abs_gives_a_finite_result():
    # Abs(x)**3 is C2; start and goal on the x > 0 side of the implicit unit "sphere".
    result = simulate_json('--surface', 'implicit', '--param', 'phi=Abs(x)**3+y**2+z**2-1',
                           '--start', '1', '0', '0', '0', '1', '0',
                           '--goal', '0.8', '0.4', '0.5727128425310541', '0', '0', '1')
    assert_finite_json(result)
    assert result['position_error'] < 1e-6 and result['heading_error'] < 1e-6


def test_implicit_with_the_kink_of_abs_ends_finite_or_with_one_line():
    done = simulate('--surface', 'implicit', '--param', 'phi=Abs(x)+y**2+z**2-1',
                    *IMPLICIT_POSE, '--json')
    if done.returncode == 0:
        assert_finite_json(json.loads(done.stdout))
    else:
        assert done.returncode == 2 and done.stdout == ''
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr


def test_the_json_writer_names_the_first_non_finite_number():
    from rolling_disk_ros.cli.simulate import first_non_finite
    assert first_non_finite({'a': [1.0, 2.0], 'b': {'c': 3}}) is None
    assert first_non_finite({'a': [1.0, math.nan]}) == "result['a'][1] = nan"
    assert first_non_finite({'a': 'inf', 'b': [[0.0, -math.inf]]}) == "result['b'][0][1] = -inf"
    assert first_non_finite([math.inf], 'x') == 'x[0] = inf'
