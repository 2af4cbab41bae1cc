"""
The idle hold with integral action on the wheel: a hold that holds a robot heavier than believed.

:func:`~rolling_disk_ros.core.actuation.brake_and_hold` ends a braking with the law's torques
at rest, tau_roll = -m r (g . gamma) for the believed mass m. On a wall, heading up, a robot of
mass m' > m is then short of the torque D = (m' - m) r |g . gamma| and rolls down (2.4 kg for
2.0 kg, r = 5 cm: D = 0.196 N m, twice the rolling resistance, 22 rad/s^2 of deficit).
:class:`WheelHold` adds an integral term: once the braking is in its last output period T
(the hold is engaged), every period the wheel torque is reduced by a torque estimate d that
grows with the rate measured,

    d_{k+1} = d_k + g (I w_r / T + R tanh(w_r / w_e)),      tau_roll = tau_hold - d

with I = I_a + m r^2, R = f [F_c]_+ the believed inertia and rolling resistance: the torque the
believed model needs to bring the wheel from rest to w_r in one period, against the
resistance. The measured rate then tells the torque left unbalanced, and a share g of it
(``hold_integral_gain``) is cancelled per period; at equilibrium w_r = 0 exactly and d is the
deficit D, whatever its cause (mass, gravity, a weaker motor). The wheel is held still, not at
a position: what it rolls while d builds up stays (a fraction of a millimetre for the 2.4 kg
robot at g = 0.5).

Stability (docs/command_bridge.md, "Hold with integral action"): the error e = D - d obeys
e_{k+1} = (1 - g R / R') e_k where the wheel creeps (the rolling resistance's smooth sign
settles the rate within the period: I w_e / R' << T, R' the real resistance), stable while
g R / R' < 2; where inertia dominates (no resistance) the map of (w_r, e) is stable while
q = I / I' < 4 / (2 + g) (I' the real inertia; Jury's conditions on trace 2 - q - g q and
determinant 1 - q). At g = 0.5: the real rolling resistance above a quarter of the believed
one (a magnet at least 25 % of the believed pull), the real inertia above 0.625 of the
believed one (any heavier robot). What the hold cannot change: the magnet setpoint is
SF m |g_t| / mu for the believed mass, so static friction holds at most SF m = 2.5 kg for the
believed 2.0 kg (at that mass exactly at the friction limit).
"""

from __future__ import annotations

from dataclasses import replace
import math

from rolling_disk_ros.core.actuation import Actuation, brake_and_hold
from rolling_disk_ros.core.braking import braking_time
from rolling_disk_ros.core.dynamics import DiskState
from rolling_disk_ros.core.robot import RobotParameters
from rolling_disk_ros.core.surfaces import Surface


class WheelHold:
    """
    Brake to rest, then hold the wheel still with integral action (state between periods).

    Parameters
    ----------
    gain : float
        g in [0, 1]: the share of the unbalanced torque the hold cancels per output period
        (0: :func:`~rolling_disk_ros.core.actuation.brake_and_hold` as it is).

    """

    def __init__(self, gain: float) -> None:
        if not (math.isfinite(gain) and 0.0 <= gain <= 1.0):
            raise ValueError(f'the hold integral gain must be in [0, 1], got {gain!r}')
        self._gain = gain
        self.reset()

    def reset(self) -> None:
        """Forget the integral: the next hold starts from the law's torques."""
        self.engaged = False
        self.torque = 0.0

    def holds(self, command: tuple, state: DiskState, period: float,
              deceleration: float) -> bool:
        """
        Whether a command in force should be carried out as the hold.

        True with a gain > 0 for the zero command (0, 0) once the hold is engaged or the
        rates stop within one period: zero acceleration at rest means standing still, which
        the law's torques alone do not do for a robot heavier than believed.
        """
        if self._gain == 0.0 or tuple(command) != (0.0, 0.0):
            return False
        return self.engaged or braking_time(state.rolling_rate, state.steering_rate,
                                            deceleration, deceleration) <= period

    def output(self, robot: RobotParameters, surface: Surface, state: DiskState,
               period: float, deceleration: float, fresh: bool = True) -> Actuation:
        """
        Return the hold's output for ``state``; advance the integral if ``fresh``.

        Parameters are those of :func:`~rolling_disk_ros.core.actuation.brake_and_hold`;
        ``fresh``: ``state`` is a new measurement (an output repeated for the same odometry
        must not count its rate twice). Until the rates stop within one period the output is
        its braking (and the integral stays reset); from then on the wheel torque is reduced
        by the integral term, clamped so that the sum stays within ``max_wheel_torque`` (no
        wind-up).
        """
        out = brake_and_hold(robot, surface, state, period, deceleration)
        if self._gain == 0.0:
            return out
        if not self.engaged and braking_time(state.rolling_rate, state.steering_rate,
                                             deceleration, deceleration) > period:
            return out
        self.engaged = True
        if fresh:
            rate = state.rolling_rate
            inertia = robot.wheel_inertia + robot.mass * robot.disk_radius ** 2
            resistance = robot.rolling_resistance_arm * max(out.contact_force, 0.0)
            self.torque += self._gain * (inertia * rate / period + resistance
                                         * math.tanh(rate / robot.friction_smoothing_rate))
        limit = robot.max_wheel_torque
        demand = out.wheel_torque_demand - self.torque
        wheel = min(max(demand, -limit), limit)
        self.torque = out.wheel_torque_demand - wheel
        return replace(out, wheel_torque_demand=demand, wheel_torque=wheel,
                       margin=min(out.margin, 1.0 - abs(demand) / limit),
                       torque_saturated=out.torque_saturated or wheel != demand)
