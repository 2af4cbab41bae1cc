r"""
``rolling-disk analyze``: figures and metrics of a recorded run.

Examples::

    rolling-disk analyze run1                       # figures + metrics.json in run1_analysis/
    rolling-disk analyze run1 --out figs --json     # metrics as one JSON object on stdout
    rolling-disk analyze other.db3 --surface sphere --param radius=2

Reads MCAP or SQLite3 bags (``rolling-disk record``'s or ``ros2 bag record``'s). The surface
comes from the bag (topic surface_description, or metadata written by ``record``) unless
given here. A recording that was never closed (recorder killed) is recovered: every message of
its complete chunks, said on stderr. A missing, corrupt or foreign bag exits 2 with one line on
stderr.
"""

import argparse
import json
import math
from pathlib import Path
import sys

from rolling_disk_ros.cli.arguments import parameter_assignment
from rolling_disk_ros.cli.progress import progress_bar
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.surfaces import surface_kinds

#: Bags with fewer messages get no progress bar.
PROGRESS_MIN_MESSAGES = 20000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``analyze``."""
    parser.add_argument('bag', help='bag directory (or a single .mcap / .db3 file)')
    parser.add_argument('--out', help='directory for the PNG figures and metrics.json '
                        '(default: <BAG>_analysis next to the bag)')
    parser.add_argument('--json', action='store_true', help='print the metrics as JSON')
    parser.add_argument('--namespace', help='robot namespace, if the bag holds several')
    parser.add_argument('--surface', choices=surface_kinds(),
                        help='surface kind, overriding what the bag recorded')
    parser.add_argument('--param', type=parameter_assignment, action='append', default=[],
                        metavar='NAME=VALUE', help='surface parameter, repeatable')
    parser.add_argument('--params-file', help='ROS 2 parameter file with surface.* parameters')


def _fmt(value, unit: str, scale: float = 1.0, digits: int = 3) -> str:
    return 'n/a' if value is None else f'{value * scale:.{digits}g} {unit}'


def summary_lines(metrics: dict) -> list:
    """Return a short readable summary of the metrics, as lines."""
    lines = [f'namespace {metrics["namespace"]}, {metrics["odometry_samples"]} odometry '
             f'samples over {metrics["duration_s"]:.3f} s']
    if metrics['goal'] is not None:
        lines.append(f'final position error {_fmt(metrics["position_error_m"], "mm", 1e3)}, '
                     f'heading error {_fmt(metrics["heading_error_deg"], "deg")}')
    else:
        lines.append('no goal_pose in the bag: no final error')
    if metrics.get('true_position_error_m') is not None:
        lines.append(f'true final error (ground_truth) '
                     f'{_fmt(metrics["true_position_error_m"], "mm", 1e3)}, heading '
                     f'{_fmt(math.degrees(metrics["true_heading_error_rad"]), "deg")}')
    tracking = metrics.get('tracking_error')
    if tracking is not None:
        final = tracking['final']
        lines.append(f'tracking error ({tracking["samples"]} ticks): max '
                     f'{_fmt(tracking["max_position_m"], "mm", 1e3)}, '
                     f'{_fmt(math.degrees(tracking["max_heading_rad"]), "deg")}; final along '
                     f'{_fmt(final["along_m"], "mm", 1e3)}, cross '
                     f'{_fmt(final["cross_m"], "mm", 1e3)}, heading '
                     f'{_fmt(math.degrees(final["heading_rad"]), "deg")}')
    residuals = metrics['residuals']
    if residuals is None:
        lines.append('no surface known: no invariant residuals (use --surface/--param)')
    else:
        lines.append(f'largest distance from the {metrics["surface"]["kind"]} '
                     f'{_fmt(residuals["max_distance_m"], "m")}, |gamma.n| '
                     f'{_fmt(residuals["max_heading_normal"], "")}'.rstrip())
    torques = ', '.join(f'{name} {_fmt(value, "N m")}'
                        for name, value in metrics['peak_torques'].items())
    lines.append(f'peak torques: {torques or "n/a (no effort_controller/commands)"}')
    lines.append(f'smallest adhesion margin: {_fmt(metrics["min_adhesion_margin"], "")}'.rstrip())
    for name, info in metrics['topics'].items():
        rate = 'n/a' if info['rate_hz'] is None else f'{info["rate_hz"]:.1f} Hz'
        gap = 'n/a' if info['largest_gap_s'] is None else f'{info["largest_gap_s"] * 1e3:.1f} ms'
        lines.append(f'  {name}: {info["count"]} messages, {rate}, largest gap {gap}')
    return lines


def run(args: argparse.Namespace) -> int:
    """Analyze the bag; return 0, or 2 for a bad bag or bad arguments."""
    from rolling_disk_ros.bags.analysis import compute_metrics, load_run
    from rolling_disk_ros.bags.figures import write_figures
    from rolling_disk_ros.bags.reader import BagError, open_bag
    from rolling_disk_ros.bags.surface_json import surface_from_options

    try:
        surface = surface_from_options(args.surface, args.param, args.params_file)
    except (InvalidParameterError, OSError) as exc:
        print(f'rolling-disk analyze: {exc}', file=sys.stderr)
        return 2
    bag_path = Path(args.bag)
    out = Path(args.out) if args.out else bag_path.parent / f'{bag_path.name}_analysis'
    try:
        with open_bag(bag_path) as bag:
            if not bag.closed:
                what = (bag.recovery.describe() if bag.recovery is not None
                        else 'reading the messages its storage committed')
                print(f'rolling-disk analyze: {bag_path} was not closed (recorder killed?): '
                      f'{what}', file=sys.stderr)
            show = sys.stderr.isatty() and bag.message_count >= PROGRESS_MIN_MESSAGES
            run_data = load_run(bag, surface, args.namespace,
                                progress_bar('reading bag') if show else None)
            metrics = compute_metrics(run_data)
            metrics.update({'bag': str(bag_path), 'storage': bag.storage,
                            'bag_version': bag.version,
                            'recovered': None if bag.recovery is None else vars(bag.recovery)})
    except BagError as exc:
        print(f'rolling-disk analyze: {exc}', file=sys.stderr)
        return 2
    figures = write_figures(run_data, out)
    metrics['figures'] = [str(p) for p in figures]
    metrics_path = out / 'metrics.json'
    metrics_path.write_text(json.dumps(metrics, indent=2) + '\n', encoding='utf-8')
    if args.json:
        print(json.dumps(metrics))
    else:
        print('\n'.join(summary_lines(metrics)))
        print(f'wrote {metrics_path} and {len(figures)} figures in {out}')
    return 0
