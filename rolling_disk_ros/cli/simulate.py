r"""
``rolling-disk simulate``: plan and integrate a maneuver offline, without a ROS graph.

Examples::

    rolling-disk simulate --example sphere --json
    rolling-disk simulate --surface sphere --param radius=2 --param center=0,0,1 \\
        --start 0 0 3 1 0 0 --goal 0 0 -1 0 1 0
    rolling-disk simulate --example flat --model dynamic --json

With ``--model dynamic`` the plan is carried out by the command bridge's torque law and magnet
setpoint driving the dynamic model (stick, slip, lift-off; docs/dynamics.md) instead of the
kinematic model (4)-(7).

Every input is checked against its documented range (README, "Simulate offline"): an invalid
one, a plan beyond the motion limits or a result that is not finite ends with exit code 2, one
line on stderr and nothing on stdout.
"""

import argparse
from dataclasses import dataclass, field
import json
import math
import sys
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from rolling_disk_ros.cli.arguments import finite_float, parameter_assignment, positive_float
from rolling_disk_ros.cli.summary import phase_lines, surface_text
from rolling_disk_ros.config_files import config_path, read_parameters
from rolling_disk_ros.core.base.limits import check_plan, DEFAULT_MAX_ACCELERATION, \
    DEFAULT_MAX_ROLL_RATE, DEFAULT_MAX_STEER_RATE, MotionLimits
from rolling_disk_ros.core.model.dynamics import max_invariant_residual
from rolling_disk_ros.core.model.integrator import simulate
from rolling_disk_ros.core.offline.bridge_loop import DEFAULT_MAGNET_LOOKAHEAD, run_with_bridge
from rolling_disk_ros.core.planning.maneuver import PATHS, Plan, plan_maneuver, SURFACE_TOLERANCE
from rolling_disk_ros.core.robot.parameter_specs import robot_from_values
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import make_surface, Surface, surface_kinds

DEFAULT_DISK_RADIUS = 0.2
DEFAULT_PHASE_TIME = 2.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``simulate``."""
    parser.add_argument('--example', help='load a paper example from config/<EXAMPLE>.yaml '
                        '(flat, sphere, ...); other flags override its values')
    parser.add_argument('--surface', choices=surface_kinds(), help='surface kind')
    parser.add_argument('--param', type=parameter_assignment, action='append', default=[],
                        metavar='NAME=VALUE',
                        help='surface parameter, repeatable; vectors as comma-separated numbers')
    pose = ('X', 'Y', 'Z', 'HX', 'HY', 'HZ')
    parser.add_argument('--start', type=finite_float, nargs=6, metavar=pose,
                        help='start position [m] and heading (need not be unit)')
    parser.add_argument('--goal', type=finite_float, nargs=6, metavar=pose,
                        help='goal position [m] and heading (need not be unit)')
    parser.add_argument('--disk-radius', type=finite_float,
                        help=f'disk radius r [m] (default {DEFAULT_DISK_RADIUS})')
    parser.add_argument('--phase-time', type=finite_float,
                        help=f'length T of each phase [s] (default {DEFAULT_PHASE_TIME})')
    parser.add_argument('--surface-tolerance', type=finite_float, default=SURFACE_TOLERANCE,
                        help='largest distance of the goal from the surface that is projected '
                        '[m] (default %(default)s)')
    parser.add_argument('--no-closed-forms', action='store_true',
                        help='integrate every segment with projected Runge-Kutta, even where the '
                        'motion has a closed form')
    parser.add_argument('--path', choices=PATHS, default='geodesic',
                        help='rolling path: the shortest geodesic (no steering while rolling) '
                        'or the plane section of the paper (steering w_s = kappa_g v while '
                        'rolling, in short segments); default %(default)s')
    parser.add_argument('--max-roll-rate', type=positive_float, default=DEFAULT_MAX_ROLL_RATE,
                        help='largest |w_r| the plan may reach [rad/s] (default %(default)s)')
    parser.add_argument('--max-steer-rate', type=positive_float,
                        default=DEFAULT_MAX_STEER_RATE,
                        help='largest |w_s| the plan may reach [rad/s] (default %(default)s)')
    parser.add_argument('--max-acceleration', type=positive_float,
                        default=DEFAULT_MAX_ACCELERATION,
                        help='largest |u1|, |u2| of the plan [rad/s^2] (default %(default)s)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    add_dynamic_arguments(parser)


#: Values of ``--model``.
MODELS = ('kinematic', 'dynamic')
#: The bridge's default publish_rate [Hz]: its outputs are held this long.
DEFAULT_CONTROL_RATE = 100.0


def add_dynamic_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``simulate --model dynamic``."""
    parser.add_argument('--model', choices=MODELS, default='kinematic',
                        help='kinematic: the model (4)-(7) of the paper; dynamic: the torques '
                        'and magnet of the bridge drive the stick-slip-lift-off model; '
                        'default %(default)s')
    parser.add_argument('--robot-param', type=parameter_assignment, action='append',
                        default=[], metavar='NAME=VALUE',
                        help='with --model dynamic: a robot parameter of the command bridge '
                        '(mass, friction_coefficient, gravity, ...; docs/command_bridge.md), '
                        'over those of the example file; repeatable')
    parser.add_argument('--plant-param', type=parameter_assignment, action='append',
                        default=[], metavar='NAME=VALUE',
                        help='with --model dynamic: the simulated robot differs from the '
                        'bridge in this parameter (e.g. magnet_gain=14 for a weaker '
                        'magnet); repeatable')
    parser.add_argument('--control-rate', type=positive_float, default=DEFAULT_CONTROL_RATE,
                        help='with --model dynamic: the output rate of the bridge [Hz] (default '
                        '%(default)s, its publish_rate)')
    parser.add_argument('--magnet-lookahead', type=finite_float,
                        default=DEFAULT_MAGNET_LOOKAHEAD,
                        help='with --model dynamic: magnet_lookahead of the bridge [s] '
                        '(default %(default)s)')
    parser.add_argument('--bridge-lead', type=finite_float, default=0.0,
                        help='with --model dynamic: the bridge computes its torques for the '
                        'state this far ahead [s]; half the control period holds them right '
                        'to second order (default %(default)s: the state as measured)')


class UsageError(ValueError):
    """A missing or inconsistent combination of options."""


@dataclass
class Settings:
    """What one simulation needs, after merging the example file and the flags."""

    surface: str = 'plane'
    surface_params: Dict[str, object] = field(default_factory=dict)
    start: List[float] = field(default_factory=list)
    goal: List[float] = field(default_factory=list)
    disk_radius: float = DEFAULT_DISK_RADIUS
    phase_time: float = DEFAULT_PHASE_TIME
    robot_params: Dict[str, object] = field(default_factory=dict)


def _settings(args: argparse.Namespace) -> Settings:
    """Merge the example file (if any) with the flags; flags win."""
    settings = Settings()
    if args.example:
        values = read_parameters(config_path(args.example))
        settings = Settings(
            surface=str(values.get('surface.kind', 'plane')),
            surface_params={k.split('.', 1)[1]: v for k, v in values.items()
                            if k.startswith('surface.') and k != 'surface.kind'},
            start=list(values.get('initial_position', [])) + list(
                values.get('initial_heading', [])),
            goal=list(values.get('example.goal_position', [])) + list(
                values.get('example.goal_heading', [])),
            disk_radius=float(values.get('disk_radius', DEFAULT_DISK_RADIUS)),
            phase_time=float(values.get('phase_time', DEFAULT_PHASE_TIME)),
            robot_params={k: v for k, v in values.items() if '.' not in k})
    if args.surface and args.surface != settings.surface:
        settings.surface, settings.surface_params = args.surface, {}
    settings.surface_params.update(dict(args.param))
    for key in ('start', 'goal', 'disk_radius', 'phase_time'):
        if getattr(args, key) is not None:
            setattr(settings, key, getattr(args, key))
    for key in ('start', 'goal'):
        if len(getattr(settings, key)) != 6:
            raise UsageError(f'--{key} X Y Z HX HY HZ is required (or --example)')
    return settings


def _angle_between(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


def _plan_summary(plan: Plan, phase_ends: List[Dict[str, Any]],
                  final: Any) -> Dict[str, Any]:
    """Return the JSON fields both models share: the plan, its phases, the final errors."""
    return {
        'start_position': plan.start.position.tolist(),
        'start_heading': plan.start.heading.tolist(),
        'goal_position': plan.goal_position.tolist(),
        'goal_heading': plan.goal_heading.tolist(),
        'path_length': plan.path.length,
        'path_method': plan.path.method,
        'duration': plan.duration,
        'phases': [{'kind': p.kind, 'start': p.start, 'duration': p.duration,
                    'angle': p.angle, 'peak_rate': p.peak_rate, 'end': e}
                   for p, e in zip(plan.phases, phase_ends)],
        'final_position': final.position.tolist(),
        'final_heading': final.heading.tolist(),
        'final_rates': [final.rolling_rate, final.steering_rate],
        'position_error': float(np.linalg.norm(final.position - plan.goal_position)),
        'heading_error': _angle_between(final.heading, plan.goal_heading),
    }


def run_simulation(surface: Surface, radius: float, start: Sequence[float],
                   goal: Sequence[float], phase_time: float, surface_tolerance: float,
                   closed_forms: bool, path: str = 'geodesic',
                   limits: Optional[MotionLimits] = None) -> Dict[str, Any]:
    """
    Plan, integrate and summarise one maneuver as a JSON-ready dict.

    Raises
    ------
    ValueError
        The domain errors of the core: InvalidParameterError for a value out of range,
        PlanningError for a pose that cannot be planned, PlanLimitError for a plan beyond
        ``limits`` (default :class:`MotionLimits`).

    """
    plan: Plan = plan_maneuver(surface, radius, np.array(start[:3]), np.array(start[3:]),
                               np.array(goal[:3]), np.array(goal[3:]), phase_time,
                               surface_tolerance, path)
    check_plan(plan.segments, limits or MotionLimits())
    trajectory = simulate(surface, radius, plan.start, plan.segments, closed_forms=closed_forms)
    final = trajectory.final
    phase_ends: List[Dict[str, Any]] = []
    for phase in plan.phases:
        i = int(np.argmin(np.abs(trajectory.times - (phase.start + phase.duration))))
        phase_ends.append({'time': float(trajectory.times[i]),
                           'position': trajectory.positions[i].tolist(),
                           'heading': trajectory.headings[i].tolist()})
    return {
        'surface': surface.describe(),
        'disk_radius': radius,
        'phase_time': phase_time,
        **_plan_summary(plan, phase_ends, final),
        'max_residual': trajectory.max_residual,
        'integration': 'closed forms where exact, else projected Runge-Kutta' if closed_forms
        else 'projected Runge-Kutta',
    }


def run_dynamic(surface: Surface, radius: float, start: Sequence[float],
                goal: Sequence[float], phase_time: float, surface_tolerance: float,
                path: str, robot: RobotParameters, plant: RobotParameters,
                control_period: float, magnet_lookahead: float,
                limits: Optional[MotionLimits] = None, lead: float = 0.0) -> Dict[str, Any]:
    """
    Plan, run through the bridge and the dynamic model, and summarise as a JSON-ready dict.

    Raises the domain errors of :func:`run_simulation`.
    """
    plan: Plan = plan_maneuver(surface, radius, np.array(start[:3]), np.array(start[3:]),
                               np.array(goal[:3]), np.array(goal[3:]), phase_time,
                               surface_tolerance, path)
    check_plan(plan.segments, limits or MotionLimits())
    run = run_with_bridge(surface, robot, plan, control_period, magnet_lookahead, plant, lead)
    final = run.final
    phase_ends: List[Dict[str, Any]] = []
    for phase in plan.phases:
        i = int(np.argmin(np.abs(run.times - (phase.start + phase.duration))))
        phase_ends.append({'time': float(run.times[i]),
                           'position': run.states[i].position.tolist(),
                           'heading': run.states[i].heading.tolist()})
    limits = [(rep.traction / rep.friction_limit) if rep.friction_limit > 0.0 else math.inf
              for rep in run.reports if rep.mode != 'detached']
    return {
        'model': 'dynamic',
        'surface': surface.describe(),
        'disk_radius': radius,
        'phase_time': phase_time,
        'control_period': control_period,
        'bridge_lead': lead,
        **_plan_summary(plan, phase_ends, final),
        'max_residual': max(max_invariant_residual(surface, s.position, s.heading)
                            for s in run.states),
        'contact_events': [{'time': t, 'mode': mode} for t, mode in run.events],
        'final_mode': final.mode,
        'final_slip_speed': float(np.linalg.norm(final.slip_velocity)),
        'max_slip_speed': max(rep.slip_speed for rep in run.reports),
        'min_normal_force': min(rep.normal_force for rep in run.reports),
        'max_traction_ratio': max(limits) if limits else 0.0,
        'peak_wheel_torque': float(np.max(np.abs(run.wheel_torques))),
        'peak_steer_torque': float(np.max(np.abs(run.steer_torques))),
        'peak_magnet_force': float(np.max(run.magnet_forces)),
        'integration': 'bridge torque law held over each control period, dynamic model by '
        'event-located projected RK4',
    }


def _summary(result: Dict[str, Any]) -> str:
    lines = [f"{surface_text(result['surface'])}, disk radius {result['disk_radius']} m, "
             f"T = {result['phase_time']} s, path {result['path_length']:.6f} m"]
    lines += phase_lines(result['phases'])
    fmt = '[' + ', '.join(['{:.9f}'] * 3) + ']'
    lines += [
        f"final position {fmt.format(*result['final_position'])}  "
        f"error {result['position_error']:.3g} m",
        f"final heading  {fmt.format(*result['final_heading'])}  "
        f"error {result['heading_error']:.3g} rad",
        'final rates    w_r {:.3g} rad/s, w_s {:.3g} rad/s'.format(
            *result['final_rates']),
        f"max invariant residual {result['max_residual']:.3g}",
    ]
    if result.get('model') == 'dynamic':
        events = ', '.join(f"{e['mode']} at {e['time']:.6f} s"
                           for e in result['contact_events']) or 'none'
        lines += [f"contact events: {events}; final mode {result['final_mode']}",
                  f"max slip speed {result['max_slip_speed']:.3g} m/s, least normal force "
                  f"{result['min_normal_force']:.4g} N, most traction / friction limit "
                  f"{result['max_traction_ratio']:.3g}"]
    return '\n'.join(lines)


def first_non_finite(value: object, where: str = 'result') -> Optional[str]:
    """
    Return where the first non-finite number of a JSON-ready value is, or None.

    ``where`` names the value; the answer reads like ``result['final_position'][0] = nan``.
    """
    if isinstance(value, float):
        return None if math.isfinite(value) else f'{where} = {value!r}'
    if isinstance(value, dict):
        items = ((f'{where}[{key!r}]', item) for key, item in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f'{where}[{i}]', item) for i, item in enumerate(value))
    else:
        return None
    return next((found for found in (first_non_finite(item, name) for name, item in items)
                 if found), None)


def _fail(message: str) -> int:
    print('rolling-disk simulate: error: ' + ' '.join(message.splitlines()), file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Run ``simulate``; exit 2 with one line on stderr for any invalid input or result."""
    try:
        settings = _settings(args)
        surface = make_surface(settings.surface, settings.surface_params)
        limits = MotionLimits(args.max_roll_rate, args.max_steer_rate, args.max_acceleration)
        # Over- and underflow that the input ranges do not exclude end in the finiteness check
        # below, not in warnings on stderr.
        with np.errstate(all='ignore'):
            if args.model == 'dynamic':
                robot = robot_from_values(settings.robot_params, settings.disk_radius,
                                          args.robot_param, '--robot-param')
                plant = robot_from_values(settings.robot_params, settings.disk_radius,
                                          list(args.robot_param) + list(args.plant_param),
                                          '--plant-param')
                result = run_dynamic(surface, settings.disk_radius, settings.start,
                                     settings.goal, settings.phase_time, args.surface_tolerance,
                                     args.path, robot, plant, 1.0 / args.control_rate,
                                     args.magnet_lookahead, limits, args.bridge_lead)
            else:
                result = run_simulation(surface, settings.disk_radius, settings.start,
                                        settings.goal, settings.phase_time,
                                        args.surface_tolerance, not args.no_closed_forms,
                                        args.path, limits)
    except (ValueError, TypeError, OSError) as error:
        # The core's domain errors are ValueErrors (core/base/errors.py); TypeError and OSError
        # come from a malformed or missing example file.
        return _fail(str(error))
    except ArithmeticError as error:
        return _fail(f'numerical failure ({type(error).__name__}: {error}); the inputs are '
                     'too extreme for this maneuver')
    bad = first_non_finite(result)
    if bad:
        return _fail(f'the simulation gave a non-finite number ({bad}); nothing is printed')
    print(json.dumps(result, allow_nan=False) if args.json else _summary(result))
    return 0
