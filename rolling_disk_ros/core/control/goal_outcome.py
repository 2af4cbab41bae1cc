"""
What a goal's life is made of: its record, its statuses, its settings, the actions it asks for.

:class:`~rolling_disk_ros.core.control.goal_life.GoalLife` takes events and returns
:data:`Action` values, plain NamedTuples that the planner node turns into messages (and the
tests read). :func:`judge_at_rest` is the one success rule, for the node and the offline
loops alike.

The success metric is :func:`rolling_disk_ros.core.planning.goal_errors.goal_errors`: the
Euclidean distance |x - x_goal| [m] and the angle between gamma and gamma_goal [rad], in
[0, pi], the numbers the planner publishes in goal_result; the goal tolerances
(``goal_position_tolerance``, ``goal_heading_tolerance``) bound them. It keeps every published
number as it was; the geodesic, body-frame errors
(:func:`~rolling_disk_ros.core.planning.tracking_errors.tracking_error`) agree with it on a
plane and to far below the tolerances within them on the configs' surfaces (the chord falls
short of the geodesic by s^3 kappa^2 / 24: 4e-11 m for 1 cm on a sphere of radius 2 m), and
they remain the tracking errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import enum
import math
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple, Union

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.control.feedback_loop import FeedbackLoop
from rolling_disk_ros.core.control.goal_planning import PlanOutcome
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.command_timeline import Command
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.goal_errors import goal_errors, GoalErrors
from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.planning.tracking_errors import TrackingError

#: The values of the planner's ``control`` parameter.
FEEDBACK = 'feedback'
OPEN_LOOP = 'open_loop'
CONTROLS = (FEEDBACK, OPEN_LOOP)


class Status(enum.IntEnum):
    """A goal's status: the values of action_msgs/GoalStatus."""

    EXECUTING = 2
    SUCCEEDED = 4
    CANCELED = 5
    ABORTED = 6


@dataclass(frozen=True)
class GoalTolerances:
    """
    Largest errors of success, each >= 0 (``rate`` may be inf: rest not judged).

    Attributes
    ----------
    position : float
        |x - x_goal| [m].
    heading : float
        The angle between gamma and gamma_goal [rad].
    rate : float
        |w_r| and |w_s| [rad/s].

    """

    position: float
    heading: float
    rate: float

    def __post_init__(self) -> None:
        """Validate: position and heading finite and >= 0, rate >= 0."""
        for name, value, finite in (('position_tolerance', self.position, True),
                                    ('heading_tolerance', self.heading, True),
                                    ('rate_tolerance', self.rate, False)):
            if not (value >= 0.0 and (math.isfinite(value) or not finite)):
                raise InvalidParameterError(name, value, 'a finite number >= 0' if finite
                                            else 'a number >= 0')

    def met(self, errors: GoalErrors) -> bool:
        """Whether every error is within its tolerance."""
        return errors.within(self.position, self.heading, self.rate)

    @property
    def outside(self) -> str:
        """Return the reason of an end outside the tolerances."""
        return (f'ended outside the goal tolerances ({self.position:g} m, {self.heading:g} '
                f'rad, {self.rate:g} rad/s)')


@dataclass(frozen=True)
class GoalSettings:
    """
    The planner's settings a goal's life reads (they may change while the planner runs).

    Attributes
    ----------
    tolerances : GoalTolerances
        Of SUCCEEDED; the rate one also counts as at rest (to start, and to succeed).
    surface_tolerance : float
        Largest distance of a goal from M that is projected, not rejected [m].
    odom_timeout : float
        Abort when odometry stops for this long [s, steady clock].
    settle_ns, lead_ns : int
        Margin after the last phase before the end check; wall-clock margin from publishing
        commands to the first taking effect, scaled by the real-time factor [ns].
    brake_deceleration : float
        Largest |u1|, |u2| of a braking [rad/s^2].
    limits : MotionLimits
        The motion limits.
    horizon_ns : int
        How far ahead commands may be stamped [ns] (command_horizon).
    control_lead_ns, control_settle_ns : int
        Feedback: lead of the ticks [ns, sim time]; how long the loop goes on after the plan.
    max_corrections : int
        Feedback: most corrections.

    """

    tolerances: GoalTolerances
    surface_tolerance: float
    odom_timeout: float
    settle_ns: int
    lead_ns: int
    brake_deceleration: float
    limits: MotionLimits
    horizon_ns: int
    control_lead_ns: int
    control_settle_ns: int
    max_corrections: int


@dataclass(eq=False)
class Goal:
    """One goal and where it is in its life: waiting for rest, executing, finished."""

    uuid: bytes
    stamp_ns: int
    position: np.ndarray
    heading: np.ndarray
    received_wall_ns: int
    status: int = Status.EXECUTING
    plan: Optional[Plan] = None
    start_ns: int = 0
    end_ns: int = 0
    commands: List[Command] = field(default_factory=list)
    rest_after_ns: int = 0
    brakings: int = 0
    planning: bool = False
    tracker: Optional[Tracker] = None
    loop: Optional[FeedbackLoop] = None
    corrections: int = 0
    peak_position_error: float = 0.0
    peak_heading_error: float = 0.0
    last_error: Optional[TrackingError] = None

    @property
    def id_hex(self) -> str:
        """Return the goal id as 32 hex digits."""
        return self.uuid.hex()


# -- actions ---------------------------------------------------------------------------------

class SendCommands(NamedTuple):
    """Publish these timed commands on cmd_accel, in order."""

    commands: Tuple[Command, ...]


class AnnounceUntil(NamedTuple):
    """Publish cmd_accel_until: more commands follow until ``stamp_ns`` [ns] (feedback)."""

    stamp_ns: int


class RequestPlan(NamedTuple):
    """Run ``compute`` off the executor; hand its outcome (or failure) back to the goal life."""

    goal: Goal
    compute: Callable[[], PlanOutcome]


class PublishPlan(NamedTuple):
    """Publish the goal's plan (path, trajectory, markers), starting at ``start_ns`` [ns]."""

    goal: Goal
    plan: Plan
    start_ns: int


class PublishResult(NamedTuple):
    """Publish goal_result: the goal's fields, ``reason`` and ``extra``."""

    goal: Goal
    reason: str
    extra: Dict[str, object]


class PublishStatus(NamedTuple):
    """Publish goal_status: (uuid, stamp [ns], status) of the most recent goals."""

    goals: Tuple[Tuple[bytes, int, int], ...]


class PublishTrackingError(NamedTuple):
    """Publish the tracking error of the tick at ``stamp_ns`` [ns] (feedback)."""

    error: TrackingError
    stamp_ns: int


class Log(NamedTuple):
    """A log line: level ``info``, ``warning`` or ``error``; ``throttle`` its key ('' none)."""

    level: str
    text: str
    throttle: str = ''


Action = Union[SendCommands, AnnounceUntil, RequestPlan, PublishPlan, PublishResult,
               PublishStatus, PublishTrackingError, Log]


# -- the success rule ------------------------------------------------------------------------

class Verdict(NamedTuple):
    """
    What a disk at rest means for its goal.

    Attributes
    ----------
    status : Status or None
        SUCCEEDED, ABORTED, or None: plan correction ``corrections + 1``.
    reason : str
        Why.
    errors : GoalErrors
        The errors judged.

    """

    status: Optional[Status]
    reason: str
    errors: GoalErrors


def judge_at_rest(state: DiskState, goal_position: np.ndarray, goal_heading: np.ndarray,
                  tolerances: GoalTolerances, corrections: int,
                  max_corrections: int) -> Verdict:
    """
    Succeed within the tolerances, else correct while corrections are left, else abort.

    Parameters
    ----------
    state : DiskState
        The disk at rest (its rates are judged against ``tolerances.rate``: ``math.inf`` for
        a caller that does not measure rest).
    goal_position, goal_heading : ndarray, shape (3,)
        The goal pose.
    tolerances : GoalTolerances
        Of success.
    corrections, max_corrections : int
        Corrections made so far, and at most (0: none, as in open loop).

    """
    errors = goal_errors(state, goal_position, goal_heading)
    if tolerances.met(errors):
        return Verdict(Status.SUCCEEDED, 'reached the goal', errors)
    if corrections >= max_corrections:
        return Verdict(Status.ABORTED, tolerances.outside + (
            f' after {corrections} corrections' if corrections else ''), errors)
    return Verdict(None, tolerances.outside, errors)


def result_errors(goal: Goal, feedback: bool, errors: Optional[GoalErrors],
                  state: Optional[DiskState]) -> Dict[str, object]:
    """Return the goal_result fields of the end errors and, in feedback, of tracking."""
    extra: Dict[str, object] = {}
    if errors is not None and state is not None:
        extra = {'position_error': errors.position, 'heading_error': errors.heading,
                 'heading_error_deg': math.degrees(errors.heading),
                 'rolling_rate': state.rolling_rate, 'steering_rate': state.steering_rate,
                 'final_position': state.position.tolist(),
                 'final_heading': state.heading.tolist()}
    if feedback:
        extra['control'] = FEEDBACK
        extra['corrections'] = goal.corrections
        extra['peak_tracking_error'] = {'position': goal.peak_position_error,
                                        'heading': goal.peak_heading_error}
        error = goal.last_error
        if error is not None:
            extra['last_tracking_error'] = {'along': error.along, 'cross': error.cross,
                                            'position': error.position,
                                            'heading': error.heading}
    return extra
