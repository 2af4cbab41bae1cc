"""
Plan feasibility: a whole plan run through the bridge's torque law, and ``phase_time: auto``.

:func:`plan_load` evaluates the torques and the magnet force of
:mod:`rolling_disk_ros.core.robot.torque_law` along a sampled plan (peaks and the least margin, the
smallest unused fraction of the magnet and torque limits); :func:`shortest_feasible_phase_time`
searches the shortest phase time whose plan keeps a given margin and stays within the planner's
motion limits, by time scaling one integrated plan (see its docstring for why bisection is
sound); :func:`motion_limited_phase_time` is the closed-form bound the motion limits set.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InfeasiblePlanError
from rolling_disk_ros.core.base.limits import MotionLimits, peak_rates
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.model.integrator import simulate, Trajectory
from rolling_disk_ros.core.planning.maneuver import PHASE_TIME_RANGE, Plan, plan_maneuver, \
    SURFACE_TOLERANCE
from rolling_disk_ros.core.planning.plane_section import ROLL_SUBSEGMENTS
from rolling_disk_ros.core.robot.parameters import check_number, RobotParameters
from rolling_disk_ros.core.robot.torque_law import contact_normal_force, holding_force, \
    limit_margin, required_magnet_force, rolling_torque, steering_torque
from rolling_disk_ros.core.surfaces import Surface

#: Samples per phase when a plan is run through the model (switch instants are always sampled).
SAMPLES_PER_PHASE = 200
#: Default smallest margin (unused fraction of every limit) that ``phase_time: auto`` keeps.
DEFAULT_PLAN_MARGIN = 0.1
#: The auto phase time is found to this relative precision.
PHASE_TIME_TOLERANCE = 1e-3
#: Doublings / halvings of the phase time tried while bracketing the shortest feasible one.
MAX_BRACKET_STEPS = 40
#: Geometric check points above the bisected phase time that must be feasible as well.
CHECK_POINTS = 16
#: Relative amount the motion-limited phase time is lengthened by, so that its plan passes
#: check_plan's ``value <= limit`` despite the round-off (a few ulps) of its rates.
MOTION_LIMIT_SLACK = 1e-9


@dataclass(frozen=True)
class PlanLoad:
    """
    Peak loads of a plan run through the actuation model.

    Attributes
    ----------
    phase_time : float
        The plan's phase time T [s] (0.0 for the static evaluation).
    peak_wheel_torque, peak_steer_torque : float
        Largest |tau_roll| and |tau_steer| demanded [N m].
    peak_magnet_force : float
        Largest max(F_req, F_hold, 0) [N] (what the plan needs, before the cap).
    min_margin : float
        Smallest margin over the plan (negative: infeasible somewhere).
    min_margin_time : float
        Time of the smallest margin since the plan's start [s].
    min_margin_position : tuple of float
        Contact point there [m].
    samples : int
        Number of (state, command) pairs evaluated.

    """

    phase_time: float
    peak_wheel_torque: float
    peak_steer_torque: float
    peak_magnet_force: float
    min_margin: float
    min_margin_time: float
    min_margin_position: Tuple[float, float, float]
    samples: int

    @property
    def feasible(self) -> bool:
        """Whether every sample of the plan is within every limit."""
        return self.min_margin >= 0.0


def _sample(surface: Surface, robot: RobotParameters, plan: Plan,
            samples_per_phase: int) -> Trajectory:
    step = plan.duration / (max(len(plan.phases), 1) * samples_per_phase)
    return simulate(surface, robot.disk_radius, plan.start, plan.segments, sample_time=step)


@dataclass(frozen=True, eq=False)
class _Samples:
    """A sampled plan as arrays, each sample twice: with the input before and after it."""

    times: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    headings: np.ndarray
    curvatures: np.ndarray
    rates: np.ndarray
    inputs: np.ndarray
    turn: np.ndarray


def _samples(surface: Surface, robot: RobotParameters, trajectory: Trajectory) -> _Samples:
    normals, curvatures = [], []
    for x, gamma in zip(trajectory.positions, trajectory.headings):
        n, shape = surface.normal_and_shape_operator(x)
        normals.append(n)
        curvatures.append(float(gamma @ shape @ gamma))
    normals = np.array(normals)
    before = np.vstack((trajectory.inputs[:1], trajectory.inputs[:-1]))
    # v w_s sigma at speed-up 1 (it scales with the square of the speed-up).
    turn = (robot.disk_radius * trajectory.rates[:, 0] * trajectory.rates[:, 1])[:, None] \
        * np.cross(normals, trajectory.headings)

    def twice(a: np.ndarray) -> np.ndarray:
        return np.concatenate((a, a))

    return _Samples(twice(trajectory.times), twice(trajectory.positions), twice(normals),
                    twice(trajectory.headings), twice(np.array(curvatures)),
                    twice(trajectory.rates), np.concatenate((before, trajectory.inputs)),
                    twice(turn))


def _load(robot: RobotParameters, samples: _Samples, speedup: float,
          phase_time: float) -> PlanLoad:
    """
    Evaluate the sampled plan run ``speedup`` times faster (rates x k, inputs x k^2).

    At every sample both the input before and after it are evaluated, so that the switch
    instants of the bang-bang profile, where the loads jump, are covered exactly. These are the
    model functions :func:`actuate` uses, on arrays: the demand, before scaling or clamping.
    """
    k2 = speedup * speedup
    w_r, w_s = speedup * samples.rates[:, 0], speedup * samples.rates[:, 1]
    u1, u2 = k2 * samples.inputs[:, 0], k2 * samples.inputs[:, 1]
    speed = robot.disk_radius * w_r
    n, kappa = samples.normals, samples.curvatures
    a_t = (robot.disk_radius * u1)[:, None] * samples.headings + k2 * samples.turn
    required = required_magnet_force(robot, n, a_t, speed, kappa)
    need = np.maximum(np.maximum(required, holding_force(robot, n)), 0.0)
    contact = contact_normal_force(robot, n, speed, kappa,
                                   np.minimum(need, robot.max_magnet_force))
    wheel = rolling_torque(robot, samples.headings, u1, w_r, contact)
    steer = steering_torque(robot, u2, w_s, contact)
    margin = limit_margin(robot, need, wheel, steer)
    i = int(np.argmin(margin))
    return PlanLoad(float(phase_time), float(np.max(np.abs(wheel))),
                    float(np.max(np.abs(steer))), float(np.max(need)), float(margin[i]),
                    float(samples.times[i]) / speedup if speedup else 0.0,
                    tuple(float(c) for c in samples.positions[i]), int(margin.size))


def plan_load(robot: RobotParameters, surface: Surface, plan: Plan,
              samples_per_phase: int = SAMPLES_PER_PHASE) -> PlanLoad:
    """
    Run a whole plan through :func:`actuate`: peak torques, peak magnet force, least margin.

    The plan is integrated with :func:`~rolling_disk_ros.core.model.integrator.simulate` and
    sampled ``samples_per_phase`` times per phase plus at every switch, where both the input before
    and after the switch are evaluated. On a plane every load is piecewise monotone between those
    instants, so its peaks are exact; on curved surfaces they are exact to the sampling.
    """
    trajectory = _sample(surface, robot, plan, samples_per_phase)
    phase_time = plan.phases[0].duration if plan.phases else 0.0
    return _load(robot, _samples(surface, robot, trajectory), 1.0, phase_time)


def motion_limited_phase_time(segments: Sequence[Segment], phase_time: float,
                              limits: MotionLimits) -> Tuple[float, str]:
    """
    Shortest phase time [s] whose plan stays within ``limits``, from the plan at ``phase_time``.

    Profile (9) (:func:`~rolling_disk_ros.core.base.profiles.bang_bang`) moves a phase's angle
    theta (the rolling angle L / r, or the heading angle of a turn in place) at phase time T with a
    rate triangle peaking at w* = 2 |theta| / T and accelerations +-2 w* / T = +-4 |theta| / T^2.
    So :func:`~rolling_disk_ros.core.base.limits.check_plan` passes exactly when, for every phase,

        T >= 2 |theta| / max_rate,    T >= 2 sqrt(|theta| / max_acceleration)

    (max_rate: max_roll_rate for the roll, max_steer_rate for a turn); the largest of these
    bounds is T_min. On a 'plane_section' path the roll steers as well (w_s = kappa_g v, short
    segments): its peak w_s and |u2| scale with 1 / T and 1 / T^2 too (the time scaling of
    :func:`shortest_feasible_phase_time`), so in general, from the plan at any T0 with peak
    rates w_r0, w_s0 and peak acceleration u0,

        T_min = T0 max(w_r0 / max_roll_rate, w_s0 / max_steer_rate, sqrt(u0 / max_acceleration)),

    which for the bang-bang phases is the closed form above. It is lengthened by
    :data:`MOTION_LIMIT_SLACK`.

    Parameters
    ----------
    segments : sequence of Segment
        The plan's profile at ``phase_time``, started at rest.
    phase_time : float
        Its phase time T0 [s], > 0.
    limits : MotionLimits
        The planner's rate and acceleration limits.

    Returns
    -------
    (T_min, name) : float, str
        The bound [s] (0.0 for an empty profile) and the limit that sets it ('max_roll_rate',
        'max_steer_rate' or 'max_acceleration').

    """
    peak_r, peak_s = peak_rates(segments)
    peak_u = max((max(abs(s.u1), abs(s.u2)) for s in segments), default=0.0)
    bounds = {'max_roll_rate': peak_r / limits.max_roll_rate,
              'max_steer_rate': peak_s / limits.max_steer_rate,
              'max_acceleration': math.sqrt(peak_u / limits.max_acceleration)}
    name = max(bounds, key=bounds.get)
    return phase_time * bounds[name] * (1.0 + MOTION_LIMIT_SLACK), name


def shortest_feasible_phase_time(
        robot: RobotParameters, surface: Surface, start_position: np.ndarray,
        start_heading: np.ndarray, goal_position: np.ndarray, goal_heading: np.ndarray,
        margin: float = DEFAULT_PLAN_MARGIN, initial_phase_time: float = 2.0,
        surface_tolerance: float = SURFACE_TOLERANCE,
        samples_per_phase: int = SAMPLES_PER_PHASE,
        path: str = 'geodesic',
        section_segments: int = ROLL_SUBSEGMENTS,
        limits: Optional[MotionLimits] = None,
        direction: str = 'forward') -> Tuple[float, Plan, PlanLoad]:
    """
    Find the shortest phase time T whose plan keeps ``margin`` and stays within the motion limits.

    The plan must keep at least ``margin`` on every limit of the robot and need no more than
    ``limits`` allow (the planner refuses such a plan): T >= T_min, the closed-form bound of
    :func:`motion_limited_phase_time` (peak rates scale with 1 / T, accelerations with 1 / T^2).
    Both sets of feasible T are intervals [T*, infinity) (below), so the answer is the larger of
    T* and T_min; the search treats T < T_min as infeasible and tries T_min itself as soon as it
    brackets it.

    Time scaling: the plan for phase time T is the plan for T0 run k = T0 / T times faster. Its
    path and headings at the normalised time t / T do not depend on T ((4)-(5) are homogeneous of
    degree one in the rates), rates scale by k and accelerations by k^2. So the plan is
    integrated once and evaluated for every candidate T, and the static case (k = 0: the robot
    at rest at every point of the path) is the limit T -> infinity.

    What is searched, and why bisection is sound: with c = k^2, the magnet requirement at every
    sample is |c A - g_t| / mu + g . n + c V kappa_n, convex in c, and so is its maximum over the
    plan; the inertial and gravity torques c U - m r (g . gamma) are affine in c, their
    magnitudes convex. A convex function below a bound at c = 0 stays below it on an interval
    [0, c*]: the feasible T form [T*, infinity). Only the two resistance terms (proportional to
    the contact force, with the smooth sign) break exact convexity, so the search guards itself:
    it brackets T* by halving / doubling from ``initial_phase_time``, bisects on log T to
    ``PHASE_TIME_TOLERANCE``, then checks ``CHECK_POINTS`` geometric points between the result
    and the largest phase time checked, and bisects again above any that fails.

    Parameters
    ----------
    robot : RobotParameters
        The robot (its ``disk_radius`` is the planner's r).
    surface : Surface
        The surface M.
    start_position, start_heading, goal_position, goal_heading : array_like, shape (3,)
        As for :func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver`.
    margin : float
        Smallest unused fraction of every limit to keep, in [0, 1).
    initial_phase_time : float
        Where the bracketing starts [s], > 0.
    surface_tolerance : float
        As for :func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver`.
    samples_per_phase : int
        As for :func:`plan_load`.
    path, section_segments
        As for :func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver` (the time scaling
        holds for either path: w_s = kappa_g v scales with the rates).
    limits : MotionLimits, optional
        The planner's rate and acceleration limits (default: its defaults).
    direction : str
        As for :func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver` (the choice does not
        depend on T).

    Returns
    -------
    (T, plan, load) : float, Plan, PlanLoad
        The phase time [s], its plan and its loads (``load.min_margin >= margin``; the plan
        passes :func:`~rolling_disk_ros.core.base.limits.check_plan` with ``limits``).

    Raises
    ------
    InvalidParameterError
        ``margin`` outside [0, 1) or a non-positive ``initial_phase_time``.
    InfeasiblePlanError
        No phase time can work: at rest somewhere on the path the robot already needs more than
        the limits allow (for instance a magnet too weak to hold it, or a wheel motor too weak to
        hold it against gravity), or the motion limits need a phase time beyond
        :data:`~rolling_disk_ros.core.planning.maneuver.PHASE_TIME_RANGE`. The message says where
        and what.
    PlanningError
        An invalid start or goal pose.

    """
    margin = check_number('margin', margin, 'a number in [0, 1)', lambda v: 0.0 <= v < 1.0)
    t0 = check_number('initial_phase_time', initial_phase_time, 'a finite number > 0 s',
                      lambda v: v > 0.0)

    def make(phase_time: float) -> Plan:
        return plan_maneuver(surface, robot.disk_radius, start_position, start_heading,
                             goal_position, goal_heading, phase_time, surface_tolerance, path,
                             section_segments, direction)

    plan = make(t0)
    if not plan.phases:
        return t0, plan, plan_load(robot, surface, plan, samples_per_phase)
    samples = _samples(surface, robot, _sample(surface, robot, plan, samples_per_phase))
    t_min, binding = motion_limited_phase_time(plan.segments, t0, limits or MotionLimits())

    def load(phase_time: float) -> PlanLoad:
        return _load(robot, samples, t0 / phase_time if phase_time else 0.0, phase_time)

    def ok(phase_time: float) -> bool:
        return phase_time >= t_min and load(phase_time).min_margin >= margin

    static = _load(robot, samples, 0.0, 0.0)
    if static.min_margin < margin:
        raise InfeasiblePlanError(static_reason(robot, static, margin))
    shortest, longest = PHASE_TIME_RANGE
    if t_min > longest:
        raise InfeasiblePlanError(motion_reason(t_min, binding))
    hi = t0
    steps = 0
    while not ok(hi):
        hi *= 2.0
        steps += 1
        if steps > MAX_BRACKET_STEPS or hi > longest:
            hi = min(hi, longest)
            if ok(hi):
                break
            raise InfeasiblePlanError(f'no phase time up to {hi:g} s keeps a margin of {margin:g}')
    top = hi
    lo = hi / 2.0
    while ok(lo):
        hi, lo = lo, lo / 2.0
        steps += 1
        if steps > 2 * MAX_BRACKET_STEPS:
            break
    floor = max(shortest, t_min)
    if lo < floor:
        # A move short enough for less than the planner's shortest phase time takes that one;
        # one the motion limits bind takes T_min if the robot's limits allow it there.
        hi, lo = (floor, floor) if ok(floor) else (hi, floor)
    for _ in range(MAX_BRACKET_STEPS):
        while hi / lo - 1.0 > PHASE_TIME_TOLERANCE:
            mid = math.sqrt(lo * hi)
            if ok(mid):
                hi = mid
            else:
                lo = mid
        failing = [t for t in np.geomspace(hi, top, CHECK_POINTS)[1:] if not ok(t)]
        if not failing:
            break
        lo = max(failing)
        hi = min(t for t in np.geomspace(hi, top, CHECK_POINTS) if t > lo)
    return hi, make(hi), load(hi)


def motion_reason(t_min: float, binding: str) -> str:
    """Say that the motion limits need a phase time ``t_min`` [s] beyond the planner's range."""
    return (f'no phase time up to {PHASE_TIME_RANGE[1]:g} s stays within the motion limits: '
            f'{binding} needs a phase time of at least {t_min:.6g} s')


def static_reason(robot: RobotParameters, static: PlanLoad, margin: float) -> str:
    """Say why no phase time can keep ``margin``, from the loads ``static`` at rest (k = 0)."""
    where = ', '.join(f'{c:.6g}' for c in static.min_margin_position)
    keep = 1.0 - margin
    if static.peak_magnet_force > keep * robot.max_magnet_force:
        return (f'no phase time can be feasible: at rest at ({where}) holding the robot needs a '
                f'magnet force of {static.peak_magnet_force:.6g} N (safety_factor '
                f'{robot.safety_factor:g}, friction_coefficient {robot.friction_coefficient:g}), '
                f'more than {keep:g} x max_magnet_force = '
                f'{keep * robot.max_magnet_force:.6g} N')
    if static.peak_wheel_torque > keep * robot.max_wheel_torque:
        return (f'no phase time can be feasible: at rest at ({where}) holding the robot against '
                f'gravity needs a wheel torque of {static.peak_wheel_torque:.6g} N m, more than '
                f'{keep:g} x max_wheel_torque = {keep * robot.max_wheel_torque:.6g} N m')
    return (f'no phase time can be feasible: at rest at ({where}) the margin is only '
            f'{static.min_margin:.6g} < {margin:g}')
