"""
Final correction: a new rest-to-rest maneuver when the disk comes to rest outside the goal.

Tracking cannot remove a cross-track error once the reference has stopped (see
:mod:`rolling_disk_ros.core.control.tracking`), and a big push or a slip can leave the disk
anywhere. So, with the disk at rest, the goal life
(:func:`rolling_disk_ros.core.control.goal_outcome.judge_at_rest`) compares its pose with the
goal (by :func:`~rolling_disk_ros.core.planning.goal_errors.goal_errors`, the one success metric
of the package: the distance to the goal and the angle between the headings, which the planner
node publishes) and
:func:`plan_correction` plans the paper's three-phase maneuver again from where the disk is,
rolling forwards or backwards, whichever turns less (``direction='shorter'`` of
:func:`~rolling_disk_ros.core.planning.maneuver.plan_maneuver`): a residual of a few mm behind the
disk is rolled back to, not reached by two half turns in place, which on a robot unlike its model
(heavier, more scrub) would leave a new heading error. The caller repeats this at most
``max_corrections`` times and reports each attempt.
"""

from __future__ import annotations

import numpy as np

from rolling_disk_ros.core.base.limits import check_plan, MotionLimits
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.goal_errors import goal_errors
from rolling_disk_ros.core.planning.maneuver import Plan, plan_maneuver
from rolling_disk_ros.core.surfaces import Surface


def correction_target(state: DiskState, goal_position: np.ndarray, goal_heading: np.ndarray,
                      position_tolerance: float) -> np.ndarray:
    """
    Return the position a correction from ``state`` aims at, shape (3,).

    The goal's, unless the disk already rests within ``position_tolerance`` [m] of it: then
    only the heading is out and the correction turns in place (pure u2), its own position.
    A three-phase maneuver to a goal a few micrometres away turns by up to 90 degrees and back
    around a roll of nothing, each turn leaving a new heading error on a robot unlike its
    model (docs/tracking.md, "Final correction").
    """
    if goal_errors(state, goal_position, goal_heading).position <= position_tolerance:
        return np.array(state.position, dtype=float)
    return np.asarray(goal_position, dtype=float)


def plan_correction(surface: Surface, radius: float, state: DiskState,
                    goal_position: np.ndarray, goal_heading: np.ndarray, phase_time: float,
                    limits: MotionLimits = MotionLimits(), path: str = 'geodesic',
                    direction: str = 'shorter', position_tolerance: float = 0.0) -> Plan:
    """
    Plan the rest-to-rest maneuver from the disk's pose to the goal.

    Parameters
    ----------
    surface, radius
        The surface M and the disk radius r [m].
    state : DiskState
        Where the disk is, at rest.
    goal_position, goal_heading : ndarray, shape (3,)
        The goal pose.
    phase_time : float
        T of each phase [s].
    limits : MotionLimits
        The plan is checked against them (:func:`check_plan`).
    path : str
        As for :func:`plan_maneuver`.
    direction : str
        As for :func:`plan_maneuver`; by default the rolling direction that turns less (the
        first turn is then at most 90 degrees plus half the heading error on the plane).
    position_tolerance : float
        Within this distance of the goal [m] the correction turns in place
        (:func:`correction_target`); 0: always to the goal's position.

    Raises
    ------
    PlanningError
        The planner's errors, or PlanLimitError if the maneuver needs more than ``limits``.

    """
    target = correction_target(state, goal_position, goal_heading, position_tolerance)
    plan = plan_maneuver(surface, radius, state.position, state.heading, target, goal_heading,
                         phase_time=phase_time, path=path, direction=direction)
    check_plan(plan.segments, limits)
    return plan
