"""
The report of a ``rolling-disk demo`` run, from its bag: metrics, figures, summary, verdict.

:func:`demo_metrics` analyzes the bag (:mod:`rolling_disk_ros.bags.analysis`), draws the
figures (:mod:`rolling_disk_ros.bags.figures`), measures the run against its plans
(:mod:`rolling_disk_ros.bags.plan_tracking`) and writes ``metrics.json``;
:func:`summary_lines` is the summary the demo prints; :func:`verdict` says whether the bag
confirms the goal. :func:`comparison_runs` and :func:`comparison_line` are ``--compare``'s.
"""

import json
import math
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Tuple

from rolling_disk_ros.bags.analysis import compute_metrics, load_run
from rolling_disk_ros.bags.figures import write_figures
from rolling_disk_ros.bags.plan_tracking import plan_tracking, PlanTracking, push_spans
from rolling_disk_ros.bags.reader import BagError, open_bag

#: The bag's last odometry must be this close to the goal [m] for the goal to count.
BAG_GOAL_TOLERANCE = 1e-3
#: With odometry noise (ground_truth in the bag), its last true pose must be this close [m]:
#: the planner judges the goal on the noisy odometry, and with 1 mm and 0.1 degree of noise the
#: closed loop keeps the true end within 3 mm (the noise scenario measured 0.06 to 1.1 mm).
TRUE_GOAL_TOLERANCE = 3e-3
#: The metrics file, in the run's directory.
METRICS_FILE = 'metrics.json'


def mm(value: Optional[float]) -> str:
    """Return a length [m] as ``'1.23 mm'`` (three significant digits), or ``'n/a'``."""
    return 'n/a' if value is None else f'{value * 1e3:.3g} mm'


def deg(value: Optional[float]) -> str:
    """Return an angle [degrees] as ``'1.23 deg'`` (three significant digits), or ``'n/a'``."""
    return 'n/a' if value is None else f'{value:.3g} deg'


def demo_metrics(bag_path: Path, out: Path, outcome: Optional[dict], scenario: Optional[str],
                 control: str) -> Tuple[Dict[str, object], List[Path]]:
    """
    Analyze the run's bag, draw its figures into ``out``, write ``out/metrics.json``.

    Parameters
    ----------
    bag_path : Path
        The run's bag.
    out : Path
        Where the figures and ``metrics.json`` go.
    outcome : dict or None
        The goal's final result (goal_result JSON; None: no outcome).
    scenario : str or None
        The scenario's name (None: an example).
    control : str
        The planner's control mode.

    Returns
    -------
    (dict, list of Path)
        The metrics as written, and the figures.

    Raises
    ------
    BagError
        If the bag cannot be read.

    """
    with open_bag(bag_path) as bag:
        run_data = load_run(bag)
        metrics = compute_metrics(run_data)
        metrics.update({'bag': str(bag_path), 'storage': bag.storage,
                        'bag_version': bag.version})
    figures = write_figures(run_data, out)
    metrics['figures'] = [str(p) for p in figures]
    metrics['outcome'] = outcome
    metrics['scenario'] = scenario
    metrics['control'] = control
    metrics['plan_tracking'] = plan_tracking_summary(bag_path)
    (out / METRICS_FILE).write_text(json.dumps(metrics, indent=2) + '\n', encoding='utf-8')
    return metrics, figures


def plan_tracking_summary(bag_path: Path) -> Optional[dict]:
    """Return the run against its plans, from the bag (None without a plan)."""
    try:
        with open_bag(bag_path) as bag:
            run = plan_tracking(bag)
    except BagError:
        return None
    forces = [f for _, f in run.disturbances if any(f)]
    return {'source': run.source, 'peak_position_m': run.peak_position_error,
            'peak_heading_rad': run.peak_heading_error,
            'final_position_m': run.final_position_error,
            'final_heading_rad': run.final_heading_error,
            'pushes': [{'start_s': a, 'end_s': b, 'force_n': [float(c) for c in f]}
                       for (a, b), f in zip(push_spans(run), forces)]}


def summary_lines(metrics: Dict[str, object], figures: Sequence[Path], outcome: Optional[dict],
                  bridge_note: str, out: Path) -> List[str]:
    """Return the demo's summary of a run: outcome, final and tracking errors, loads, bag."""
    status = outcome['status'] if outcome else 'no outcome'
    lines = [f'demo: goal {status}' + (f': {outcome["reason"]}' if outcome and
                                       outcome.get('reason') else '')]
    lines.append(f'  final position error {mm(metrics["position_error_m"])}, heading error '
                 f'{deg(metrics["heading_error_deg"])} (last odometry in the bag vs the goal)')
    if metrics['true_position_error_m'] is not None:
        lines.append(f'  true final error {mm(metrics["true_position_error_m"])}, heading error '
                     f'{deg(math.degrees(metrics["true_heading_error_rad"]))} (last '
                     'ground_truth in the bag vs the goal)')
    against = metrics['plan_tracking']
    if against is not None:
        lines.append(f'  against the plan (from the bag, on {against["source"]}): peak tracking '
                     f'error {mm(against["peak_position_m"])}, '
                     f'{deg(math.degrees(against["peak_heading_rad"]))}'
                     + ''.join(f'; push ({", ".join(f"{c:.3g}" for c in p["force_n"])}) N from '
                               f't = {p["start_s"]:.3f} to {p["end_s"]:.3f} s'
                               for p in against['pushes']))
    tracking = metrics['tracking_error']
    if tracking is not None:
        final = tracking['final']
        lines.append(f'  tracking error: max {mm(tracking["max_position_m"])}, '
                     f'{deg(math.degrees(tracking["max_heading_rad"]))}; final '
                     f'{mm(math.hypot(final["along_m"], final["cross_m"]))}'
                     f', {deg(math.degrees(final["heading_rad"]))}')
    residuals = metrics['residuals']
    if residuals is not None:
        lines.append(f'  largest distance from the surface {residuals["max_distance_m"]:.2e} m, '
                     f'|gamma.n| {residuals["max_heading_normal"]:.2e}')
    torques = ', '.join(f'{k} {v:.3g} N m' for k, v in metrics['peak_torques'].items()
                        if v is not None)
    lines.append(f'  peak torques: {torques or "n/a"}' + (f' ({bridge_note})'
                                                          if bridge_note else ''))
    margin = metrics['min_adhesion_margin']
    lines.append(f'  smallest adhesion margin: {"n/a" if margin is None else f"{margin:.3g}"}')
    if metrics['contact_events'] is not None:
        lines.append(f'  contact: {metrics["slip_events"]} slip events; '
                     + ', '.join(f'{e["mode"]} at {e["time"]:.3f} s'
                                 for e in metrics['contact_events'][:8]))
    messages = sum(info['count'] for info in metrics['topics'].values())
    lines.append(f'  bag: {metrics["bag"]} ({metrics["storage"]}, metadata version '
                 f'{metrics["bag_version"]}, {messages} messages, '
                 f'{metrics["odometry_samples"]} odometry)')
    lines.append(f'  figures: {", ".join(p.name for p in figures)} in {out}; {METRICS_FILE}')
    return lines


def verdict(metrics: Dict[str, object], outcome: Optional[dict]) -> Tuple[bool, str]:
    """
    Return whether the run reached its goal, and why not ('' if it did, or it has no outcome).

    Reached: the goal SUCCEEDED and the bag agrees, its last ``ground_truth`` within
    :data:`TRUE_GOAL_TOLERANCE` of the goal where it has one (odometry noise), else its last
    odometry within :data:`BAG_GOAL_TOLERANCE`.
    """
    if not (outcome and outcome['status'] == 'SUCCEEDED'):
        return False, ''
    true = metrics['true_position_error_m']
    if true is not None:
        if true > TRUE_GOAL_TOLERANCE:
            return False, (f'demo: the true end (the last ground_truth in the bag) is {mm(true)} '
                           f'from the goal, more than {mm(TRUE_GOAL_TOLERANCE)}')
        return True, ''
    error = metrics['position_error_m']
    if error is None or error > BAG_GOAL_TOLERANCE:
        return False, (f'demo: the bag disagrees: its last odometry is {mm(error)} from the '
                       f'goal (more than {mm(BAG_GOAL_TOLERANCE)}); the recording missed the end')
    return True, ''


def comparison_runs(bags: Dict[str, Path]) -> Dict[str, PlanTracking]:
    """Return each control mode's run against its plans, labelled ``open loop``, ...."""
    runs = {}
    for control, bag in bags.items():
        with open_bag(bag) as opened:
            runs[control.replace('_', ' ')] = plan_tracking(opened)
    return runs


def comparison_line(figure: Path, runs: Dict[str, PlanTracking]) -> str:
    """Return the line that names the comparison figure with each run's errors."""
    return f'demo: comparison figure {figure}: ' + '; '.join(
        f'{label} final {mm(run.final_position_error)}, '
        f'{deg(math.degrees(run.final_heading_error))}, peak tracking error '
        f'{mm(run.peak_position_error)}' for label, run in runs.items())
