"""The ``rolling-disk simulate`` contract: JSON results and one-line errors with exit code 2."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

SQRT2 = math.sqrt(2.0)


def simulate(*args: str) -> subprocess.CompletedProcess:
    """Run ``rolling-disk simulate ARGS`` in a fresh interpreter."""
    return subprocess.run([sys.executable, '-m', 'rolling_disk_ros.cli.main', 'simulate', *args],
                          capture_output=True, text=True, timeout=120)


def simulate_json(*args: str) -> dict:
    """Run with --json and return the parsed object, checking that stdout is one object."""
    done = simulate(*args, '--json')
    assert done.returncode == 0, done.stderr
    assert done.stdout.count('\n') == 1
    return json.loads(done.stdout)


def assert_reached(result: dict, goal_position, goal_heading) -> None:
    """Assert the issue's acceptance: 1e-9 m, 1e-9 rad, rates below 1e-9, residual below 1e-10."""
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
    # DESIGN.md section 3: atan2 angles of the paper's steps.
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
