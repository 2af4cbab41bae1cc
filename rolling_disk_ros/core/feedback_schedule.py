"""
One tick of the planner's feedback mode: timed commands from the latest odometry.

The planner node measures the state on ``odom`` at the odometry's stamp, but its commands take
effect later (``control_lead_time`` on): :func:`feedback_commands` predicts the state at the
tick's time under the commands already sent (:func:`~rolling_disk_ros.core.schedule.predict`,
the nominal model (4)-(7)), asks the :class:`~rolling_disk_ros.core.tracking.Tracker` for the
commands of the period that starts there (:meth:`Tracker.timed_commands`, the plan's own
switches at their exact instants), and returns them stamped in nanoseconds. On the nominal
model the prediction is exact and the corrections vanish, so the disk follows the open loop.
"""

from dataclasses import dataclass
from typing import List, Sequence

from rolling_disk_ros.core.dynamics import DiskState
from rolling_disk_ros.core.schedule import Command, predict
from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.core.tracking import Tracker
from rolling_disk_ros.core.tracking_errors import TrackingError
from rolling_disk_ros.core.units import NS_PER_S


@dataclass(frozen=True)
class FeedbackTick:
    """
    The outcome of one control tick.

    Attributes
    ----------
    commands : list of (stamp [ns], u1, u2 [rad/s^2])
        In time order, the first at the tick's time; each holds until the next.
    error : TrackingError
        The tracking error (along, cross [m], heading [rad]) of the predicted state at the
        tick's time against the plan's reference.
    state : DiskState
        The predicted state at the tick's time.

    """

    commands: List[Command]
    error: TrackingError
    state: DiskState


def feedback_commands(tracker: Tracker, surface: Surface, radius: float, state: DiskState,
                      state_ns: int, sent: Sequence[Command], start_ns: int, tick_ns: int,
                      period_ns: int) -> FeedbackTick:
    """
    Return the feedback commands for [tick_ns, tick_ns + period_ns).

    Parameters
    ----------
    tracker : Tracker
        The tracker of the plan being executed.
    surface, radius
        The surface M and the disk radius r [m].
    state : DiskState
        The latest measured state, at ``state_ns`` [ns].
    state_ns : int
        Its stamp [ns], at or before ``tick_ns``.
    sent : sequence of (stamp [ns], u1, u2)
        The commands sent so far that may act between ``state_ns`` and ``tick_ns``.
    start_ns : int
        The plan's start [ns] (its time 0).
    tick_ns : int
        When the first returned command takes effect [ns].
    period_ns : int
        Time to the next tick [ns], > 0.

    Raises
    ------
    ValueError
        ``tick_ns`` before ``state_ns``, a non-positive period, or a non-finite state (the
        tracker's check).

    """
    if tick_ns < state_ns:
        raise ValueError(f'the tick ({tick_ns} ns) is before the state ({state_ns} ns)')
    if period_ns <= 0:
        raise ValueError(f'the control period must be > 0 ns, got {period_ns}')
    predicted = predict(surface, radius, state, state_ns, sent, tick_ns)
    timed, error = tracker.timed_commands((tick_ns - start_ns) / NS_PER_S, predicted,
                                          period_ns / NS_PER_S)
    # The tick keeps its exact stamp; a switch gets the stamp plan_commands gives it.
    commands = [(tick_ns, timed[0][1], timed[0][2])]
    commands += [(start_ns + round(t * NS_PER_S), u1, u2) for t, u1, u2 in timed[1:]]
    return FeedbackTick(commands, error, predicted)
