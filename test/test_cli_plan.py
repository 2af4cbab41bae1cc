"""
``rolling-disk plan``: the paper's flat maneuver against its closed forms, and bad input.

With both resistances off (rolling_resistance_arm 0, contact_patch_radius 0) on a floor, the
loads are closed forms of the bang-bang profile (9), u = 4 angle / T^2: wheel torque
(I_a + m r^2) u1, steering torque I_s u2, magnet force SF m (r |u1| / mu + g . n) while rolling
(a floor: g . n = -g), and the margin 1 - |tau| / tau_max at the binding limit.
"""

import json
import math

import pytest
from rolling_disk_ros.cli.main import main

R, T, M, MU, SF, G = 0.2, 2.0, 1.0, 0.5, 1.25, 9.81
MAX_WHEEL, MAX_STEER, MAX_MAGNET = 6.0, 2.0, 60.0
ANGLES = (-math.atan2(1.0, 2.0), math.sqrt(125.0) / R, -math.atan2(2.0, 1.0))
#: Sums and products of the same numbers: to round-off.
CLOSE = 1e-9
FLOOR_FILE = """\
/**:
  ros__parameters:
    surface:
      kind: plane
      point: [0.0, 0.0, 0.0]
      normal: [0.0, 0.0, 1.0]
    disk_radius: 0.2
    initial_position: [0.0, 0.0, 0.0]
    initial_heading: [0.0, 1.0, 0.0]
    phase_time: 2.0
    mass: 1.0
    rolling_resistance_arm: 0.0
    contact_patch_radius: 0.0
"""


def run_plan(capsys, *argv):
    """Run ``rolling-disk plan argv``; return (exit code, stdout, stderr)."""
    code = main(['plan', *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_flat_example_against_the_closed_forms(capsys, tmp_path):
    params = tmp_path / 'floor.yaml'
    params.write_text(FLOOR_FILE)
    code, out, err = run_plan(capsys, '5', '10', '0', '--heading', '1', '0', '0',
                              '--params-file', str(params), '--json')
    assert code == 0, err
    result = json.loads(out)
    assert [p['kind'] for p in result['phases']] == ['steer', 'roll', 'steer']
    for phase, angle, start in zip(result['phases'], ANGLES, (0.0, T, 2 * T)):
        assert phase['angle'] == pytest.approx(angle, abs=CLOSE)
        assert phase['start'] == pytest.approx(start, abs=CLOSE)
        assert phase['peak_rate'] == pytest.approx(2 * angle / T, abs=CLOSE)
    assert result['duration'] == pytest.approx(3 * T, abs=CLOSE)
    assert result['path_length'] == pytest.approx(math.sqrt(125.0), abs=CLOSE)
    u1 = 4 * ANGLES[1] / T ** 2
    u2 = 4 * abs(ANGLES[2]) / T ** 2
    wheel = 1.5 * M * R * R * u1                 # I_a + m r^2 of a solid disk
    steer = 0.25 * M * R * R * u2                # I_s of a solid disk
    magnet = SF * M * (R * u1 / MU - G)
    assert result['peak_wheel_torque'] == pytest.approx(wheel, rel=CLOSE)
    assert result['peak_steer_torque'] == pytest.approx(steer, rel=CLOSE)
    assert result['peak_magnet_force'] == pytest.approx(magnet, rel=CLOSE)
    margin = min(1 - wheel / MAX_WHEEL, 1 - steer / MAX_STEER, 1 - magnet / MAX_MAGNET)
    assert result['min_margin'] == pytest.approx(margin, rel=CLOSE)
    assert result['refused'] is None
    # The text form says the same.
    code, out, _ = run_plan(capsys, '5', '10', '0', '--heading', '1', '0', '0',
                            '--params-file', str(params))
    assert code == 0
    assert 'duration 6 s, path length 11.180340 m' in out
    assert f'peak torques {wheel:.4g} / {steer:.4g} N m' in out
    assert f'smallest margin {margin:.3g}' in out


def test_phase_time_auto_keeps_the_margin_and_a_fast_plan_is_refused(capsys):
    code, out, err = run_plan(capsys, '1.41421356', '-1.41421356', '0', '--heading', '1', '1',
                              '0', '--example', 'sphere', '--phase-time', 'auto', '--json')
    assert code == 0, err
    result = json.loads(out)
    # The search stops within 0.1 % of T at the default margin 0.1.
    assert 0.1 <= result['min_margin'] <= 0.11
    assert result['phase_time'] < T
    # T = 0.2 s on the flat example: w_r* = 2 sqrt(125) / (T r) = 559 rad/s > max_roll_rate.
    code, out, err = run_plan(capsys, '5', '10', '0', '--example', 'flat', '--phase-time',
                              '0.2', '--json')
    assert code == 0, err
    result = json.loads(out)
    assert 'max_roll_rate' in result['refused'] and result['min_margin'] < 0.0


@pytest.mark.parametrize('argv, why', [
    (['5', '10', '3', '--example', 'flat'], 'off the plane'),
    (['5', '10', '0', '--example', 'nowhere'], 'no config nowhere.yaml'),
    (['5', '10', '0', '--example', 'flat', '--phase-time', 'soon'], "--phase-time 'soon'"),
    (['5', '10', '0', '--example', 'flat', '--phase-time', '-1'], "--phase-time '-1'"),
    (['5', '10', '0'], '--start X0 Y0 Z0 HX0 HY0 HZ0 is required'),
])
def test_bad_input_is_one_line_and_exit_2(capsys, argv, why):
    code, out, err = run_plan(capsys, *argv)
    assert code == 2 and out == ''
    assert len(err.strip().splitlines()) == 1 and err.startswith('rolling-disk plan: error: ')
    assert why in err
