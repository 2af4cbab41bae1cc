"""
How the planner plans a goal's maneuvers: the paper's three phases, T fixed or the shortest.

A :class:`ManeuverPlanner` holds what every maneuver of a planner is planned with (the surface,
the disk, the path, T or the robot whose limits choose T); :meth:`ManeuverPlanner.planning`
returns the planning of one maneuver to be run later, on a worker thread: a goal's maneuvers
and the ``get_plan`` queries plan with it, so a query gives the plan the goal would execute.
With ``phase_time`` None, T is the shortest the robot's limits allow with the margin kept
(:func:`~rolling_disk_ros.core.feasibility.phase_time.shortest_feasible_phase_time`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, NamedTuple, Optional

import numpy as np

from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.feasibility.phase_time import shortest_feasible_phase_time
from rolling_disk_ros.core.model.integrator import load_general_integrator
from rolling_disk_ros.core.planning.maneuver import Plan, plan_maneuver
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface


class PlanOutcome(NamedTuple):
    """
    A maneuver planned.

    Attributes
    ----------
    plan : Plan
        The maneuver.
    tracker : Tracker or None
        Its tracker (feedback), else None.
    note : str
        A line for the log ('' for none): the T chosen, with phase_time auto.

    """

    plan: Plan
    tracker: Optional[Tracker]
    note: str


@dataclass(frozen=True, eq=False)
class ManeuverPlanner:
    """
    What the maneuvers are planned with.

    Attributes
    ----------
    surface, radius
        The surface M and the disk radius r [m].
    path : str
        ``geodesic`` or ``plane_section`` (:data:`~rolling_disk_ros.core.planning.maneuver.PATHS`).
    section_segments : int
        With ``plane_section``: commands per half of the rolling phase.
    phase_time : float or None
        T [s]; None: the shortest T ``robot`` allows.
    robot : RobotParameters or None
        With ``phase_time`` None, the robot whose limits choose T.
    phase_time_margin : float or None
        With ``phase_time`` None, the margin kept.

    """

    surface: Surface
    radius: float
    path: str
    section_segments: int
    phase_time: Optional[float]
    robot: Optional[RobotParameters] = None
    phase_time_margin: Optional[float] = None

    def planning(self, x0: np.ndarray, gamma0: np.ndarray, xf: np.ndarray,
                 gammaf: np.ndarray, tolerance: float, limits: MotionLimits,
                 direction: str = 'forward',
                 track: bool = False) -> Callable[[], PlanOutcome]:
        """
        Return the planning of a maneuver from (x0, gamma0) to (xf, gammaf), to be run later.

        ``tolerance`` is the largest distance of the poses from M that is projected [m];
        ``limits`` bound T with phase_time auto and the tracker's commands; ``track`` builds
        the plan's tracker too (it integrates the plan's reference, 0.1 to 0.4 s: off the
        executor, and so is the import of the integrator its ticks' predictions may need).
        """
        surface, radius, path, segments = (self.surface, self.radius, self.path,
                                           self.section_segments)
        robot, margin, phase_time = self.robot, self.phase_time_margin, self.phase_time

        def compute() -> PlanOutcome:
            if phase_time is not None:
                plan = plan_maneuver(surface, radius, x0, gamma0, xf, gammaf, phase_time,
                                     tolerance, path, segments, direction)
                note = ''
            else:
                chosen, plan, load = shortest_feasible_phase_time(
                    robot, surface, x0, gamma0, xf, gammaf, margin,
                    surface_tolerance=tolerance, path=path, section_segments=segments,
                    limits=limits, direction=direction)
                note = (f'phase_time auto: T = {chosen:.6g} s (margin '
                        f'{load.min_margin:.3g}, peak torques '
                        f'{load.peak_wheel_torque:.4g} / {load.peak_steer_torque:.4g} '
                        f'N m, magnet {load.peak_magnet_force:.4g} N)')
            tracker = None
            if track:
                tracker = Tracker(surface, radius, plan, limits=limits)
                load_general_integrator()
            return PlanOutcome(plan, tracker, note)
        return compute
