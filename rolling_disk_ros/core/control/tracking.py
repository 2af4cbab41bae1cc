"""
Closed-loop tracking of a planned maneuver: the reference and the feedback law on u1 and u2.

The reference is the plan's own motion: the state the disk would have at time t under the
plan's piecewise-constant inputs, integrated exactly (:func:`simulate` at knots every
``knot_interval``, then :func:`integrate_segment` from the last knot, never across a switch).

The feedback law is the kinematic tracking law of Kanayama, Kimura, Miyazaki and Noguchi, "A
stable tracking control method for an autonomous mobile robot" (IEEE ICRA 1990), with the cross
and heading gains placed by the linear design of De Luca, Oriolo and Samson, "Feedback control
of a nonholonomic car-like robot" (in Robot Motion Planning and Control, Springer 1998, section
4.2.1), lifted to the acceleration inputs (6)-(7) by backstepping as in Fierro and Lewis,
"Control of a nonholonomic mobile robot: backstepping kinematics into dynamics" (J. Robotic
Systems 14(3), 1997). With the errors (along, cross, heading) = (x_e, y_e, th_e) of
:mod:`rolling_disk_ros.core.planning.tracking_errors`, v = r w_r and omega = w_s (the turning rate
about n relative to parallel transport, so the law reads as on the plane)::

    v_c     = v_r cos th_e + k_x x_e
    omega_c = omega_r + g(v_r) y_e + k_th sin th_e,   g(v) = w_n^2 v / (v^2 + v_0^2)
    u1      = (dv_c/dt + k_v (v_c - v)) / r
    u2      = domega_c/dt + k_w (omega_c - omega)

with dv_c/dt and domega_c/dt evaluated from the plane's error dynamics
x_e' = omega y_e - v + v_r cos th_e, y_e' = -omega x_e + v_r sin th_e, th_e' = omega_r - omega.
At zero error v_c = v_r, omega_c = omega_r, and the derivatives are the reference's, so
(u1, u2) is the plan's input: on the nominal model the corrections vanish to round-off.
docs/tracking.md derives the gains and the linearisation (eigenvalues -k_x, -k_v, -k_w and the
roots of s^2 + k_th s + w_n^2 v_r^2 / (v_r^2 + v_0^2) on a straight path).

Turning in place (v_r = 0): g(0) = 0, so the law corrects the along-track error (rolling
along the current heading) and the heading, and leaves the cross-track error alone: no smooth
feedback can move a disk sideways at rest (Brockett's condition); the final correction
(:mod:`rolling_disk_ros.core.planning.corrections`) plans a new maneuver for it.
"""

from __future__ import annotations

from bisect import bisect_right
from dataclasses import dataclass
import math
from typing import List, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.base.limits import MotionLimits
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment, simulate
from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.planning.tracking_errors import tracking_error, TrackingError
from rolling_disk_ros.core.surfaces import Surface

#: Default spacing of the stored reference states [s]; a reference query integrates at most
#: this long (measured in bench/bench_tracking.py: the torus plan's queries cost one short
#: Dormand-Prince step, the plane's and the sphere's closed forms microseconds).
KNOT_INTERVAL = 0.01
#: Control ticks closer than this to a switch of the plan are merged into the switch [s].
TICK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class TrackingGains:
    """
    Gains of the tracking law (see the module docstring and docs/tracking.md).

    Attributes
    ----------
    along_rate : float
        k_x [1/s]: the along-track error decays as exp(-k_x t).
    cross_frequency : float
        w_n [rad/s]: natural frequency of the cross-track and heading errors at speed.
    damping : float
        zeta [1]: their damping ratio; k_th = 2 zeta w_n [1/s].
    blend_speed : float
        v_0 [m/s]: below this reference speed the cross-track gain fades out (g(v) ->
        w_n^2 v / v_0^2), so it stays finite when the disk starts and stops rolling.
    velocity_rate : float
        k_v [1/s]: the rolling-rate loop of the backstepping (faster than k_x).
    steering_rate : float
        k_w [1/s]: the steering-rate loop of the backstepping (faster than w_n).

    """

    along_rate: float = 2.0
    cross_frequency: float = 2.0
    damping: float = 1.0
    blend_speed: float = 0.05
    velocity_rate: float = 10.0
    steering_rate: float = 10.0

    def __post_init__(self) -> None:
        """Validate every gain: finite and > 0."""
        for name, unit in (('along_rate', '1/s'), ('cross_frequency', 'rad/s'),
                           ('damping', '1'), ('blend_speed', 'm/s'),
                           ('velocity_rate', '1/s'), ('steering_rate', '1/s')):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0.0):
                raise InvalidParameterError(name, value, f'a finite number > 0 [{unit}]')

    @property
    def heading_rate(self) -> float:
        """k_th = 2 zeta w_n [1/s], the heading gain."""
        return 2.0 * self.damping * self.cross_frequency

    def cross_gain(self, speed: float) -> Tuple[float, float]:
        """g(v) [1/(m s)] and dg/dv [1/m^2] of the cross-track term at reference speed v [m/s]."""
        w2 = self.cross_frequency ** 2
        v02 = self.blend_speed ** 2
        denominator = speed * speed + v02
        return w2 * speed / denominator, w2 * (v02 - speed * speed) / denominator ** 2


@dataclass(frozen=True, eq=False)
class ReferencePoint:
    """
    The planned state and input at one time.

    Attributes
    ----------
    position, heading : ndarray, shape (3,)
        Contact point x_r [m] and unit heading gamma_r.
    rolling_rate, steering_rate : float
        w_r and w_s of the plan [rad/s].
    u1, u2 : float
        The plan's accelerations in force [rad/s^2].

    """

    position: np.ndarray
    heading: np.ndarray
    rolling_rate: float
    steering_rate: float
    u1: float
    u2: float


def _clip(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class Tracker:
    """
    The reference of a plan and the feedback law correcting (u1, u2) towards it.

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m].
    plan : Plan
        The maneuver to track; time t is measured from its start.
    gains : TrackingGains
        The law's gains.
    limits : MotionLimits
        The commanded rates are kept within max_roll_rate and max_steer_rate, the
        accelerations within max_acceleration (the limits the plan was checked against).
    knot_interval : float
        Spacing of the stored reference states [s], > 0.

    """

    def __init__(self, surface: Surface, radius: float, plan: Plan,
                 gains: TrackingGains = TrackingGains(), limits: MotionLimits = MotionLimits(),
                 knot_interval: float = KNOT_INTERVAL) -> None:
        if not (math.isfinite(knot_interval) and knot_interval > 0.0):
            raise InvalidParameterError('knot_interval', knot_interval, 'a finite number > 0 s')
        self._surface = surface
        self._radius = float(radius)
        self._plan = plan
        self._gains = gains
        self._limits = limits
        start = DiskState(plan.start.position, plan.start.heading)
        knots = simulate(surface, radius, start, plan.segments, sample_time=knot_interval)
        self._times = knots.times
        self._knot_times = knots.times.tolist()
        self._positions = knots.positions
        self._headings = knots.headings
        self._rates = knots.rates
        self._inputs = knots.inputs
        self._switches = tuple(sorted({0.0, plan.duration}
                                      | {s.start for s in plan.segments}
                                      | {s.end for s in plan.segments}))

    @property
    def plan(self) -> Plan:
        """Return the plan tracked."""
        return self._plan

    @property
    def gains(self) -> TrackingGains:
        """Return the gains of the law."""
        return self._gains

    @property
    def switch_times(self) -> Tuple[float, ...]:
        """Return the times [s] where the plan's input changes, from 0 to its end."""
        return self._switches

    def control_times(self, period: float, until: float) -> np.ndarray:
        """
        Return the times [s] to compute commands at: every ``period`` and every switch.

        A zero-order hold of the command over [t_k, t_k+1) then never straddles a switch of
        the feedforward, which is what makes closed and open loop agree on the nominal model.

        Parameters
        ----------
        period : float
            Control period [s], > 0 (0.02 for 50 Hz).
        until : float
            Last time [s]; included.

        Returns
        -------
        ndarray, shape (k,)
            Increasing times from 0 to ``until``.

        """
        if not (math.isfinite(period) and period > 0.0):
            raise InvalidParameterError('period', period, 'a finite number > 0 s')
        grid = np.arange(int(math.floor(until / period + TICK_TOLERANCE)) + 1) * period
        switches = np.array([s for s in self._switches if s <= until])
        near = np.min(np.abs(grid[:, None] - switches[None, :]), axis=1) <= TICK_TOLERANCE
        times = np.concatenate((grid[~near], switches, [until]))
        times = np.unique(times[times <= until])
        keep = np.concatenate(([True], np.diff(times) > TICK_TOLERANCE))
        return times[keep]

    @property
    def limits(self) -> MotionLimits:
        """Return the motion limits the commands respect."""
        return self._limits

    def reference(self, t: float) -> ReferencePoint:
        """
        Return the planned state and input at time ``t`` [s] since the plan's start.

        Before the start it is the start pose at rest, after the end the final pose at rest,
        both with zero input.
        """
        last = len(self._knot_times) - 1
        if t >= self._knot_times[last]:
            return ReferencePoint(self._positions[last], self._headings[last], 0.0, 0.0, 0.0,
                                  0.0)
        if t <= 0.0:
            u1, u2 = (self._inputs[0] if t == 0.0 else (0.0, 0.0))
            return ReferencePoint(self._positions[0], self._headings[0], 0.0, 0.0, float(u1),
                                  float(u2))
        i = bisect_right(self._knot_times, t) - 1
        u1, u2 = float(self._inputs[i, 0]), float(self._inputs[i, 1])
        w_r, w_s = float(self._rates[i, 0]), float(self._rates[i, 1])
        elapsed = t - self._knot_times[i]
        if elapsed == 0.0:
            return ReferencePoint(self._positions[i], self._headings[i], w_r, w_s, u1, u2)
        knot = DiskState(self._positions[i], self._headings[i], w_r, w_s)
        moved = integrate_segment(self._surface, self._radius, knot, u1, u2, elapsed)
        return ReferencePoint(moved.position, moved.heading, moved.rolling_rate,
                              moved.steering_rate, u1, u2)

    def error(self, t: float, state: DiskState) -> TrackingError:
        """Return the tracking error of ``state`` with respect to the reference at ``t`` [s]."""
        ref = self.reference(t)
        return tracking_error(self._surface, state.position, state.heading, ref.position,
                              ref.heading)

    def command(self, t: float, state: DiskState) -> Tuple[float, float, TrackingError]:
        """
        Return the corrected accelerations at time ``t`` [s] for the measured ``state``.

        Returns
        -------
        (u1, u2, error) : (float, float, TrackingError)
            Rolling and steering accelerations [rad/s^2] within max_acceleration, and the
            tracking error they act on.

        Raises
        ------
        ValueError
            A non-finite time or state (the caller keeps its last safe command).

        """
        if not (math.isfinite(t) and np.all(np.isfinite(state.as_vector()))):
            raise ValueError(f'time {t!r} or state {state.as_vector().tolist()} is not finite')
        ref = self.reference(t)
        err = tracking_error(self._surface, state.position, state.heading, ref.position,
                             ref.heading)
        gains = self._gains
        r = self._radius
        x_e, y_e, th_e = err.along, err.cross, err.heading
        cos_e, sin_e = math.cos(th_e), math.sin(th_e)
        v, omega = r * state.rolling_rate, state.steering_rate
        v_r, omega_r = r * ref.rolling_rate, ref.steering_rate
        dv_r, domega_r = r * ref.u1, ref.u2
        # Error dynamics of the plane (Kanayama et al. 1990, eq. 3) under the actual rates.
        dx_e = omega * y_e - v + v_r * cos_e
        dy_e = -omega * x_e + v_r * sin_e
        dth_e = omega_r - omega
        k_x, k_th = gains.along_rate, gains.heading_rate
        g, dg = gains.cross_gain(v_r)
        v_c = v_r * cos_e + k_x * x_e
        dv_c = dv_r * cos_e - v_r * sin_e * dth_e + k_x * dx_e
        omega_c = omega_r + g * y_e + k_th * sin_e
        domega_c = domega_r + dg * dv_r * y_e + g * dy_e + k_th * cos_e * dth_e
        # Bounded rates: a saturated target is held constant (its derivative is zero).
        v_max = r * self._limits.max_roll_rate
        if abs(v_c) > v_max:
            v_c, dv_c = math.copysign(v_max, v_c), 0.0
        omega_max = self._limits.max_steer_rate
        if abs(omega_c) > omega_max:
            omega_c, domega_c = math.copysign(omega_max, omega_c), 0.0
        u_max = self._limits.max_acceleration
        u1 = _clip((dv_c + gains.velocity_rate * (v_c - v)) / r, u_max)
        u2 = _clip(domega_c + gains.steering_rate * (omega_c - omega), u_max)
        return u1, u2, err

    def timed_commands(self, t: float, state: DiskState,
                       period: float) -> Tuple[List[Tuple[float, float, float]], TrackingError]:
        """
        Return the commands for [t, t + period): now, then at every switch of the plan inside.

        For a control loop whose ticks are not aligned with the plan's switches (a ROS timer):
        the correction computed at ``t`` (the command minus the plan's input at ``t``) is held
        over the period and added to the plan's input after each switch, so the feedforward
        still switches at the exact times. On the nominal model the corrections vanish and the
        commands are the plan's own switches.

        Parameters
        ----------
        t : float
            Now [s] since the plan's start.
        state : DiskState
            The measured state now.
        period : float
            Time to the next tick [s], > 0.

        Returns
        -------
        (commands, error)
            ``commands``: (time [s], u1, u2 [rad/s^2]) in time order, the first at ``t``, each
            to apply until the next (the last until ``t + period``); ``error`` as for
            :meth:`command`.

        """
        u1, u2, err = self.command(t, state)
        ref = self.reference(t)
        du1, du2 = u1 - ref.u1, u2 - ref.u2
        u_max = self._limits.max_acceleration
        commands = [(t, u1, u2)]
        for switch in self._switches:
            if t < switch < t + period:
                f1, f2 = self.reference(switch).u1, self.reference(switch).u2
                commands.append((switch, _clip(f1 + du1, u_max), _clip(f2 + du2, u_max)))
        return commands, err
