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
(:mod:`rolling_disk_ros.core.robot.actuation`, whose functions are called here), so that while the
disk sticks this model is its exact inverse.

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
as |v_s| -> 0. Where a substep h is longer than 1 / that rate (:data:`STIFF_SLIP`), the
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
from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface

STICK, SLIP, DETACHED = 'stick', 'slip', 'detached'
#: The contact modes.
MODES = (STICK, SLIP, DETACHED)

#: Longest RK4 substep [s].
MAX_SUBSTEP = 1e-3
#: Largest turn of the body frame in one substep [rad], from |w_s| + |v| |N|_F.
SUBSTEP_ANGLE = 1e-2
#: A slow slip is stiff: its direction relaxes at k = mu_k F_c (r^2 / I_a) / |v_s|. Where a
#: substep h has h k above this, the friction direction is taken implicitly (see
#: :func:`_friction_direction`) instead of as v_s / |v_s|.
STIFF_SLIP = 1.0
#: The substep keeps h k below this for the stiff low-rate damping k of each resistance
#: (see :meth:`DynamicModel._longest_substep`).
RESISTANCE_STEP = 1.0
#: Switch instants are located to this [s].
EVENT_TIME_TOLERANCE = 1e-12
#: Sticking is kept while |f| <= mu_s F_c (1 + this) + this * 1 N: round-off at equality.
TRACTION_TOLERANCE = 1e-12
#: Newton iterations for a slip direction (quadratic convergence; a cap only), and the
#: residual of |e|^2 - 1 at which they stop.
DIRECTION_ITERATIONS = 60
DIRECTION_TOLERANCE = 1e-15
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


def _friction_direction(c_gamma: float, c_sigma: float, k_gamma: float,
                        k_sigma: float) -> Tuple[float, float]:
    """
    Return the unit e parallel to c - K e, K = diag(k_gamma, k_sigma) >= 0.

    In components e_i = c_i / (rho + k_i), where
    rho > 0 solves sum_i c_i^2 / (rho + k_i)^2 = 1 (convex and decreasing in rho, so Newton's
    method from rho = 0 increases monotonically to it). With c = b and K = mu_k F_c A this is
    the consistent direction of a slip starting from rest (b the slip acceleration without
    friction, A the compliance): b - mu_k F_c A e = rho e. With c = v_s + h b and K = h mu_k
    F_c A it is the backward-Euler direction of a slow (stiff) slip over a substep h. Without
    a root (the friction could stop the slip) the direction of K^-1 c is returned.
    """
    rho = 0.0
    for _ in range(DIRECTION_ITERATIONS):
        d_gamma, d_sigma = rho + k_gamma, rho + k_sigma
        if d_gamma <= 0.0 or d_sigma <= 0.0:
            break
        excess = (c_gamma / d_gamma) ** 2 + (c_sigma / d_sigma) ** 2 - 1.0
        if excess <= DIRECTION_TOLERANCE:
            break
        rho += excess / (2.0 * (c_gamma * c_gamma / d_gamma ** 3
                                + c_sigma * c_sigma / d_sigma ** 3))
    d_gamma, d_sigma = rho + k_gamma, rho + k_sigma
    e_gamma = c_gamma / d_gamma if d_gamma > 0.0 else c_gamma
    e_sigma = c_sigma / d_sigma if d_sigma > 0.0 else c_sigma
    norm = math.hypot(e_gamma, e_sigma)
    return (e_gamma / norm, e_sigma / norm) if norm > 0.0 else (1.0, 0.0)


# The internal state vector y, shape (13,): x, gamma, v (the contact velocity), w_r, w_s, and
# the two joint angles.
_X, _GAMMA, _V = slice(0, 3), slice(3, 6), slice(6, 9)
_W_R, _W_S, _ROLL, _STEER = 9, 10, 11, 12


@dataclass(frozen=True, eq=False)
class _Contact:
    """Forces and rates at one point of the motion in one mode (vectors as float triples)."""

    normal_force: float
    friction: Tuple[float, float, float]
    wheel_acceleration: float
    steer_acceleration: float
    rates: Tuple[float, ...]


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
        m, r = robot.mass, robot.disk_radius
        self._stick_inertia = robot.wheel_inertia + m * r * r
        self._weight = tuple((m * robot.gravity).tolist())
        # Diagonal of the compliance A in the (gamma, sigma) basis.
        self._compliance = (1.0 / m + r * r / robot.wheel_inertia, 1.0 / m)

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
                 horizon: float = 0.0) -> _Contact:
        """
        Return the forces and the time derivative of y in ``mode`` (``horizon``: the substep).

        Written out in floats (the hot path: four calls per RK4 substep); the resistances are
        the bridge's (:func:`~rolling_disk_ros.core.robot.actuation.rolling_torque` and
        :func:`~rolling_disk_ros.core.robot.actuation.steering_torque` at zero acceleration).
        """
        robot = self.robot
        m, r = robot.mass, robot.disk_radius
        x0, x1, x2, c0, c1, c2, v0, v1, v2, w_r, w_s, _, _ = y.tolist()
        normal, shape = self.surface.normal_and_shape_operator(y[_X])
        n0, n1, n2 = normal.tolist()
        (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = shape.tolist()
        sig0, sig1, sig2 = n1 * c2 - n2 * c1, n2 * c0 - n0 * c2, n0 * c1 - n1 * c0
        d0, d1, d2 = inputs.disturbance.tolist()
        g0, g1, g2 = self._weight
        l0, l1, l2 = g0 + d0, g1 + d1, g2 + d2
        load_n = l0 * n0 + l1 * n1 + l2 * n2
        t0, t1, t2 = l0 - load_n * n0, l1 - load_n * n1, l2 - load_n * n2
        if mode == STICK:
            speed = r * w_r
            v0, v1, v2 = speed * c0, speed * c1, speed * c2
        nv0 = s00 * v0 + s01 * v1 + s02 * v2
        nv1 = s10 * v0 + s11 * v1 + s12 * v2
        nv2 = s20 * v0 + s21 * v1 + s22 * v2
        v_n_v = v0 * nv0 + v1 * nv1 + v2 * nv2
        gamma_n_v = c0 * nv0 + c1 * nv1 + c2 * nv2
        normal_force = inputs.magnet_force - load_n - m * v_n_v
        pressed = max(normal_force, 0.0)
        smoothing = robot.friction_smoothing_rate
        scrub = (2.0 / 3.0) * robot.friction_coefficient * pressed * robot.contact_patch_radius
        steer_acc = (inputs.steer_torque - scrub * math.tanh(w_s / smoothing)) \
            / robot.steer_inertia
        resistance = robot.rolling_resistance_arm * pressed * math.tanh(w_r / smoothing)
        if mode == STICK:
            wheel_acc = (inputs.wheel_torque + r * (l0 * c0 + l1 * c1 + l2 * c2)
                         - resistance) / self._stick_inertia
            a = r * wheel_acc
            turn = r * w_r * w_s
            f0 = m * (a * c0 + turn * sig0) - t0
            f1 = m * (a * c1 + turn * sig1) - t1
            f2 = m * (a * c2 + turn * sig2) - t2
            dv = (0.0, 0.0, 0.0)
        else:
            speed = r * w_r
            u0, u1, u2 = v0 - speed * c0, v1 - speed * c1, v2 - speed * c2
            slip = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            mu = robot.kinetic_friction_coefficient * pressed
            a1, a2 = self._compliance
            if slip > 0.0 and (horizon == 0.0 or slip >= STIFF_SLIP * horizon * mu * (a1 - a2)):
                e0, e1, e2 = u0 / slip, u1 / slip, u2 / slip
            else:
                # The slip acceleration without friction, in the (gamma, sigma) basis.
                b_gamma = (l0 * c0 + l1 * c1 + l2 * c2) / m \
                    - r * (inputs.wheel_torque - resistance) / robot.wheel_inertia
                b_sigma = (l0 * sig0 + l1 * sig1 + l2 * sig2) / m - r * w_r * w_s
                u_gamma = u0 * c0 + u1 * c1 + u2 * c2
                u_sigma = u0 * sig0 + u1 * sig1 + u2 * sig2
                if horizon > 0.0:
                    e_gamma, e_sigma = _friction_direction(
                        u_gamma + horizon * b_gamma, u_sigma + horizon * b_sigma,
                        horizon * mu * a1, horizon * mu * a2)
                else:
                    e_gamma, e_sigma = _friction_direction(b_gamma, b_sigma, mu * a1, mu * a2)
                e0, e1, e2 = (e_gamma * c0 + e_sigma * sig0, e_gamma * c1 + e_sigma * sig1,
                              e_gamma * c2 + e_sigma * sig2)
            f0, f1, f2 = -mu * e0, -mu * e1, -mu * e2
            wheel_acc = (inputs.wheel_torque - r * (f0 * c0 + f1 * c1 + f2 * c2)
                         - resistance) / robot.wheel_inertia
            dv = ((f0 + t0) / m - v_n_v * n0, (f1 + t1) / m - v_n_v * n1,
                  (f2 + t2) / m - v_n_v * n2)
        rates = (v0, v1, v2,
                 w_s * sig0 - gamma_n_v * n0, w_s * sig1 - gamma_n_v * n1,
                 w_s * sig2 - gamma_n_v * n2) + dv + (wheel_acc, steer_acc, w_r, w_s)
        return _Contact(normal_force, (f0, f1, f2), wheel_acc, steer_acc, rates)

    def _rhs(self, mode: str, y: np.ndarray, inputs: DynamicInputs,
             horizon: float = 0.0) -> np.ndarray:
        return np.array(self._contact(mode, y, inputs, horizon).rates)

    def _rk4(self, mode: str, y: np.ndarray, inputs: DynamicInputs, h: float) -> np.ndarray:
        k1 = self._rhs(mode, y, inputs, h)
        k2 = self._rhs(mode, y + 0.5 * h * k1, inputs, h)
        k3 = self._rhs(mode, y + 0.5 * h * k2, inputs, h)
        k4 = self._rhs(mode, y + h * k3, inputs, h)
        return self._project(mode, y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4))

    def _project(self, mode: str, y: np.ndarray) -> np.ndarray:
        x, gamma = project_state(self.surface, y[_X], y[_GAMMA])
        out = y.copy()
        out[_X], out[_GAMMA] = x, gamma
        if mode == STICK:
            out[_V] = self.robot.disk_radius * y[_W_R] * gamma
        else:
            n = self.surface.normal(x)
            out[_V] = y[_V] - float(y[_V] @ n) * n
        return out

    # ---- events --------------------------------------------------------------------------

    def _slips(self, contact: _Contact) -> bool:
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
        v_s = y[_V] - r * y[_W_R] * y[_GAMMA]
        speed = math.sqrt(float(v_s @ v_s))
        if speed > 0.0:
            along = v_s / speed
            rate = self._rhs(SLIP, y, inputs)
            slip_rate = rate[_V] - r * (rate[_W_R] * y[_GAMMA] + y[_W_R] * rate[_GAMMA])
            closing = -float(slip_rate @ along)
            if closing > 0.0:
                stop = speed / closing
                if stop <= EVENT_TIME_TOLERANCE:
                    stopped = y.copy()
                    stopped[_V] = r * y[_W_R] * y[_GAMMA]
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
            v_s = y[_V] - r * y[_W_R] * y[_GAMMA]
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
            y[_V] = 0.0
            y[_W_R] = y[_W_S] = 0.0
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
        n, shape = self.surface.normal_and_shape_operator(y[_X])
        v = robot.disk_radius * y[_W_R] * y[_GAMMA] if mode == STICK else y[_V]
        rate = abs(y[_W_S]) + math.sqrt(float(v @ v)) * float(np.linalg.norm(shape))
        # (Compared before dividing: a rate of 1e-310 rad/s would overflow the quotient.)
        h = SUBSTEP_ANGLE / rate if rate * MAX_SUBSTEP > SUBSTEP_ANGLE else MAX_SUBSTEP
        load_n = float((robot.mass * robot.gravity + inputs.disturbance) @ n)
        pressed = max(inputs.magnet_force - load_n - robot.mass * float(v @ shape @ v), 0.0)
        w_e = robot.friction_smoothing_rate
        wheel = robot.wheel_inertia if mode == SLIP else self._stick_inertia
        stiffness = max(
            robot.rolling_resistance_arm / wheel * (1.0 - math.tanh(y[_W_R] / w_e) ** 2),
            (2.0 / 3.0) * robot.friction_coefficient * robot.contact_patch_radius
            / robot.steer_inertia * (1.0 - math.tanh(y[_W_S] / w_e) ** 2)) * pressed / w_e
        return min(h, RESISTANCE_STEP / stiffness) if stiffness > 0.0 else h

    def _vector(self, state: DynamicState) -> np.ndarray:
        y = np.empty(13)
        y[_X], y[_GAMMA] = state.position, state.heading
        y[_V] = self.velocity(state)
        y[_W_R], y[_W_S] = state.rolling_rate, state.steering_rate
        y[_ROLL], y[_STEER] = state.roll_angle, state.steer_angle
        return y

    def _state(self, mode: str, y: np.ndarray) -> DynamicState:
        r = self.robot.disk_radius
        slip = np.zeros(3) if mode != SLIP else y[_V] - r * y[_W_R] * y[_GAMMA]
        return DynamicState(y[_X].copy(), y[_GAMMA].copy(), float(y[_W_R]), float(y[_W_S]),
                            slip, float(y[_ROLL]), float(y[_STEER]), mode)
