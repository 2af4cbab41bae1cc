"""
Reachability: ``phase_time: auto`` for many goals at once, on arrays of maneuvers.

For the maneuvers from one start pose to many goals
(:func:`~rolling_disk_ros.core.feasibility.maneuver_layout.plan_maneuvers`), :func:`reach` finds,
for all of them at once, the shortest phase time T whose plan keeps a margin on every limit of
the robot (the bridge's torque law, :mod:`rolling_disk_ros.core.robot.torque_law`) and stays
within the planner's motion limits (T >= T_min, the closed form of
:func:`~rolling_disk_ros.core.feasibility.phase_time.motion_limited_phase_time`:
T_min = max(2 L / (r max_roll_rate), 2 |a| / max_steer_rate, 2 sqrt(theta / max_acceleration))
over the roll L / r and the turns a, theta the largest angle), or why none does. It is the
search of
:func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time` (the same
brackets, bisection and check points, and the same time scaling: rates scale with 1 / T,
accelerations with 1 / T^2), run on every maneuver still searching at each step, with the plan's
loads evaluated where they peak instead of on an integrated trajectory
(:class:`~rolling_disk_ros.core.feasibility.maneuver_loads.ManeuverLoads`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from rolling_disk_ros.core.base.limits import DEFAULT_COMMAND_HORIZON, MotionLimits
from rolling_disk_ros.core.feasibility.maneuver_layout import Maneuvers
from rolling_disk_ros.core.feasibility.maneuver_loads import LIMITS, ManeuverLoads
from rolling_disk_ros.core.feasibility.phase_time import CHECK_POINTS, DEFAULT_PLAN_MARGIN, \
    MAX_BRACKET_STEPS, MOTION_LIMIT_SLACK, motion_reason, PHASE_TIME_TOLERANCE, PlanLoad, \
    static_reason
from rolling_disk_ros.core.planning.maneuver import PHASE_TIME_RANGE
from rolling_disk_ros.core.robot.parameters import check_number, RobotParameters
from rolling_disk_ros.core.robot.torque_law import holding_force
from rolling_disk_ros.core.surfaces import Surface

#: Maneuvers searched together (bounds the memory: about 10 kB each).
CHUNK = 4096


@dataclass(frozen=True, eq=False)
class Reach:
    """
    What :func:`reach` found for each of P maneuvers.

    Attributes
    ----------
    phase_time : ndarray, shape (P,)
        The shortest feasible T [s] (0 for a goal with nothing to do; NaN: unreachable).
    duration : ndarray, shape (P,)
        Phases x T [s] (NaN: unreachable).
    phases : ndarray of int, shape (P,)
        Number of phases of the plan.
    min_margin : ndarray, shape (P,)
        Smallest margin on every limit over the plan at ``phase_time`` (NaN: unreachable).
    adhesion_margin : ndarray, shape (P,)
        Smallest unused fraction of the magnet, 1 - F_need / F_max, over the plan at
        ``phase_time`` (NaN: unreachable).
    hold_margin : ndarray, shape (P,)
        The same at rest anywhere along the maneuver (T -> infinity); NaN without a maneuver.
    peak_magnet_force : ndarray, shape (P,)
        Largest magnet need over the plan at ``phase_time`` [N] (NaN: unreachable).
    limit : list of str
        The limit with the smallest margin (one of
        :data:`~rolling_disk_ros.core.feasibility.maneuver_loads.LIMITS`; '' when unreachable).
    reasons : list of str
        '' when reachable, else why not (one line).

    """

    phase_time: np.ndarray
    duration: np.ndarray
    phases: np.ndarray
    min_margin: np.ndarray
    adhesion_margin: np.ndarray
    hold_margin: np.ndarray
    peak_magnet_force: np.ndarray
    limit: List[str]
    reasons: List[str]

    @property
    def reachable(self) -> np.ndarray:
        """Boolean mask of the reachable goals, shape (P,)."""
        return np.array([not r for r in self.reasons], dtype=bool)


def reach(robot: RobotParameters, surface: Surface, maneuvers: Maneuvers,
          margin: float = DEFAULT_PLAN_MARGIN, initial_phase_time: float = 2.0,
          limits: Optional[MotionLimits] = None,
          command_horizon: float = DEFAULT_COMMAND_HORIZON) -> Reach:
    """
    Find the shortest feasible phase time of every maneuver, or why there is none.

    Parameters
    ----------
    robot : RobotParameters
        The robot (its ``disk_radius`` is the planner's r).
    surface : Surface
        The surface the maneuvers were laid out on.
    maneuvers : Maneuvers
        From :func:`~rolling_disk_ros.core.feasibility.maneuver_layout.plan_maneuvers`.
    margin : float
        Smallest unused fraction of every limit to keep, in [0, 1) (``phase_time_margin``).
    initial_phase_time : float
        Where the search's brackets start [s], > 0 (as
        :func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`).
    limits : MotionLimits, optional
        The planner's rate and acceleration limits, which the plan at the phase time found
        stays within (as ``phase_time: auto`` does). Default: the planner's defaults.
    command_horizon : float
        A plan longer than this [s] is unreachable (the planner refuses it).

    """
    margin = check_number('margin', margin, 'a number in [0, 1)', lambda v: 0.0 <= v < 1.0)
    t0 = check_number('initial_phase_time', initial_phase_time, 'a finite number > 0 s',
                      lambda v: v > 0.0)
    limits = limits or MotionLimits()
    count = len(maneuvers.reasons)
    reasons = list(maneuvers.reasons)
    phase_time, min_margin, adhesion, hold, peak = (np.full(count, np.nan) for _ in range(5))
    phases = np.zeros(count, dtype=int)
    limit = ['' for _ in range(count)]
    planned = np.flatnonzero([not r for r in reasons])
    for rows in np.array_split(planned, max(1, -(-len(planned) // CHUNK))):
        if not len(rows):
            continue
        loads = ManeuverLoads(robot, surface, maneuvers, rows)
        hold[rows] = 1.0 - loads.static_need / robot.max_magnet_force
        phases[rows] = loads.phases
        t_min, binding = _motion_limited(loads, robot.disk_radius, limits)
        found, status = _search(loads, margin, t0, t_min)
        for local in np.flatnonzero(status == _STATIC):
            reasons[rows[local]] = static_reason(robot, PlanLoad(
                0.0, float(loads.static_wheel[local]), 0.0, float(loads.static_need[local]),
                float(loads.static[local]), 0.0, tuple(loads.static_at[local].tolist()), 0),
                margin)
        for local in np.flatnonzero(status == _MOTION):
            reasons[rows[local]] = motion_reason(float(t_min[local]),
                                                 MOTION_LIMITS[int(binding[local])])
        for local in np.flatnonzero(status == _TOO_SLOW):
            reasons[rows[local]] = (f'no phase time up to {PHASE_TIME_RANGE[1]:g} s keeps a '
                                    f'margin of {margin:g}')
        index = np.flatnonzero(status == _FOUND)
        if len(index):
            chosen = rows[index]
            phase_time[chosen] = found[index]
            min_margin[chosen], adhesion[chosen], peak[chosen], which = \
                loads.evaluate(index, found[index])
            for i, w in zip(chosen, which):
                limit[i] = LIMITS[int(w)]
        # Nothing to do (the goal is the start pose): no plan, the robot rests where it is.
        idle = rows[status == _IDLE]
        peak[idle] = holding_force(robot, maneuvers.start_normal)
        phase_time[idle] = 0.0
        min_margin[idle] = adhesion[idle] = hold[idle] = \
            1.0 - peak[idle] / robot.max_magnet_force
    duration = phases * phase_time
    for i in np.flatnonzero(phases > 0):
        if not reasons[i]:
            reasons[i] = _refused(float(duration[i]), command_horizon)
    for i in np.flatnonzero([bool(r) for r in reasons]):
        phase_time[i] = duration[i] = min_margin[i] = adhesion[i] = peak[i] = np.nan
        limit[i] = ''
    return Reach(phase_time, duration, phases, min_margin, adhesion, hold, peak, limit, reasons)


_FOUND, _STATIC, _TOO_SLOW, _IDLE, _MOTION = 0, 1, 2, 3, 4
#: The motion limits, as :func:`_motion_limited` names the one that binds.
MOTION_LIMITS = ('max_roll_rate', 'max_steer_rate', 'max_acceleration')


def _motion_limited(loads: ManeuverLoads, radius: float,
                    limits: MotionLimits) -> Tuple[np.ndarray, np.ndarray]:
    """
    Closed-form T_min [s] of each maneuver and the index of its binding limit (shapes (q,)).

    Profile (9) peaks at w* = 2 theta / T with |u| = 4 theta / T^2 for a phase of angle theta
    (:func:`~rolling_disk_ros.core.feasibility.phase_time.motion_limited_phase_time`): the roll's
    angle is L / r, the turns' their steering angles.
    """
    roll = np.where(loads.rolling, loads.lengths / radius, 0.0)
    turn = np.where(loads.turning, loads.turn_angles, 0.0).max(axis=1)
    bounds = np.stack((2.0 * roll / limits.max_roll_rate, 2.0 * turn / limits.max_steer_rate,
                       2.0 * np.sqrt(np.maximum(roll, turn) / limits.max_acceleration)), axis=1)
    return bounds.max(axis=1) * (1.0 + MOTION_LIMIT_SLACK), np.argmax(bounds, axis=1)


def _search(loads: ManeuverLoads, margin: float, t0: float,
            t_min: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """
    Vectorised :func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`.

    ``t_min`` (shape (q,)) is each maneuver's motion-limited phase time [s]. Returns the phase
    times (shape (q,)) and a status per maneuver (found, statically infeasible, too slow even
    at the longest phase time, nothing to do, beyond the motion limits at every phase time).
    """
    count = len(loads.lengths)
    shortest, longest = PHASE_TIME_RANGE
    status = np.full(count, _FOUND)
    status[loads.phases == 0] = _IDLE
    status[(status == _FOUND) & (loads.static < margin)] = _STATIC
    status[(status == _FOUND) & (t_min > longest)] = _MOTION

    def ok(index: np.ndarray, times: np.ndarray) -> np.ndarray:
        return (times >= t_min[index]) & (loads.evaluate(index, times)[0] >= margin)

    hi = np.full(count, t0)
    steps = np.zeros(count, dtype=int)
    active = np.flatnonzero(status == _FOUND)
    todo = active[~ok(active, hi[active])]
    while len(todo):
        hi[todo] *= 2.0
        steps[todo] += 1
        over = (steps[todo] > MAX_BRACKET_STEPS) | (hi[todo] > longest)
        capped = todo[over]
        hi[capped] = np.minimum(hi[capped], longest)
        status[capped[~ok(capped, hi[capped])]] = _TOO_SLOW
        rest = todo[~over]
        todo = rest[~ok(rest, hi[rest])]
    active = np.flatnonzero(status == _FOUND)
    top = hi.copy()
    lo = hi / 2.0
    todo = active[ok(active, lo[active])]
    while len(todo):
        hi[todo], lo[todo] = lo[todo], lo[todo] / 2.0
        steps[todo] += 1
        todo = todo[steps[todo] <= 2 * MAX_BRACKET_STEPS]
        todo = todo[ok(todo, lo[todo])]
    # As the scalar search: T_min (or the shortest phase time) itself if it is feasible.
    floor = np.maximum(t_min, shortest)
    short = active[lo[active] < floor[active]]
    at_floor = short[ok(short, floor[short])]
    hi[at_floor] = floor[at_floor]
    lo[short] = floor[short]
    todo = active
    for _ in range(MAX_BRACKET_STEPS):
        bisect = todo
        while True:
            bisect = bisect[hi[bisect] / lo[bisect] - 1.0 > PHASE_TIME_TOLERANCE]
            if not len(bisect):
                break
            mid = np.sqrt(lo[bisect] * hi[bisect])
            good = ok(bisect, mid)
            hi[bisect[good]] = mid[good]
            lo[bisect[~good]] = mid[~good]
        if not len(todo):
            break
        grid = np.geomspace(hi[todo], top[todo], CHECK_POINTS, axis=1)
        good = ok(np.repeat(todo, CHECK_POINTS - 1), grid[:, 1:].reshape(-1)).reshape(
            len(todo), CHECK_POINTS - 1)
        failing = ~good.all(axis=1)
        again = todo[failing]
        worst = np.where(good[failing], -np.inf, grid[failing, 1:]).max(axis=1)
        lo[again] = worst
        hi[again] = np.where(grid[failing] > worst[:, None], grid[failing],
                             np.inf).min(axis=1)
        todo = again
    return hi, status


def _refused(duration: float, command_horizon: float) -> str:
    """Return the planner's refusal of a plan lasting ``duration`` [s] (command horizon), or ''."""
    if duration > command_horizon:
        return (f'the planner refuses it: the plan lasts {duration:.6g} s, more than '
                f'command_horizon = {command_horizon:g} s')
    return ''
