"""
One tick of the planner's feedback mode: timed commands from the latest odometry.

The planner node measures the state on ``odom`` at the odometry's stamp, but its commands take
effect later (``control_lead_time`` on): :func:`feedback_commands` predicts the state at the
tick's time under the commands already sent
(:func:`~rolling_disk_ros.core.control.schedule.predict`, the nominal model (4)-(7)), asks the
:class:`~rolling_disk_ros.core.control.tracking.Tracker` for
the commands of the period that starts there (:meth:`Tracker.timed_commands`, the plan's own
switches at their exact instants), and returns them stamped in nanoseconds. On the nominal
model the prediction is exact and the corrections vanish, so the disk follows the open loop.

A real robot does not deliver the accelerations asked for: a heavier robot than the command
bridge believes, or the pivot scrub and rolling resistance the bridge compensates for the wrong
normal force, leave a deficit d = u_delivered - u_commanded, and below the friction's smoothing
rate that deficit is a dead band no proportional law gets out of. The
:class:`AccelerationObserver` estimates d from the odometry's rates (a disturbance observer:
the measured change of (w_r, w_s) between two odometry messages against the change the
commands sent predict, low-pass filtered with ``OBSERVER_TIME_CONSTANT``);
:func:`feedback_commands` predicts with u + d and sends the law's u minus d, so the robot
delivers what the law asks for. It is integral action on the rate loops: a constant deficit is
removed entirely. On the nominal model the measured rates are the predicted ones and d stays
zero to round-off.
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple

from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.schedule import predict
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.command_timeline import Command
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.planning.tracking_errors import TrackingError
from rolling_disk_ros.core.surfaces import Surface

#: Time constant of the acceleration observer's low-pass filter [s]: two 50 Hz control
#: periods. Measured with core/offline/graph_loop.py on config/closed_loop_flat.yaml with a 2.5 kg
#: robot for 2.0 kg: 0.1 s ends 12 mm and 0.41 degree off, 0.04 s 5.8 mm and 0.18 degree, one
#: period (0.02 s, the estimate then jumps to each residual) chatters by 0.5 degree at rest.
OBSERVER_TIME_CONSTANT = 0.04
#: Acceleration deficits estimated beyond this [rad/s^2] are clamped (a stuck or falling robot
#: must not wind the estimate up without bound).
MAX_DEFICIT = 100.0


def rate_change(commands: Sequence[Command], from_ns: int, to_ns: int,
                bias: Tuple[float, float] = (0.0, 0.0)) -> Tuple[float, float]:
    """
    Return the change of (w_r, w_s) [rad/s] from ``from_ns`` to ``to_ns`` under ``commands``.

    (6)-(7): the rates integrate the inputs; the input in force at ``from_ns`` is the last
    command stamped at or before it (zero if none), later ones switch in at their stamps, and
    ``bias`` (rad/s^2) is added to every input.
    """
    ordered = sorted(commands)
    current = (0.0, 0.0)
    for stamp, u1, u2 in ordered:
        if stamp <= from_ns:
            current = (u1, u2)
    d1 = d2 = 0.0
    at = from_ns
    for stamp, u1, u2 in ordered:
        if stamp <= from_ns:
            continue
        if stamp >= to_ns:
            break
        dt = (stamp - at) / NS_PER_S
        d1, d2 = d1 + current[0] * dt, d2 + current[1] * dt
        current, at = (u1, u2), stamp
    dt = (to_ns - at) / NS_PER_S
    d1, d2 = d1 + current[0] * dt, d2 + current[1] * dt
    span = (to_ns - from_ns) / NS_PER_S
    return d1 + bias[0] * span, d2 + bias[1] * span


def biased(commands: Sequence[Command], bias: Tuple[float, float]) -> List[Command]:
    """Return ``commands`` with ``bias`` (rad/s^2) added to each input: what the robot does."""
    return [(stamp, u1 + bias[0], u2 + bias[1]) for stamp, u1, u2 in commands]


class AccelerationObserver:
    """
    Estimate of the acceleration deficit from successive odometry messages.

    The deficit is d = u_delivered - u_commanded [rad/s^2], (rolling, steering). At each new
    message (state, stamp) the rates measured are compared with those predicted from the
    previous message under the commands sent plus the current estimate; the estimate
    moves by the fraction dt / tau of the residual acceleration (a first-order filter of time
    constant tau = ``time_constant``), clamped to +-``MAX_DEFICIT``.
    """

    def __init__(self, time_constant: float = OBSERVER_TIME_CONSTANT) -> None:
        if not (math.isfinite(time_constant) and time_constant > 0.0):
            raise ValueError(f'the observer time constant must be > 0 s, got {time_constant}')
        self._tau = time_constant
        self._last: Optional[Tuple[DiskState, int]] = None
        self.bias: Tuple[float, float] = (0.0, 0.0)

    def update(self, state: DiskState, state_ns: int,
               sent: Sequence[Command]) -> Tuple[float, float]:
        """Take the odometry ``state`` at ``state_ns`` [ns]; return the estimate (d1, d2)."""
        last = self._last
        if last is not None and state_ns > last[1]:
            previous, previous_ns = last
            dt = (state_ns - previous_ns) / NS_PER_S
            c1, c2 = rate_change(sent, previous_ns, state_ns, self.bias)
            r1 = (state.rolling_rate - previous.rolling_rate - c1) / dt
            r2 = (state.steering_rate - previous.steering_rate - c2) / dt
            gain = min(1.0, dt / self._tau)
            self.bias = tuple(max(-MAX_DEFICIT, min(MAX_DEFICIT, b + gain * r))
                              for b, r in ((self.bias[0], r1), (self.bias[1], r2)))
        if last is None or state_ns > last[1]:
            self._last = (state, state_ns)
        return self.bias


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
                      period_ns: int, bias: Tuple[float, float] = (0.0, 0.0)) -> FeedbackTick:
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
    bias : (float, float)
        The acceleration deficit (d1, d2) [rad/s^2] of :class:`AccelerationObserver`: the
        prediction adds it to the commands sent, the commands returned subtract it (within
        the tracker's max_acceleration).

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
    predicted = predict(surface, radius, state, state_ns, biased(sent, bias), tick_ns)
    timed, error = tracker.timed_commands((tick_ns - start_ns) / NS_PER_S, predicted,
                                          period_ns / NS_PER_S)
    u_max = tracker.limits.max_acceleration

    def compensated(u1: float, u2: float) -> Tuple[float, float]:
        return (max(-u_max, min(u_max, u1 - bias[0])), max(-u_max, min(u_max, u2 - bias[1])))

    # The tick keeps its exact stamp; a switch gets the stamp plan_commands gives it.
    commands = [(tick_ns, *compensated(timed[0][1], timed[0][2]))]
    commands += [(start_ns + round(t * NS_PER_S), *compensated(u1, u2))
                 for t, u1, u2 in timed[1:]]
    return FeedbackTick(commands, error, predicted)
