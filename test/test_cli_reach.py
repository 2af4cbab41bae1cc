"""``rolling-disk reach``: its files, its JSON, and ``plan --phase-time auto`` agreeing."""

import csv
import json

import pytest
from rolling_disk_ros.cli.main import main
from rolling_disk_ros.core.feasibility.phase_time import PHASE_TIME_TOLERANCE

#: ``plan`` runs the scalar search, ``reach`` the arrays: both stop within PHASE_TIME_TOLERANCE
#: above the shortest T.
SAME_PHASE_TIME = 2.0 * PHASE_TIME_TOLERANCE
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'


def run(capsys, *argv):
    """Run ``rolling-disk argv``; return (exit code, stdout, stderr)."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_json_files_and_the_scalar_planner_agree(capsys, tmp_path):
    out = tmp_path / 'map'
    code, stdout, err = run(capsys, 'reach', '--example', 'sphere', '--grid', '4', '--out',
                            str(out), '--json')
    assert code == 0, err
    result = json.loads(stdout)
    assert result['goals'] == 16 and result['grid'] == [4, 4]
    assert result['surface'] == {'kind': 'sphere', 'radius': 2.0, 'center': [0.0, 0.0, 0.0]}
    assert sorted(result['files']) == sorted([str(out / 'reach.png'), str(out / 'reach.csv')])
    assert (out / 'reach.png').read_bytes()[:8] == PNG_SIGNATURE
    with open(out / 'reach.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == len(result['results']) == 16
    assert sum(row['reachable'] == 'True' for row in rows) == result['reachable'] > 0
    for row, entry in zip(rows, result['results']):
        assert (row['reason'] == '') == entry['reachable']
        if entry['reachable']:
            assert float(row['phase_time']) == entry['phase_time']
            assert float(row['duration']) == pytest.approx(
                entry['phases'] * entry['phase_time'])
        else:
            assert row['phase_time'] == '' and entry['reason']
    # One goal again, through the scalar planner: the same phase time.
    entry = next(e for e in result['results'] if e['reachable'] and e['phases'] > 0)
    code, stdout, err = run(capsys, 'plan', str(entry['x']), str(entry['y']), str(entry['z']),
                            '--heading', str(entry['heading_x']), str(entry['heading_y']),
                            str(entry['heading_z']), '--example', 'sphere', '--phase-time',
                            'auto', '--json')
    assert code == 0, err
    planned = json.loads(stdout)
    assert planned['phase_time'] == pytest.approx(entry['phase_time'], rel=SAME_PHASE_TIME)
    assert len(planned['phases']) == entry['phases']


def test_summary_and_progress_bar(capsys, tmp_path):
    # The tank (inside a cylinder) plans its geodesics goal by goal: with --progress the bar
    # is drawn on stderr even though it is not a terminal.
    code, stdout, err = run(capsys, 'reach', '--example', 'tank', '--grid', '3', '--out',
                            str(tmp_path), '--progress')
    assert code == 0, err
    assert 'reach: geodesics [' in err and '9/9' in err
    assert 'of 9 goals (3 x 3) reachable' in stdout
    assert str(tmp_path / 'reach.png') in stdout


@pytest.mark.parametrize('argv', [
    ['reach', '--example', 'flat', '--grid', '1'],
    ['reach', '--example', 'flat', '--extent', '-1'],
    ['reach', '--example', 'no_such_config'],
    ['reach', '--example', 'flat', '--start', '0', '0', '5', '1', '0', '0'],
    ['reach'],
])
def test_bad_input_exits_2_with_one_line(argv, capsys, tmp_path):
    try:
        code = main(argv + ['--out', str(tmp_path / 'out')])
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / 'out').exists()
