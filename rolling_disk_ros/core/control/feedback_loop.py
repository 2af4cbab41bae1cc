"""
The feedback loop of one plan: which control ticks are due, and their commands.

The planner's ``control: feedback`` sends each control period's commands
(:func:`~rolling_disk_ros.core.control.feedback_schedule.feedback_commands`) ahead of time: at
each call, with the latest odometry at ``state_ns`` and the clock at ``now_ns``, every tick up
to ``control_lead`` after the later of the two (and at least the plan's first, so that under
sim time the simulator waits at the plan's start for the rest). A loop that stalled skips the
periods already begun (the next tick's command carries the plan's input in force then, so a
missed switch heals), and one call computes at most :data:`MAX_TICKS_PER_CALL` ticks. The loop
runs from the plan's start to ``control_end_ns`` (the plan's end plus the control settling
time), its last tick included.

:class:`rolling_disk_ros.core.control.goal_life.GoalLife` (the planner node) and
:func:`rolling_disk_ros.core.offline.graph_loop.run_graph` (the live graph offline) run it.
"""

from __future__ import annotations

from typing import Callable, Optional

from rolling_disk_ros.core.control.feedback_schedule import AccelerationObserver, \
    feedback_commands, FeedbackTick
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.command_timeline import CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.surfaces import Surface

#: Most control periods one call catches up on (a node stalled longer skips ahead).
MAX_TICKS_PER_CALL = 10

#: on_tick(tick_ns, tick): send the tick's commands (they must join the timeline before the
#: next tick is computed, which predicts under them) and record its error.
OnTick = Callable[[int, FeedbackTick], None]


class FeedbackLoop:
    """
    The control ticks of one plan, from its start to ``control_end_ns`` [ns].

    Parameters
    ----------
    tracker : Tracker
        The plan's tracker.
    surface, radius
        The surface M and the disk radius r [m].
    start_ns : int
        The plan's start [ns] (its time 0, the first tick).
    control_end_ns : int
        The last tick [ns], included.
    period_ns : int
        The control period [ns], > 0.

    """

    def __init__(self, tracker: Tracker, surface: Surface, radius: float, start_ns: int,
                 control_end_ns: int, period_ns: int) -> None:
        self.tracker = tracker
        self._surface = surface
        self._radius = radius
        self.start_ns = start_ns
        self.control_end_ns = control_end_ns
        self.period_ns = period_ns
        self.next_tick_ns = start_ns
        self.observer = AccelerationObserver()

    @property
    def running(self) -> bool:
        """Whether ticks are still to come."""
        return self.next_tick_ns <= self.control_end_ns

    @property
    def started(self) -> bool:
        """Whether the first tick was computed."""
        return self.next_tick_ns > self.start_ns

    def advance(self, state: DiskState, state_ns: int, now_ns: int, lead_ns: int,
                sent: CommandTimeline, on_tick: OnTick,
                max_ticks: int = MAX_TICKS_PER_CALL) -> Optional[Exception]:
        """
        Compute the ticks now within reach, each handed to ``on_tick`` as it is computed.

        Parameters
        ----------
        state : DiskState
            The latest odometry, at ``state_ns`` [ns].
        state_ns, now_ns : int
            Its stamp and the clock now [ns].
        lead_ns : int
            How far ahead of the later of the two the ticks reach [ns] (control_lead_time).
        sent : CommandTimeline
            The commands sent so far (``on_tick`` adds each tick's).
        on_tick : OnTick
            Takes each tick as it is computed.
        max_ticks : int
            Most ticks computed by this call.

        Returns
        -------
        Exception or None
            The failure of a tick (ValueError, FloatingPointError: a non-finite state or a
            prediction beyond the model's domain), after which no more ticks are computed;
            None if every tick due was computed.

        """
        latest_ns = max(now_ns, state_ns)
        reach_ns = max(latest_ns + lead_ns, self.start_ns)
        late_ns = latest_ns - self.next_tick_ns
        if late_ns > 0:  # stalled: the periods already begun are lost
            self.next_tick_ns += -(-late_ns // self.period_ns) * self.period_ns
        bias = self.observer.update(state, state_ns, list(sent))
        for _ in range(max_ticks):
            if self.next_tick_ns > reach_ns or not self.running:
                break
            tick_ns = self.next_tick_ns
            try:
                tick = feedback_commands(self.tracker, self._surface, self._radius, state,
                                         state_ns, list(sent), self.start_ns, tick_ns,
                                         self.period_ns, bias)
            except (ValueError, FloatingPointError) as error:
                return error
            on_tick(tick_ns, tick)
            self.next_tick_ns += self.period_ns
        return None
