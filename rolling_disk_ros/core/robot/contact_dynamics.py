r"""
The disk as a rigid body on M: gravity, magnetic pull, Coulomb friction; stick, slip, lift-off.

The kinematic model (4)-(7) assumes the contact never slips. This model drops that assumption
(docs/dynamics.md). The robot is a point mass m at the contact point x, carried by a wheel of
radius r and axle inertia I_a, steered about the normal with inertia I_s. The contact point
moves with a tangent velocity v, the wheel spins at w_r, and the slip velocity of the contact
is v_s = v - r w_r gamma (zero while sticking). With the body frame (gamma, sigma = n x gamma,
n), the load L = m g + d (gravity and the disturbance force d, both acting on the robot at the
contact point, so with no moment about the axle) and its tangential part L_t = L - (L . n) n:

    x'      = v
    gamma'  = w_s sigma - (gamma^T N v) n                      (gamma stays a unit tangent)
    m v'    = f + L_t - m (v^T N v) n                           (the normal part keeps x on M)
    I_a w_r' = tau_roll - r (f . gamma) - f_rr [F_c]_+ sgn_e(w_r)
    I_s w_s' = tau_steer - (2/3) mu_s [F_c]_+ a_patch sgn_e(w_s)
    F_c     = F_mag - L . n - m v^T N v                          (contact normal force)

f is the tangential friction force on the robot. The resistances, their smooth sign
sgn_e(w) = tanh(w / w_e) and every parameter are those of the bridge's torque law
(:mod:`rolling_disk_ros.core.robot.torque_law`), so that while the disk sticks this model is its
exact inverse. :mod:`rolling_disk_ros.core.robot.contact_equations` evaluates these equations at
one state; this module steps them and switches the modes.

Modes:

- ``stick`` (v_s = 0, v = r w_r gamma): f is whatever keeps v_s = 0. Eliminating it gives the
  bridge's law read backwards, (I_a + m r^2) w_r' = tau_roll + r (L . gamma) - f_rr [F_c]_+
  sgn_e(w_r), and f = m (r w_r' gamma + v w_s sigma) - L_t. Valid while |f| <= mu_s F_c.
- ``slip``: f = -mu_k [F_c]_+ v_s / |v_s|. At the onset (v_s = 0) the direction e of the
  slip is the consistent one, along which the slip then accelerates: with A = I / m +
  (r^2 / I_a) gamma gamma^T (the contact's compliance to a tangential force) and b the slip
  acceleration without friction, b - mu_k F_c A e = lambda e with lambda > 0 (a monotone
  equation in lambda, solved by Newton's method; it has a root exactly when sticking would
  need more than mu_k F_c).
- ``detached``: F_c < 0, the disk has lifted off. The state stops moving (rates and slip
  zero, pose frozen) and stays ``detached`` until the caller resets it.

Scheme: event-located switching. Within a mode the motion is smooth and is integrated by
classical RK4 substeps (at most :data:`MAX_SUBSTEP` long and turning the body frame by at most
:data:`SUBSTEP_ANGLE`), each followed by the projection onto the invariant set (x onto M, gamma
onto the unit tangents, v onto the tangent plane), as :mod:`rolling_disk_ros.core.model.integrator`
does. A slow slip is stiff: the wheel's spin takes up the slip along gamma, so the slip
direction relaxes to the consistent one at the rate mu_k F_c (r^2 / I_a) / |v_s|, without bound
as |v_s| -> 0. Where a substep h is longer than 1 / that rate
(:data:`~rolling_disk_ros.core.robot.contact_equations.STIFF_SLIP`), the
friction direction is the backward-Euler one, parallel to v_s + h (b - mu_k F_c A e) (the same
equation as the onset direction, to which it tends), so that RK4 stays stable at any slip
speed. Events:

- stick -> slip when the stick traction |f| exceeds mu_s F_c, and any mode -> detached when
  F_c < 0: both event functions are smooth along the motion; a substep that crosses one is
  bisected (each trial a single RK4 step from the substep's start) to
  :data:`EVENT_TIME_TOLERANCE`.
- slip -> stick when v_s reaches zero and sticking there needs no more than mu_s F_c. The
  friction force jumps when v_s passes through zero, so no step may cross that instant: from
  the current rate of v_s along its direction the time t_p to the stop is predicted and a
  substep that would reach it takes only t_p / 2, so that the slip speed halves per substep
  until the predicted stop is within :data:`EVENT_TIME_TOLERANCE`; there v_s is set to zero.
  If sticking would then need more than mu_s F_c the disk keeps slipping, in the new
  consistent direction.

Switches also happen at the start of a step when the inputs jumped (a new torque, a weaker
magnet): a disk whose F_c is negative there detaches at time 0 of that step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import List, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.model.dynamics import DiskState, project_state
from rolling_disk_ros.core.robot.contact_equations import ContactEquations, GAMMA, ModeRates, \
    ROLL, STEER, V, W_R, W_S, X
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface

STICK, SLIP, DETACHED = 'stick', 'slip', 'detached'
#: The contact modes.
MODES = (STICK, SLIP, DETACHED)

#: Longest RK4 substep [s].
MAX_SUBSTEP = 1e-3
#: Largest turn of the body frame in one substep [rad], from |w_s| + |v| |N|_F.
SUBSTEP_ANGLE = 1e-2
#: The substep keeps h k below this for the stiff low-rate damping k of each resistance
#: (see :meth:`DynamicModel._longest_substep`).
RESISTANCE_STEP = 1.0
#: Switch instants are located to this [s].
EVENT_TIME_TOLERANCE = 1e-12
#: Sticking is kept while |f| <= mu_s F_c (1 + this) + this * 1 N: round-off at equality.
TRACTION_TOLERANCE = 1e-12
#: Shortest substep the step-size bounds may ask for [s]: extreme rates (far beyond any robot's
#: limits) then cost at most 1 / MIN_SUBSTEP substeps per simulated second, at some accuracy.
MIN_SUBSTEP = 1e-5
#: A call of :meth:`DynamicModel.advance` stops after twice duration / MIN_SUBSTEP plus this
#: many substeps (events and slip stops take short ones): a cap against a loop that makes no
#: progress; the step then ends where it got to.
EXTRA_SUBSTEPS = 1000


@dataclass(frozen=True)
class DynamicState:
    """
    State of the dynamic model (SI units).

    Attributes
    ----------
    position : ndarray, shape (3,)
        Contact point x on M [m].
    heading : ndarray, shape (3,)
        Unit tangent gamma (the wheel's rolling direction).
    rolling_rate : float
        w_r [rad/s].
    steering_rate : float
        w_s [rad/s], counter-clockwise about n.
    slip_velocity : ndarray, shape (3,)
        v_s = v - r w_r gamma, tangent [m/s]; zero while sticking.
    roll_angle : float
        Wheel angle, the integral of w_r [rad] (no longer distance / r once it slipped).
    steer_angle : float
        Integral of w_s [rad].
    mode : str
        ``stick``, ``slip`` or ``detached``.

    """

    position: np.ndarray
    heading: np.ndarray
    rolling_rate: float
    steering_rate: float
    slip_velocity: np.ndarray
    roll_angle: float = 0.0
    steer_angle: float = 0.0
    mode: str = STICK

    def __post_init__(self) -> None:
        """Store the vectors as float arrays; refuse an unknown mode."""
        for name in ('position', 'heading', 'slip_velocity'):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float))
        if self.mode not in MODES:
            raise InvalidParameterError('mode', self.mode, ' | '.join(MODES))


def _zeros() -> np.ndarray:
    return np.zeros(3)


@dataclass(frozen=True)
class DynamicInputs:
    """
    Inputs, held over a step.

    Attributes
    ----------
    wheel_torque : float
        tau_roll [N m], positive forward about sigma.
    steer_torque : float
        tau_steer [N m], counter-clockwise about n.
    magnet_force : float
        F_mag [N] >= 0, pulling the robot onto M.
    disturbance : ndarray, shape (3,)
        Force on the robot at the contact point, odom frame [N].

    """

    wheel_torque: float = 0.0
    steer_torque: float = 0.0
    magnet_force: float = 0.0
    disturbance: np.ndarray = field(default_factory=_zeros)

    def __post_init__(self) -> None:
        """Check that every input is finite and the magnet force is >= 0."""
        for name in ('wheel_torque', 'steer_torque', 'magnet_force'):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise InvalidParameterError(name, value, 'a finite number')
        if self.magnet_force < 0.0:
            raise InvalidParameterError('magnet_force', self.magnet_force,
                                        'a finite number >= 0 N')
        d = np.asarray(self.disturbance, dtype=float)
        if d.shape != (3,) or not np.all(np.isfinite(d)):
            raise InvalidParameterError('disturbance', self.disturbance,
                                        'three finite numbers [N]')
        object.__setattr__(self, 'disturbance', d)


@dataclass(frozen=True)
class ContactReport:
    """
    What the contact does at one state under given inputs.

    Attributes
    ----------
    mode : str
        The state's mode.
    normal_force : float
        F_c [N] (negative: the magnet cannot hold the robot on).
    traction : float
        |f| [N]: the friction force sticking needs (stick), mu_k F_c (slip), 0 (detached).
    friction_limit : float
        mu_s [F_c]_+ [N], the most the contact can carry without slipping.
    slip_speed : float
        |v_s| [m/s].

    """

    mode: str
    normal_force: float
    traction: float
    friction_limit: float
    slip_speed: float


def dynamic_state_from(state: DiskState) -> DynamicState:
    """Return the kinematic ``state`` as a sticking dynamic state (zero slip)."""
    return DynamicState(np.array(state.position, dtype=float),
                        np.array(state.heading, dtype=float), float(state.rolling_rate),
                        float(state.steering_rate), np.zeros(3), float(state.roll_angle),
                        float(state.steer_angle), STICK)


def kinematic_state(state: DynamicState) -> DiskState:
    """Return pose, rates and joint angles of ``state`` as a :class:`DiskState` (the bridge's)."""
    return DiskState(state.position, state.heading, state.rolling_rate, state.steering_rate,
                     state.roll_angle, state.steer_angle)


class DynamicModel:
    """
    The disk on ``surface`` with the physics of ``robot``; see the module docstring.

    Parameters
    ----------
    surface : Surface
        The surface M (either side).
    robot : RobotParameters
        Mass, radius, inertias, friction (static and kinetic), resistances, gravity.

    """

    def __init__(self, surface: Surface, robot: RobotParameters) -> None:
        self.surface = surface
        self.robot = robot
        self._equations = ContactEquations(surface, robot)

    # ---- public --------------------------------------------------------------------------

    def velocity(self, state: DynamicState) -> np.ndarray:
        """Return the true contact velocity v = r w_r gamma + v_s [m/s], shape (3,)."""
        return self.robot.disk_radius * state.rolling_rate * state.heading + state.slip_velocity

    def report(self, state: DynamicState, inputs: DynamicInputs) -> ContactReport:
        """Return F_c, traction, friction limit and slip speed at ``state`` under ``inputs``."""
        y = self._vector(state)
        mode = STICK if state.mode == DETACHED else state.mode
        contact = self._contact(mode, y, inputs)
        limit = self.robot.friction_coefficient * max(contact.normal_force, 0.0)
        traction = 0.0 if state.mode == DETACHED else math.hypot(*contact.friction)
        return ContactReport(state.mode, contact.normal_force, traction, limit,
                             float(np.linalg.norm(state.slip_velocity)))

    def accelerations(self, state: DynamicState, inputs: DynamicInputs) -> Tuple[float, float]:
        """Return the wheel and steering accelerations dw_r/dt, dw_s/dt [rad/s^2] in its mode."""
        if state.mode == DETACHED:
            return 0.0, 0.0
        y = self._vector(state)
        contact = self._contact(state.mode, y, inputs)
        return contact.wheel_acceleration, contact.steer_acceleration

    def advance(self, state: DynamicState, inputs: DynamicInputs,
                duration: float) -> Tuple[DynamicState, List[Tuple[float, str]]]:
        """
        Integrate ``duration`` [s] with ``inputs`` held.

        Returns
        -------
        (state, events)
            The state at the end and the mode switches, each (time into the step [s], new
            mode), in order.

        Raises
        ------
        FloatingPointError
            If the state stops being finite (inputs far beyond any robot's).

        """
        events: List[Tuple[float, str]] = []
        if state.mode == DETACHED or not duration > 0.0:
            return state, events
        y = self._vector(state)
        mode = state.mode
        t = 0.0
        mode, y = self._settle(mode, y, inputs, t, events)
        substeps = 0
        cap = 2.0 * duration / MIN_SUBSTEP + EXTRA_SUBSTEPS
        while t < duration and mode != DETACHED and substeps < cap:
            substeps += 1
            h = min(max(self._longest_substep(mode, y, inputs), MIN_SUBSTEP), duration - t)
            if duration - t - h < 1e-3 * h:
                h = duration - t
            if mode == STICK:
                h, y_next, fired = self._stick_substep(y, inputs, h)
            else:
                h, y_next, fired = self._slip_substep(y, inputs, h)
            t = duration if h == duration - t else t + h
            if not np.all(np.isfinite(y_next)):
                raise FloatingPointError(f'the dynamic model left the finite numbers at '
                                         f'{t:.6g} s into the step (inputs {inputs})')
            y = y_next
            if fired:
                mode, y = self._settle(mode, y, inputs, t, events)
        return self._state(mode, y), events

    # ---- the two modes' equations --------------------------------------------------------

    def _contact(self, mode: str, y: np.ndarray, inputs: DynamicInputs,
                 horizon: float = 0.0) -> ModeRates:
        """Return the forces and dy/dt in ``mode`` (stick or slip; ``horizon``: the substep)."""
        return self._equations.evaluate(mode == STICK, y, inputs, horizon)

    def _rhs(self, mode: str, y: np.ndarray, inputs: DynamicInputs,
             horizon: float = 0.0) -> np.ndarray:
        return np.array(self._equations.evaluate(mode == STICK, y, inputs, horizon).rates)

    def _rk4(self, mode: str, y: np.ndarray, inputs: DynamicInputs, h: float) -> np.ndarray:
        k1 = self._rhs(mode, y, inputs, h)
        k2 = self._rhs(mode, y + 0.5 * h * k1, inputs, h)
        k3 = self._rhs(mode, y + 0.5 * h * k2, inputs, h)
        k4 = self._rhs(mode, y + h * k3, inputs, h)
        return self._project(mode, y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))

    def _project(self, mode: str, y: np.ndarray) -> np.ndarray:
        x, gamma = project_state(self.surface, y[X], y[GAMMA])
        out = y.copy()
        out[X], out[GAMMA] = x, gamma
        if mode == STICK:
            out[V] = self.robot.disk_radius * y[W_R] * gamma
        else:
            n = self.surface.normal(x)
            out[V] = y[V] - float(y[V] @ n) * n
        return out

    # ---- events --------------------------------------------------------------------------

    def _slips(self, contact: ModeRates) -> bool:
        limit = self.robot.friction_coefficient * max(contact.normal_force, 0.0)
        traction = math.sqrt(sum(f * f for f in contact.friction))
        return traction > limit * (1.0 + TRACTION_TOLERANCE) + TRACTION_TOLERANCE

    def _stick_event(self, y: np.ndarray, inputs: DynamicInputs) -> bool:
        contact = self._contact(STICK, y, inputs)
        return contact.normal_force < 0.0 or self._slips(contact)

    def _stick_substep(self, y: np.ndarray, inputs: DynamicInputs,
                       h: float) -> Tuple[float, np.ndarray, bool]:
        """One stick substep; bisected to the first slip or lift-off instant inside it."""
        y_next = self._rk4(STICK, y, inputs, h)
        if not self._stick_event(y_next, inputs):
            return h, y_next, False
        lo, hi, y_hi = 0.0, h, y_next
        while hi - lo > EVENT_TIME_TOLERANCE:
            mid = 0.5 * (lo + hi)
            y_mid = self._rk4(STICK, y, inputs, mid)
            if self._stick_event(y_mid, inputs):
                hi, y_hi = mid, y_mid
            else:
                lo = mid
        return hi, y_hi, True

    def _slip_substep(self, y: np.ndarray, inputs: DynamicInputs,
                      h: float) -> Tuple[float, np.ndarray, bool]:
        """
        One slip substep: bisected to a lift-off; never across the stop of the slip.

        Returns fired = True for a lift-off inside the substep or for the slip's stop (the
        predicted stop within EVENT_TIME_TOLERANCE); :meth:`_settle` tells them apart.
        """
        robot = self.robot
        r = robot.disk_radius
        v_s = y[V] - r * y[W_R] * y[GAMMA]
        speed = math.sqrt(float(v_s @ v_s))
        if speed > 0.0:
            along = v_s / speed
            rate = self._rhs(SLIP, y, inputs)
            slip_rate = rate[V] - r * (rate[W_R] * y[GAMMA] + y[W_R] * rate[GAMMA])
            closing = -float(slip_rate @ along)
            if closing > 0.0:
                stop = speed / closing
                if stop <= EVENT_TIME_TOLERANCE:
                    stopped = y.copy()
                    stopped[V] = r * y[W_R] * y[GAMMA]
                    return 0.0, stopped, True
                h = min(h, 0.5 * stop)
        y_next = self._rk4(SLIP, y, inputs, h)
        if self._contact(SLIP, y_next, inputs).normal_force >= 0.0:
            return h, y_next, False
        lo, hi, y_hi = 0.0, h, y_next
        while hi - lo > EVENT_TIME_TOLERANCE:
            mid = 0.5 * (lo + hi)
            y_mid = self._rk4(SLIP, y, inputs, mid)
            if self._contact(SLIP, y_mid, inputs).normal_force < 0.0:
                hi, y_hi = mid, y_mid
            else:
                lo = mid
        return hi, y_hi, True

    def _settle(self, mode: str, y: np.ndarray, inputs: DynamicInputs, t: float,
                events: List[Tuple[float, str]]) -> Tuple[str, np.ndarray]:
        """
        Apply the instantaneous switches at time ``t``; append them to ``events``.

        A slip whose slip velocity is exactly zero (its stop, or a state given so) sticks if
        sticking needs no more than mu_s F_c.
        """
        new = mode
        if mode == SLIP:
            r = self.robot.disk_radius
            v_s = y[V] - r * y[W_R] * y[GAMMA]
            if self._contact(SLIP, y, inputs).normal_force < 0.0:
                new = DETACHED
            elif float(v_s @ v_s) == 0.0 and not self._stick_event(y, inputs):
                new = STICK
        else:
            contact = self._contact(STICK, y, inputs)
            if contact.normal_force < 0.0:
                new = DETACHED
            elif self._slips(contact):
                new = SLIP
        if new == DETACHED:
            y = y.copy()
            y[V] = 0.0
            y[W_R] = y[W_S] = 0.0
        if new != mode:
            events.append((t, new))
        return new, y

    # ---- helpers -------------------------------------------------------------------------

    def _longest_substep(self, mode: str, y: np.ndarray, inputs: DynamicInputs) -> float:
        """
        Return the longest substep at y [s]: MAX_SUBSTEP, the body frame's turn, the resistances.

        Below the smoothing rate w_e the smooth sign makes each resistance a stiff damping, of
        rate k = (resistance at saturation) / (inertia w_e) sech^2(w / w_e); the substep keeps
        h k <= RESISTANCE_STEP (RK4 is unstable beyond 2.8).
        """
        robot = self.robot
        n, shape = self.surface.normal_and_shape_operator(y[X])
        v = robot.disk_radius * y[W_R] * y[GAMMA] if mode == STICK else y[V]
        rate = abs(y[W_S]) + math.sqrt(float(v @ v)) * float(np.linalg.norm(shape))
        # (Compared before dividing: a rate of 1e-310 rad/s would overflow the quotient.)
        h = SUBSTEP_ANGLE / rate if rate * MAX_SUBSTEP > SUBSTEP_ANGLE else MAX_SUBSTEP
        load_n = float((robot.mass * robot.gravity + inputs.disturbance) @ n)
        pressed = max(inputs.magnet_force - load_n - robot.mass * float(v @ shape @ v), 0.0)
        w_e = robot.friction_smoothing_rate
        wheel = robot.wheel_inertia if mode == SLIP else robot.rolling_inertia
        stiffness = max(
            robot.rolling_resistance_arm / wheel * (1.0 - math.tanh(y[W_R] / w_e) ** 2),
            (2.0 / 3.0) * robot.friction_coefficient * robot.contact_patch_radius
            / robot.steer_inertia * (1.0 - math.tanh(y[W_S] / w_e) ** 2)) * pressed / w_e
        return min(h, RESISTANCE_STEP / stiffness) if stiffness > 0.0 else h

    def _vector(self, state: DynamicState) -> np.ndarray:
        y = np.empty(13)
        y[X], y[GAMMA] = state.position, state.heading
        y[V] = self.velocity(state)
        y[W_R], y[W_S] = state.rolling_rate, state.steering_rate
        y[ROLL], y[STEER] = state.roll_angle, state.steer_angle
        return y

    def _state(self, mode: str, y: np.ndarray) -> DynamicState:
        r = self.robot.disk_radius
        slip = np.zeros(3) if mode != SLIP else y[V] - r * y[W_R] * y[GAMMA]
        return DynamicState(y[X].copy(), y[GAMMA].copy(), float(y[W_R]), float(y[W_S]),
                            slip, float(y[ROLL]), float(y[STEER]), mode)
