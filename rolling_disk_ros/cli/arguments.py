"""
Argument types shared by the ``rolling-disk`` subcommands.

Each raises ``argparse.ArgumentTypeError`` with a message naming the value, which argparse turns
into one line on stderr and exit code 2.
"""

import argparse
import math
from typing import Tuple


def finite_float(text: str) -> float:
    """Argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not a number: {text!r}') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'not a finite number: {text!r}')
    return value


def parameter_assignment(text: str) -> Tuple[str, object]:
    """Argparse type for ``NAME=VALUE``: a number, comma-separated numbers, or text."""
    name, sep, raw = text.partition('=')
    if not sep or not name:
        raise argparse.ArgumentTypeError(f'expected NAME=VALUE, got {text!r}')
    try:
        numbers = [float(part) for part in raw.split(',')]
    except ValueError:
        return name.strip(), raw
    if not all(math.isfinite(v) for v in numbers):
        raise argparse.ArgumentTypeError(f'{name}: not finite: {raw!r}')
    return name.strip(), numbers[0] if len(numbers) == 1 else numbers


def positive_float(text: str) -> float:
    """Argparse type: a finite float > 0."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'not a positive number: {text!r}')
    return value


def add_goal_pose_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the goal pose: positionals X Y Z and either --heading HX HY HZ or --yaw DEG."""
    for axis in 'xyz':
        parser.add_argument(axis, type=finite_float, metavar=axis.upper(),
                            help=f'goal contact point {axis} [m] in the odom frame')
    heading = parser.add_mutually_exclusive_group()
    heading.add_argument('--heading', nargs=3, type=finite_float, metavar=('HX', 'HY', 'HZ'),
                         help='goal heading (the pose x axis); projected onto the tangent plane')
    heading.add_argument('--yaw', type=finite_float, metavar='DEG',
                         help='goal heading (cos yaw, sin yaw, 0), projected onto the tangent '
                              'plane (default 0: +x)')
