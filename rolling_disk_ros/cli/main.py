"""
Entry point of ``rolling-disk``: dispatch to the subcommand modules.

Each subcommand lives in ``rolling_disk_ros.cli.<name>`` and provides
``add_arguments(parser)`` and ``run(args) -> int``. Modules are imported only when their
subcommand runs, so ``rolling-disk simulate`` works without ROS installed.
"""

import argparse
import importlib
import re
import sys
from typing import List, NoReturn, Optional

#: Subcommand name -> (module, one-line help).
SUBCOMMANDS = {
    'simulate': ('simulate', 'simulate a maneuver offline, without a ROS graph'),
    'node': ('node', 'start a node (simulator, planner, command_bridge) as ros2 run does'),
    'goal': ('goal', 'publish a goal pose on goal_pose and optionally wait for the outcome'),
    'plan': ('plan', 'plan a goal offline: phases, duration, path length, peak loads'),
    'reach': ('reach', 'map the goals the robot can reach: shortest phase time, adhesion margin'),
    'record': ('record', 'record topics into a rosbag2 bag (MCAP)'),
    'analyze': ('analyze', 'figures and metrics from a bag'),
    'demo': ('demo', 'run the paper maneuver through the live graph, with bag and figures'),
}


#: Negative numbers, with exponents too: argparse before Python 3.13 takes '-1e3' for an option.
NEGATIVE_NUMBER = re.compile(r'^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$')


class OneLineErrorParser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line on stderr with exit code 2."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str) -> NoReturn:
        """Print ``<prog>: error: <message>`` and exit 2."""
        self.exit(2, f'{self.prog}: error: {message}\n')


def parse_arguments(argv: List[str]) -> argparse.Namespace:
    """
    Parse ``rolling-disk`` arguments; ``args.run(args)`` then runs the subcommand.

    Only the chosen subcommand's module is imported; nothing starts (no node, no file).
    A usage error prints one line on stderr and raises SystemExit(2).
    """
    parser = OneLineErrorParser(
        prog='rolling-disk',
        description='Rolling disk on a smooth surface (Rehan and Reyhanoglu, IEEE L-CSS 2018).')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND',
                                parser_class=OneLineErrorParser)
    sub.required = True
    # argparse needs every subparser before parsing; build only the one asked for, and
    # list the others with their help (cheap: no module import).
    chosen = next((a for a in argv if not a.startswith('-')), None)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        sub_parser = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = importlib.import_module(f'rolling_disk_ros.cli.{module_name}')
            module.add_arguments(sub_parser)
            sub_parser.set_defaults(run=module.run)
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, 'accepts_extra', False):
        parser.error(f'unrecognized arguments: {" ".join(extra)}')
    args.extra = extra
    return args


def main(argv: Optional[List[str]] = None) -> int:
    """Run ``rolling-disk`` with ``argv`` (default: sys.argv[1:]); return the exit code."""
    args = parse_arguments(sys.argv[1:] if argv is None else argv)
    return int(args.run(args))


if __name__ == '__main__':
    sys.exit(main())
