"""
From commanded accelerations (u1, u2) to wheel and steering torques and a magnet setpoint.

The robot is treated as a point mass m at the contact point x, carried by a disk of radius r
(docs/command_bridge.md). With the body frame (gamma, sigma = n x gamma, n), the speed
v = r w_r and the normal curvature kappa_n = gamma^T N gamma, the contact point accelerates by

    x'' = a_t - v^2 kappa_n n,        a_t = r u1 gamma + v w_s sigma        (tangential part)

Forces on the robot: gravity m g (g a vector in the odom frame), the magnet's pull F_mag along
-n, the surface reaction F_c along +n and the tangential traction f. Hence

    F_c = F_mag - m (g . n) - m v^2 kappa_n        (contact normal force)
    f   = m (a_t - g_t),  g_t = g - (g . n) n      (traction the contact must carry)

No slip needs |f| <= mu F_c and no lift-off F_c >= 0, so with a safety factor SF the magnet
must pull at least

    F_req = SF m (|a_t - g_t| / mu + g . n + v^2 kappa_n).

On a floor g . n = -|g| and gravity presses the robot on; on a wall at rest F_req = SF m |g|/mu.
The commanded force is F_req raised to the holding force at rest for the current orientation,
F_hold = SF m [|g_t| / mu + g . n]_+, so that a robot that stops at once is still held, and
capped at ``max_magnet_force``. Torques (N m, positive forward about sigma and counter-clockwise
about n):

    tau_roll  = (I_a + m r^2) u1 - m r (g . gamma) + f_rr [F_c]_+ sgn_e(w_r)
    tau_steer = I_s u2 + (2/3) mu [F_c]_+ a_patch sgn_e(w_s)

with the rolling-resistance lever arm f_rr, the Coulomb pivot-scrub torque of a circular contact
patch of radius a_patch, and the smooth sign sgn_e(w) = tanh(w / w_e) (w_e =
``friction_smoothing_rate``) that makes both resistances vanish continuously at rest.

Feasibility and margin: a command is feasible when F_req <= ``max_magnet_force`` and both
torques are within their limits. The margin is the smallest unused fraction of the three limits,

    margin = min(1 - max(F_req, F_hold, 0) / F_max, 1 - |tau_roll| / tau_roll_max,
                 1 - |tau_steer| / tau_steer_max),

so margin >= 0 exactly when feasible. When F_req exceeds F_max the bridge scales both commanded
accelerations by the largest s in [0, 1] for which the requirement meets F_max (this keeps the
ratio u2 / u1 and so the path's geodesic curvature), then clamps each torque to its limit.

The robot and its magnet are :mod:`rolling_disk_ros.core.robot`; whole plans run through these
functions in :mod:`rolling_disk_ros.core.feasibility`; while the disk sticks, the dynamic model
:mod:`rolling_disk_ros.core.contact_dynamics` is the exact inverse of this torque law.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from rolling_disk_ros.core.dynamics import cross3, DiskState
from rolling_disk_ros.core.integrator import integrate_segment
from rolling_disk_ros.core.robot import RobotParameters
from rolling_disk_ros.core.surfaces import Surface


@dataclass(frozen=True, eq=False)
class Actuation:
    """
    What the model asks for one state and command, and what the bridge sends.

    Attributes
    ----------
    required_magnet_force : float
        F_req [N] for the command as given (negative when gravity alone presses hard enough).
    holding_force : float
        F_hold [N]: what holds the robot at rest at this orientation, with SF.
    magnet_need : float
        The full need [N]: max(F_req, F_hold, 0) and the F_req of every upcoming command
        (:func:`actuate_ahead`), not capped; above ``max_magnet_force`` the robot cannot be
        held through what is commanded (infeasible), even if the command in force can.
    magnet_force : float
        The setpoint [N]: max(F_req, F_hold, 0) (and the setpoints of any upcoming commands,
        :func:`actuate_ahead`) capped at ``max_magnet_force``.
    magnet_current : float
        Coil current for ``magnet_force`` [A].
    contact_force : float
        F_c [N] with the setpoint and the accelerations actually sent.
    traction_force : float
        |f| = m |a_t - g_t| [N] for the accelerations actually sent.
    wheel_torque_demand, steer_torque_demand : float
        The torques the command as given needs [N m].
    acceleration_scale : float
        s in [0, 1] applied to (u1, u2) because the magnet cannot hold the full command.
    wheel_torque, steer_torque : float
        The torques sent [N m]: scaled, then clamped to their limits.
    margin : float
        Smallest unused fraction of the magnet and torque limits for the command as given;
        negative when infeasible.
    adhesion_limited : bool
        F_req > ``max_magnet_force``: the accelerations were scaled down.
    torque_saturated : bool
        A torque was clamped to its limit.

    """

    required_magnet_force: float
    holding_force: float
    magnet_need: float
    magnet_force: float
    magnet_current: float
    contact_force: float
    traction_force: float
    wheel_torque_demand: float
    steer_torque_demand: float
    acceleration_scale: float
    wheel_torque: float
    steer_torque: float
    margin: float
    adhesion_limited: bool
    torque_saturated: bool

    @property
    def feasible(self) -> bool:
        """Whether the command can be carried out within every limit (margin >= 0)."""
        return self.margin >= 0.0


#: Spreads of the averaged smooth sign below this (in units of w_e) take its midpoint value:
#: the mean differs from it by at most spread^2 / 9 (tanh'' <= 0.77, over 6).
MIN_SIGN_SPREAD = 1e-5
#: Below this stiffness a T the hold correction psi takes its series x^2 / 12 - x^4 / 720
#: (error below 1e-18), which avoids the cancellation in x / (1 - e^-x) - 1 - x / 2.
SMALL_STIFFNESS = 1e-3
#: A scalar, or an array of many samples (every model function below takes either).
Values = Union[float, np.ndarray]


def smooth_sign(rate: Values, smoothing_rate: float, spread: Values = 0.0) -> Values:
    """
    tanh(w / w_e) at w = ``rate``, or its mean over w in [rate - spread, rate + spread].

    The sign of ``rate``, continuous through zero. With ``spread`` h > 0 it is the exact mean
    over the rates a constant acceleration sweeps through while a torque is held,
    (w_e / 2 h) [ln cosh((w + h) / w_e) - ln cosh((w - h) / w_e)], written with
    ln cosh x = |x| + ln(1 + exp(-2 |x|)) - ln 2 so that nothing overflows or cancels; spreads
    below MIN_SIGN_SPREAD w_e take the midpoint value (an error below 1e-10).
    """
    x = np.asarray(rate / smoothing_rate, dtype=float)
    h = np.abs(np.asarray(spread / smoothing_rate, dtype=float))
    if np.all(h < MIN_SIGN_SPREAD):
        return np.tanh(rate / smoothing_rate)
    wide = np.maximum(h, MIN_SIGN_SPREAD)
    hi, lo = np.abs(x + wide), np.abs(x - wide)
    mean = (hi - lo + np.log1p(np.exp(-2.0 * hi)) - np.log1p(np.exp(-2.0 * lo))) / (2.0 * wide)
    value = np.where(h < MIN_SIGN_SPREAD, np.tanh(x), mean)
    return value if value.ndim else float(value)


def _dot(vectors: np.ndarray, g: np.ndarray) -> Values:
    return vectors @ g


def _tangential_gravity(g: np.ndarray, normal: np.ndarray) -> Tuple[Values, np.ndarray]:
    """(g . n, g_t = g - (g . n) n) for normals of shape (..., 3)."""
    g_n = _dot(normal, g)
    return g_n, g - np.multiply.outer(g_n, np.ones(3)) * normal


def holding_force(robot: RobotParameters, normal: np.ndarray) -> Values:
    """
    F_hold = SF m [|g_t| / mu + g . n]_+ [N]: the pull that holds the robot at rest.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    normal : ndarray, shape (..., 3)
        Unit surface normal n (away from the surface) in the odom frame.

    """
    g_n, g_t = _tangential_gravity(robot.gravity, normal)
    g_t_norm = np.linalg.norm(g_t, axis=-1)
    return np.maximum(0.0, robot.safety_factor * robot.mass
                      * (g_t_norm / robot.friction_coefficient + g_n))


def worst_case_holding_force(robot: RobotParameters) -> float:
    """
    Largest holding force over all orientations, SF m |g| sqrt(1 + 1 / mu^2) [N].

    With psi the angle between n and g, |g_t| / mu + g . n = |g| (sin psi / mu + cos psi), whose
    maximum over psi in [0, pi] is |g| sqrt(1 / mu^2 + 1), at tan psi = 1 / mu: an overhang
    leaning 90 - atan(1 / mu) degrees past vertical (26.6 degrees at mu = 0.5), worse than both
    the wall (|g| / mu) and the ceiling (|g|). Used when the orientation is unknown.
    """
    mu = robot.friction_coefficient
    return (robot.safety_factor * robot.mass * float(np.linalg.norm(robot.gravity))
            * math.sqrt(1.0 + 1.0 / (mu * mu)))


def required_magnet_force(robot: RobotParameters, normal: np.ndarray,
                          tangential_acceleration: np.ndarray, speed: Values,
                          normal_curvature: Values) -> Values:
    """
    F_req = SF m (|a_t - g_t| / mu + g . n + v^2 kappa_n) [N], unclamped (may be < 0).

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    normal : ndarray, shape (..., 3)
        Unit normal n.
    tangential_acceleration : ndarray, shape (..., 3)
        a_t = r u1 gamma + v w_s sigma [m/s^2].
    speed : float or ndarray, shape (...)
        v = r w_r [m/s].
    normal_curvature : float or ndarray, shape (...)
        kappa_n = gamma^T N gamma [1/m] (positive on the outside of a sphere).

    """
    g_n, g_t = _tangential_gravity(robot.gravity, normal)
    traction = np.linalg.norm(tangential_acceleration - g_t, axis=-1)
    return robot.safety_factor * robot.mass * (traction / robot.friction_coefficient + g_n
                                               + speed * speed * normal_curvature)


def contact_normal_force(robot: RobotParameters, normal: np.ndarray, speed: Values,
                         normal_curvature: Values, magnet_force: Values) -> Values:
    """F_c = F_mag - m (g . n) - m v^2 kappa_n [N] (negative means lift-off)."""
    return magnet_force - robot.mass * (_dot(normal, robot.gravity)
                                        + speed * speed * normal_curvature)


def held_resistance_correction(inertia: Values, resistance: Values, rate: Values, u: Values,
                               hold: float, smoothing_rate: float) -> Values:
    """
    I u psi(a T), psi(x) = x / (1 - e^-x) - 1 - x / 2: what a torque held for T = 2 ``hold`` adds.

    A resistance R tanh(w / w_e) makes the rate stiff, I w' = tau - R tanh(w / w_e) with the
    stiffness a = R sech^2(w_m / w_e) / (I w_e) at the mid-period rate w_m: within the period the
    rate falls behind the linear sweep the mean torque is computed for, and the lag grows with
    a T. Linearised about w_m, the held tau that ends the period at w_m + u T exactly is the mean
    need plus I u psi(a T) (psi(x) = x^2 / 12 + O(x^4)): the exact zero-order-hold inverse of
    the linearised rate dynamics, in N m.
    """
    if hold <= 0.0:
        return 0.0
    sign = np.tanh(rate / smoothing_rate)
    x = 2.0 * hold * resistance * (1.0 - sign * sign) / (inertia * smoothing_rate)
    x = np.asarray(x, dtype=float)
    small = x < SMALL_STIFFNESS
    wide = np.where(small, 1.0, x)
    psi = np.where(small, x * x / 12.0 - x ** 4 / 720.0,
                   wide / -np.expm1(-wide) - 1.0 - wide / 2.0)
    value = inertia * u * psi
    return value if np.ndim(value) else float(value)


def rolling_torque(robot: RobotParameters, heading: np.ndarray, u1: Values,
                   rolling_rate: Values, contact_force: Values, hold: float = 0.0) -> Values:
    """
    tau_roll = (I_a + m r^2) u1 - m r (g . gamma) + f_rr [F_c]_+ sgn_e(w_r) [N m].

    ``hold`` [s]: the torque is held for 2 ``hold`` about this state; sgn_e is then the mean over
    w_r +- hold u1 (:func:`smooth_sign`), plus :func:`held_resistance_correction`.
    """
    m, r = robot.mass, robot.disk_radius
    inertia = robot.wheel_inertia + m * r * r
    resistance = robot.rolling_resistance_arm * np.maximum(contact_force, 0.0)
    smoothing = robot.friction_smoothing_rate
    return (inertia * u1 - m * r * _dot(heading, robot.gravity)
            + resistance * smooth_sign(rolling_rate, smoothing, hold * u1)
            + held_resistance_correction(inertia, resistance, rolling_rate, u1, hold,
                                         smoothing))


def steering_torque(robot: RobotParameters, u2: Values, steering_rate: Values,
                    contact_force: Values, hold: float = 0.0) -> Values:
    """
    tau_steer = I_s u2 + (2/3) mu [F_c]_+ a_patch sgn_e(w_s) [N m].

    ``hold`` [s]: as for :func:`rolling_torque`.
    """
    scrub = (2.0 / 3.0) * robot.friction_coefficient * np.maximum(contact_force, 0.0) \
        * robot.contact_patch_radius
    smoothing = robot.friction_smoothing_rate
    return (robot.steer_inertia * u2 + scrub * smooth_sign(steering_rate, smoothing, hold * u2)
            + held_resistance_correction(robot.steer_inertia, scrub, steering_rate, u2, hold,
                                         smoothing))


def limit_margin(robot: RobotParameters, magnet_need: Values, wheel: Values,
                 steer: Values) -> Values:
    """Smallest unused fraction of the magnet and both torque limits (< 0: infeasible)."""
    return np.minimum(1.0 - magnet_need / robot.max_magnet_force,
                      np.minimum(1.0 - np.abs(wheel) / robot.max_wheel_torque,
                                 1.0 - np.abs(steer) / robot.max_steer_torque))


@dataclass(frozen=True)
class _Contact:
    """Geometry and motion at the contact point: n, sigma, kappa_n, v and v w_s sigma."""

    normal: np.ndarray
    heading: np.ndarray
    sigma: np.ndarray
    normal_curvature: float
    speed: float
    turn_acceleration: np.ndarray


def _contact(surface: Surface, robot: RobotParameters, position: np.ndarray,
             heading: np.ndarray, rolling_rate: float, steering_rate: float) -> _Contact:
    n, shape = surface.normal_and_shape_operator(np.asarray(position, dtype=float))
    gamma = np.asarray(heading, dtype=float)
    sigma = cross3(n, gamma)
    speed = robot.disk_radius * rolling_rate
    return _Contact(n, gamma, sigma, float(gamma @ shape @ gamma), speed,
                    speed * steering_rate * sigma)


def _adhesion_scale(robot: RobotParameters, contact: _Contact, u1: float) -> float:
    """
    Largest s in [0, 1] with F_req(s u1) <= F_max; the best s if even s = 0 is too much.

    F_req(s) <= F_max  <=>  |s A + B| <= R with A = r u1 gamma, B = v w_s sigma - g_t and
    R = mu (F_max / (SF m) - g . n - v^2 kappa_n): a quadratic in s.
    """
    g = robot.gravity
    g_n = float(g @ contact.normal)
    a_vec = robot.disk_radius * u1 * contact.heading
    b_vec = contact.turn_acceleration - (g - g_n * contact.normal)
    reach = robot.friction_coefficient * (
        robot.max_magnet_force / (robot.safety_factor * robot.mass) - g_n
        - contact.speed ** 2 * contact.normal_curvature)
    aa = float(a_vec @ a_vec)
    ab = float(a_vec @ b_vec)
    bb = float(b_vec @ b_vec)
    if aa == 0.0:
        return 0.0
    if reach < 0.0 or bb - ab * ab / aa > reach * reach:
        # Even the best s leaves the requirement above F_max: take the s closest to it.
        return min(1.0, max(0.0, -ab / aa))
    root = math.sqrt(ab * ab - aa * (bb - reach * reach))
    return min(1.0, max(0.0, (-ab + root) / aa))


def actuate(robot: RobotParameters, surface: Surface, state: DiskState, u1: float,
            u2: float) -> Actuation:
    """
    Torques, magnet setpoint, feasibility and margin for command (u1, u2) in ``state``.

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    surface : Surface
        The surface M (its normal and shape operator at the contact point are used).
    state : DiskState
        Contact point, heading and rates (w_r, w_s) [rad/s].
    u1, u2 : float
        Commanded rolling and steering accelerations [rad/s^2].

    Returns
    -------
    Actuation
        Demand, the outputs sent and the flags (see the module docstring for the model).

    """
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    return _actuate(robot, contact, state.rolling_rate, state.steering_rate, u1, u2)


def _actuate(robot: RobotParameters, contact: _Contact, rolling_rate: float,
             steering_rate: float, u1: float, u2: float,
             magnet_floor: float = 0.0, window: float = 0.0) -> Actuation:
    r = robot.disk_radius
    f_max = robot.max_magnet_force
    n, v, kappa = contact.normal, contact.speed, contact.normal_curvature
    a_t = r * u1 * contact.heading + contact.turn_acceleration
    required = float(required_magnet_force(robot, n, a_t, v, kappa))
    hold = float(holding_force(robot, n))
    need = max(required, hold, magnet_floor, 0.0)
    magnet = min(need, f_max)
    contact_force = float(contact_normal_force(robot, n, v, kappa, magnet))
    wheel_demand = float(rolling_torque(robot, contact.heading, u1, rolling_rate,
                                        contact_force, window))
    steer_demand = float(steering_torque(robot, u2, steering_rate, contact_force, window))
    margin = float(limit_margin(robot, need, wheel_demand, steer_demand))
    limited = required > f_max
    scale = _adhesion_scale(robot, contact, u1) if limited else 1.0
    if limited:
        a_t = r * scale * u1 * contact.heading + contact.turn_acceleration
        wheel = float(rolling_torque(robot, contact.heading, scale * u1, rolling_rate,
                                     contact_force, window))
        steer = float(steering_torque(robot, scale * u2, steering_rate, contact_force,
                                      window))
    else:
        wheel, steer = wheel_demand, steer_demand
    wheel_sent = min(max(wheel, -robot.max_wheel_torque), robot.max_wheel_torque)
    steer_sent = min(max(steer, -robot.max_steer_torque), robot.max_steer_torque)
    g_t = robot.gravity - float(robot.gravity @ n) * n
    return Actuation(
        required_magnet_force=required, holding_force=hold, magnet_need=need,
        magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=contact_force,
        traction_force=robot.mass * float(np.linalg.norm(a_t - g_t)),
        wheel_torque_demand=wheel_demand, steer_torque_demand=steer_demand,
        acceleration_scale=scale, wheel_torque=wheel_sent, steer_torque=steer_sent,
        margin=margin, adhesion_limited=limited,
        torque_saturated=wheel_sent != wheel or steer_sent != steer)


def actuate_ahead(robot: RobotParameters, surface: Surface, state: DiskState,
                  command: Tuple[float, float],
                  upcoming: Sequence[Tuple[float, float]] = (),
                  lead: float = 0.0, window: Optional[float] = None) -> Actuation:
    """
    Compute the actuation for ``command``, the magnet raised to cover ``upcoming`` ones too.

    The magnet cannot follow a step in the requirement at once (coil L/R time constant), and
    the state a setpoint is computed from is already a little old. So the command bridge sets
    the magnet to the largest setpoint of every command in force between the state's stamp
    and a short lookahead; the torques are those of ``command`` alone. ``magnet_need`` and
    ``margin`` count the upcoming requirements uncapped, so a command in force that the magnet
    can hold does not hide an upcoming one (or a stop) that it cannot.

    Torques held over an output period T drift from what the moving robot needs (the gravity
    torque follows the heading, the resistances' smooth sign the rates: from rest the held
    torque carries no pivot scrub at all). With ``lead`` = T / 2 everything is computed for the
    state ``command`` leads to after ``lead`` seconds (the kinematic model (4)-(7)), so that
    the held torque is the mean need over the period to second order in T; the smooth signs of
    the resistances, which change fastest (from rest within w_e / u), are their exact mean over
    the rates swept through in the period (``window``).

    Parameters
    ----------
    robot, surface, state
        As for :func:`actuate`.
    command : (float, float)
        (u1, u2) in force now [rad/s^2].
    upcoming : sequence of (float, float)
        Other commands whose requirement the magnet must already cover.
    lead : float
        Compute for the state this far ahead [s], >= 0 (0: the state as given).
    window : float, optional
        Half the time the torques are held about that state [s], >= 0: the smooth signs are
        averaged over the rates of [lead - window, lead + window] (default ``lead``: the hold
        period [0, 2 lead]; 0: at the state itself). A bridge whose state is older than its
        output instant leads by that age plus half its period, with a window of half its period.

    """
    if lead > 0.0:
        state = integrate_segment(surface, robot.disk_radius, state, command[0], command[1],
                                  lead)
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    rates = (state.rolling_rate, state.steering_rate)
    others = {tuple(u) for u in upcoming} - {tuple(command)}
    floor = max((_actuate(robot, contact, *rates, *u).magnet_need for u in others),
                default=0.0)
    return _actuate(robot, contact, *rates, *command, floor,
                    lead if window is None else window)


def hold(robot: RobotParameters, surface: Surface, state: DiskState) -> Actuation:
    """
    Safe output for a timeout or an e-stop: zero torques, magnet never below holding.

    The setpoint is the one for zero accelerations in the current state, which is at least the
    holding force at rest for the current orientation (and covers the centripetal load of a
    robot still moving).
    """
    return replace(actuate(robot, surface, state, 0.0, 0.0), wheel_torque=0.0,
                   steer_torque=0.0, torque_saturated=False)


def hold_without_state(robot: RobotParameters) -> Actuation:
    """
    Safe output when the state is unknown: zero torques, worst-case holding force.

    The setpoint is :func:`worst_case_holding_force`, capped at ``max_magnet_force`` (flagged
    ``adhesion_limited`` and with a negative margin when the magnet cannot cover it). The contact
    and traction forces are unknown and reported as 0.0.
    """
    need = worst_case_holding_force(robot)
    magnet = min(need, robot.max_magnet_force)
    return Actuation(
        required_magnet_force=need, holding_force=need, magnet_need=need, magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=0.0, traction_force=0.0,
        wheel_torque_demand=0.0, steer_torque_demand=0.0,
        acceleration_scale=0.0, wheel_torque=0.0, steer_torque=0.0,
        margin=1.0 - need / robot.max_magnet_force,
        adhesion_limited=need > robot.max_magnet_force, torque_saturated=False)
