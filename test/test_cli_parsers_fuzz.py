"""
Fuzz of every ``rolling-disk`` verb's argument parser with hostile arguments: parse only.

Random argv built from each verb's own options (read from its parser), numbers of every kind
(nan, inf, 1e308, -0, huge integers, hex), ROS arguments and junk must end in a clean parse or
in SystemExit(2) with exactly one line on stderr, never in another exception. Nothing is run:
:func:`rolling_disk_ros.cli.main.parse_arguments` builds and applies the parser only, so no
node starts and no file is written.
"""

import argparse
import json
import math

from hypothesis import given, HealthCheck, settings, strategies as st
import pytest
from rolling_disk_ros.cli.main import main, parse_arguments, SUBCOMMANDS

#: Numbers and words that argument types must cope with.
VALUES = ('0', '-0', '1', '-1', '2.5', '1e308', '-1e308', '1e309', '1e-320', 'nan', 'NaN',
          'inf', '-inf', 'Infinity', '0x10', '1_000', '99999999999999999999999', '', ' ',
          'abc', 'x=1', 'radius=2', 'center=1,2,3', 'center=1,,3', 'normal=0,0,1e300',
          'phi=x**2+y**2+z**2-1', 'phi=9**9**9*x', '=', '==', ',', 'plane', 'sphere', 'torus',
          'implicit', 'flat', 'simulator', 'planner', 'command_bridge', 'mcap', 'sqlite3',
          '/tmp/nowhere', '../..', '\u00e9\u00e8', '\x00', '--', '-', '-x', '--ros-args', '-r',
          '__ns:=//bad', '-p', 'modle:=dynamic', '--params-file', '-h=1')


def options(verb):
    """Return the option strings of a verb's parser (built as ``rolling-disk VERB`` builds it)."""
    parser = argparse.ArgumentParser()
    module = __import__(f'rolling_disk_ros.cli.{SUBCOMMANDS[verb][0]}', fromlist=['x'])
    module.add_arguments(parser)
    return sorted({o for action in parser._actions for o in action.option_strings
                   if o not in ('-h', '--help')})


#: Valid positionals, put in front half the time for a verb whose parser rarely accepts
#: random words otherwise (three required numbers and no extra arguments).
POSITIONALS = {'plan': ['5', '10', '0']}


def argv_strategy(verb):
    words = st.sampled_from(options(verb) + list(VALUES))
    prefixes = st.sampled_from([[], POSITIONALS.get(verb, [])])
    return st.tuples(prefixes, st.lists(words, max_size=14)).map(
        lambda drawn: [verb] + drawn[0] + drawn[1])


@pytest.mark.parametrize('verb', sorted(SUBCOMMANDS))
def test_every_parser_parses_or_exits_2_with_one_line(verb, capsys):
    outcomes = {'parsed': 0, 'refused': 0}

    @settings(max_examples=150, derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
    @given(argv=argv_strategy(verb))
    def run(argv):
        capsys.readouterr()
        try:
            args = parse_arguments(argv)
        except SystemExit as stop:
            captured = capsys.readouterr()
            assert stop.code == 2, (argv, stop.code, captured)
            assert captured.out == ''
            lines = captured.err.splitlines()
            assert len(lines) == 1, (argv, captured.err)
            assert lines[0].startswith(f'rolling-disk {verb}: error: ') or \
                lines[0].startswith('rolling-disk: error: '), lines[0]
            outcomes['refused'] += 1
            return
        assert args.command == verb and callable(args.run)
        outcomes['parsed'] += 1

    run()
    # Both outcomes happened: the fuzz reached the parsers' accepting and refusing paths.
    assert outcomes['parsed'] > 0 and outcomes['refused'] > 0, outcomes


@pytest.mark.parametrize('argv', [
    [], ['--bogus'], ['nonsense'], ['simulate', '--phase-time'],
    ['simulate', '--start', '1', '2'], ['simulate', '--param', 'novalue'],
    ['simulate', '--param', 'r=nan'], ['simulate', '--surface', 'klein'],
    ['simulate', '--max-roll-rate', '-1'], ['goal', '1', '2'], ['goal', '1', '2', 'nan'],
    ['goal', '1', '2', '3', '--heading', '1e309', '0', '0'], ['node', 'teapot'],
    ['record'], ['analyze'], ['demo', '--rate', 'inf'],
])
def test_known_bad_command_lines_exit_2_with_one_line(argv, capsys):
    with pytest.raises(SystemExit) as stop:
        parse_arguments(argv)
    captured = capsys.readouterr()
    assert stop.value.code == 2
    assert captured.out == '' and len(captured.err.splitlines()) == 1, captured.err


#: Numbers for the run fuzz of ``simulate``: ordinary, at and beyond the documented ranges.
NUMBERS = ('0', '1', '-1', '0.5', '2', '10', '1e-3', '3600', '1e6', '-1e6', '2e6', '1e-300',
           '1e300', '1e308', 'nan', 'inf')


def simulate_argv():
    number = st.sampled_from(NUMBERS)
    pose = st.lists(number, min_size=6, max_size=6)
    parts = st.fixed_dictionaries({}, optional={
        'surface': st.sampled_from(['plane', 'sphere', 'cylinder', 'cone']),
        'param': st.sampled_from(['radius', 'center', 'normal', 'point', 'half_angle']).flatmap(
            lambda name: st.lists(number, min_size=1, max_size=3).map(
                lambda v: f'{name}={",".join(v)}')),
        'start': pose, 'goal': pose,
        'disk-radius': number, 'phase-time': number, 'surface-tolerance': number,
        'max-roll-rate': number})

    def build(chosen):
        argv = ['simulate', '--example', 'flat', '--json']
        for key, value in chosen.items():
            argv += [f'--{key}'] + (value if isinstance(value, list) else [value])
        return argv
    return parts.map(build)


def test_simulate_runs_end_finite_or_exit_2_with_one_line(capsys):
    """Parse and run ``simulate`` in-process: finite JSON and exit 0, or exit 2 and one line."""
    outcomes = {'finite': 0, 'refused': 0}

    @settings(max_examples=60, derandomize=True, database=None, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
    @given(argv=simulate_argv())
    def run(argv):
        capsys.readouterr()
        try:
            code = main(argv)
        except SystemExit as stop:
            code = stop.code
        captured = capsys.readouterr()
        if code == 0:
            result = json.loads(captured.out, parse_constant=lambda c: math.nan)
            text = json.dumps(result, allow_nan=False)
            assert 'NaN' not in text and captured.err == '', (argv, captured.err)
            outcomes['finite'] += 1
        else:
            assert code == 2, (argv, code, captured)
            assert captured.out == '' and len(captured.err.splitlines()) == 1, (argv, captured)
            outcomes['refused'] += 1

    run()
    assert outcomes['finite'] > 0 and outcomes['refused'] > 0, outcomes


def test_negative_numbers_with_exponents_are_numbers_not_options():
    args = parse_arguments(['simulate', '--goal', '-1e3', '-2.5E-1', '-.5', '-7', '1', '0',
                            '--phase-time', '2'])
    assert args.goal == [-1000.0, -0.25, -0.5, -7.0, 1.0, 0.0]
