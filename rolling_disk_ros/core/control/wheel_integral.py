"""
Integral action on the wheel: the torque the believed model is short of, learnt from the rates.

The bridge's law (:mod:`rolling_disk_ros.core.robot.actuation`) computes the torques with the robot
it believes in; at rest it holds with tau_roll = -m r (g . gamma) for the believed mass m. On a
wall, heading up, a robot of mass m' > m is then short of D = (m' - m) r |g . gamma| and rolls
down (2.4 kg for 2.0 kg, r = 5 cm: D = 0.196 N m, twice the rolling resistance, 22 rad/s^2 of
deficit), and while driving it falls behind the accelerations commanded. :class:`WheelIntegral`
estimates the unbalanced torque d from the rolling rate measured against the one the law
expects at the next odometry, w_x = w_r + u1 T (T the time between them; the law's held
torques end each period at the commanded rate,
:func:`~rolling_disk_ros.core.robot.smooth_sign.held_sign`; the hold's last braking period ends at
rest), and subtracts it:

    d_{k+1} = d_k + g [I (w_r - w_x) / T + R (tanh(w_r / w_e) - tanh(w_x / w_e))],
    tau_roll = tau_law - d

with I = I_a + m r^2 and R = f [F_c]_+ the believed inertia and rolling resistance: the torque
the believed model says moves the rate from w_x to w_r within one period, where inertia acts
(I / T) and where the resistance's smooth sign makes the wheel creep (R tanh). A share g
(``wheel_integral_gain``) of it is cancelled per period; at equilibrium the law's expectation
is met exactly (at rest: w_r = 0), and d is the deficit, whatever its cause (mass, gravity, a
weaker motor). The same d carries over between driving and holding (no bump when a plan starts
or ends). The contact then carries d / r more along the heading than the law believes, so the
law's magnet need is raised by SF |d| / (r mu) (:meth:`WheelIntegral.traction`, the law's
``extra_traction``): the friction margin the law keeps for the believed robot is kept for the
real one (for 2.4 kg heading up: 58.9 N instead of 49 N), and the law compensates the
resistances of that contact force. The wheel is held still, not at a position: what it rolls
while d builds up stays (0.07 mm for the 2.4 kg robot at g = 0.5).

Stability, with the error e = D - d: where inertia acts (the wheel rolls, or there is no
resistance) the map of (w_r, e) at rest has trace 2 - q - g q and determinant 1 - q, q = I / I'
(I' the real inertia): by Jury's conditions it is stable while q < 4 / (2 + g); while driving
e_{k+1} = (1 - g q) e_k, stable while g q < 2. Where the wheel creeps (the rolling resistance
settles its rate within the period: I w_e / R' << T, R' the real resistance)
e_{k+1} = (1 - g R / R') e_k, stable while g R / R' < 2. At g = 0.5: the real inertia above 0.625
of the believed one (any heavier robot) and the real rolling resistance above a quarter of the
believed one (a magnet at least 25 % of the believed pull). What it cannot change: where the
wheel carries none of the extra weight (heading sideways on a wall) d is zero and the magnet
is the law's SF m |g_t| / mu, so static friction holds at most SF m there (2.5 kg for the
believed 2.0 kg at SF 1.25, exactly at the friction limit).
"""

from __future__ import annotations

from dataclasses import replace
import math
from typing import Optional, Tuple

from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.model.braking import braking_time
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.robot.actuation import Actuation, brake_and_hold
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface


class WheelIntegral:
    """
    The unbalanced wheel torque d, kept between output periods, and the outputs corrected by it.

    Parameters
    ----------
    gain : float
        g in [0, 1]: the share of the unbalanced torque cancelled per output period (0: the
        law's outputs as they are).

    """

    def __init__(self, gain: float) -> None:
        if not (math.isfinite(gain) and 0.0 <= gain <= 1.0):
            raise ValueError(f'the wheel integral gain must be in [0, 1], got {gain!r}')
        self._gain = gain
        self.reset()

    def reset(self) -> None:
        """Forget d and the expectation (after an e-stop or a loss of odometry)."""
        self.torque = 0.0
        self.holding = False
        # The last measurement taken: (its stamp [ns] or None, w_r [rad/s], the rolling
        # acceleration the output computed from it asked for [rad/s^2]).
        self._last: Optional[Tuple[Optional[int], float, float]] = None

    def traction(self, robot: RobotParameters) -> float:
        """
        Return |d| / r [N]: the contact's traction along the heading beyond the law's.

        The law's magnet is to cover it too (``extra_traction`` of
        :func:`~rolling_disk_ros.core.robot.actuation.actuate_ahead`), with the safety factor:
        |f + (d / r) gamma| <= |f| + |d| / r.
        """
        return abs(self.torque) / robot.disk_radius

    def holds(self, command: Tuple[float, float], state: DiskState, period: float,
              deceleration: float) -> bool:
        """
        Whether the command in force is to be carried out as the hold (:meth:`hold`).

        True with a gain > 0 for the zero command (0, 0) while holding or when the rates stop
        within one period: zero acceleration at rest means standing still.
        """
        if self._gain == 0.0 or tuple(command) != (0.0, 0.0):
            return False
        return self.holding or braking_time(state.rolling_rate, state.steering_rate,
                                            deceleration, deceleration) <= period

    def hold(self, robot: RobotParameters, surface: Surface, state: DiskState, period: float,
             deceleration: float, stamp_ns: Optional[int] = None) -> Actuation:
        """
        Return the output braking to rest and holding, less d.

        The output is :func:`~rolling_disk_ros.core.robot.actuation.brake_and_hold`'s, its wheel
        torque less d. Parameters are those of ``brake_and_hold``; ``stamp_ns``: the stamp of
        ``state`` [ns] (an output repeated for the same odometry does not count its rate
        twice, and the time between two odometry stamps is the time the law's expectation
        covers); None: every call is a new state, one ``period`` after the last.
        """
        out = brake_and_hold(robot, surface, state, period, deceleration, self.traction(robot))
        if self._gain == 0.0:
            return out
        duration = max(braking_time(state.rolling_rate, state.steering_rate, deceleration,
                                    deceleration), period)
        self.holding = self.holding or duration == period
        return self._corrected(robot, out, state, -state.rolling_rate / duration, period,
                               stamp_ns)

    def drive(self, robot: RobotParameters, out: Actuation, state: DiskState,
              command: Tuple[float, float], period: float,
              stamp_ns: Optional[int] = None) -> Actuation:
        """
        Return the law's output ``out`` for ``command`` in ``state``, less d (see hold).

        ``out`` is the law's with ``extra_traction`` = :meth:`traction` (before this call).
        """
        self.holding = False
        if self._gain == 0.0:
            return out
        return self._corrected(robot, out, state, out.acceleration_scale * command[0], period,
                               stamp_ns)

    def _corrected(self, robot: RobotParameters, out: Actuation, state: DiskState,
                   acceleration: float, period: float, stamp_ns: Optional[int]) -> Actuation:
        """
        Advance d with a new measurement; subtract it, clamped (no wind-up).

        The law expects the rate w_x = w_r + u1 dt of the last measurement, dt the time since
        it (the held torques end each period at the commanded rate; the hold's last braking
        period, u1 = -w_r / T, ends at rest).
        """
        last = self._last
        if last is None or stamp_ns is None or stamp_ns != last[0]:
            if last is not None:
                elapsed = period if stamp_ns is None or last[0] is None \
                    else (stamp_ns - last[0]) / NS_PER_S
                expected = last[1] + last[2] * elapsed
                rate = state.rolling_rate
                inertia = robot.rolling_inertia
                resistance = robot.rolling_resistance_arm * max(out.contact_force, 0.0)
                smoothing = robot.friction_smoothing_rate
                if elapsed > 0.0:
                    self.torque += self._gain * (
                        inertia * (rate - expected) / elapsed + resistance
                        * (math.tanh(rate / smoothing) - math.tanh(expected / smoothing)))
            self._last = (stamp_ns, state.rolling_rate, acceleration)
        limit = robot.max_wheel_torque
        demand = out.wheel_torque_demand - self.torque
        wanted = out.wheel_torque - self.torque
        wheel = min(max(wanted, -limit), limit)
        self.torque = out.wheel_torque - wheel
        return replace(out, wheel_torque_demand=demand, wheel_torque=wheel,
                       margin=min(out.margin, 1.0 - abs(demand) / limit),
                       torque_saturated=out.torque_saturated or wheel != wanted)
