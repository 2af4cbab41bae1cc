"""How far a pose is from a goal pose, and whether the disk is at rest there."""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from rolling_disk_ros.core.model.dynamics import DiskState


@dataclass(frozen=True)
class GoalErrors:
    """
    Errors of a state with respect to a goal pose.

    Attributes
    ----------
    position : float
        |x - x_goal| [m].
    heading : float
        Angle between gamma and gamma_goal, atan2(|gamma x gamma_goal|, gamma . gamma_goal),
        in [0, pi] [rad].
    rolling_rate, steering_rate : float
        |w_r| and |w_s| [rad/s].

    """

    position: float
    heading: float
    rolling_rate: float
    steering_rate: float

    def within(self, position_tolerance: float, heading_tolerance: float,
               rate_tolerance: float) -> bool:
        """Whether every error is within its tolerance (m, rad, rad/s)."""
        return (self.position <= position_tolerance and self.heading <= heading_tolerance
                and max(self.rolling_rate, self.steering_rate) <= rate_tolerance)


def goal_errors(state: DiskState, goal_position: np.ndarray,
                goal_heading: np.ndarray) -> GoalErrors:
    """Position, heading and rate errors of ``state`` at a goal (shapes (3,), unit heading)."""
    gamma = np.asarray(state.heading, dtype=float)
    goal = np.asarray(goal_heading, dtype=float)
    heading = math.atan2(float(np.linalg.norm(np.cross(gamma, goal))), float(gamma @ goal))
    position = float(np.linalg.norm(np.asarray(state.position) - np.asarray(goal_position)))
    return GoalErrors(position, heading, abs(state.rolling_rate), abs(state.steering_rate))
