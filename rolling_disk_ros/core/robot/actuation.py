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

The robot and its magnet are :mod:`rolling_disk_ros.core.robot.parameters`; whole plans run through
these functions in :mod:`rolling_disk_ros.core.feasibility.phase_time`; while the disk sticks, the
dynamic model :mod:`rolling_disk_ros.core.robot.contact_dynamics` is the exact inverse of this
torque law.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Optional, Sequence, Tuple, Union

import numpy as np

from rolling_disk_ros.core.model.braking import braking_time
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.integrator import integrate_segment
from rolling_disk_ros.core.robot.parameters import RobotParameters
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
#: :func:`held_sign` takes the mean of tanh over the sweep when the stiffness there times the
#: period, a T, is below this (the lag it corrects is of the order (a T)^2 / 12 of the rate
#: swept, and a T s T^2 / (12 I) from the gravity torque's change: below 1e-13) ...
STIFF_HOLD = 1e-6
#: ... its RK4 substeps keep h x (the largest stiffness over the sweep) below this
#: (RK4 is unstable beyond 2.8; at 0.25 it leaves about 1e-5 of the rate swept) ...
HOLD_STEP = 0.25
#: ... and are at most this many per period (a stiffer resistance than that, at that period,
#: is compensated less exactly) ...
MAX_HOLD_STEPS = 64
#: ... Newton's iterations stop when the end rate misses by less than this share of the rate
#: swept (it converges quadratically: two or three iterations) ...
HOLD_RATE_TOLERANCE = 1e-12
#: ... or after this many.
HOLD_ITERATIONS = 6
#: A scalar, or an array of many samples (every model function below takes either).
Values = Union[float, np.ndarray]


def smooth_sign(rate: Values, smoothing_rate: float) -> Values:
    """tanh(rate / smoothing_rate): the sign of ``rate``, continuous through zero."""
    return np.tanh(rate / smoothing_rate)


def mean_smooth_sign(rate: float, spread: float, smoothing_rate: float) -> float:
    """
    Mean of tanh(w / w_e) over w in [rate - spread, rate + spread] (a float).

    The rates a constant acceleration sweeps through while a torque is held:
    (w_e / 2 h) [ln cosh((w + h) / w_e) - ln cosh((w - h) / w_e)], written with
    ln cosh x = |x| + ln(1 + exp(-2 |x|)) - ln 2 so that nothing overflows or cancels; spreads
    below MIN_SIGN_SPREAD w_e take the midpoint value tanh(w / w_e) (an error below 1e-10).
    """
    x, h = rate / smoothing_rate, abs(spread) / smoothing_rate
    if h < MIN_SIGN_SPREAD:
        return math.tanh(x)
    hi, lo = abs(x + h), abs(x - h)
    return (hi - lo + math.log1p(math.exp(-2.0 * hi)) - math.log1p(math.exp(-2.0 * lo))) \
        / (2.0 * h)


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


def held_sign(inertia: float, resistance: float, rate: float, u: float, hold: float,
              smoothing_rate: float, need_slope: float = 0.0) -> float:
    """
    Return the sign m to compensate R tanh(w / w_e) with, a torque held for T = 2 ``hold``.

    A resistance R tanh(w / w_e) makes the rate stiff: with the held torque tau = I u + R m
    (plus terms that do not depend on the rate), the rate follows I w' = I u + R (m -
    tanh(w / w_e)), whose stiffness R sech^2(w / w_e) / (I w_e) reaches thousands per second at
    rest (the 2 kg wall robot's pivot scrub: 6500 / s). Within the period the rate then falls
    behind the sweep w0 + u t, and what is left at the end of a turn is held against the scrub
    for the whole roll after it. The other needs of the channel change over the period too
    (the gravity torque -m r (g . gamma) while the disk turns): the torque held at their mean
    leaves the rate the excursion -``need_slope`` (t - T / 2) / I, which the stiffness turns into
    a net drift of the order a ``need_slope`` T^3 / (12 I) per period, of one sign all through a
    turn. m is solved so that the period ends exactly at w0 + u T, w0 = ``rate`` - u ``hold``
    the rate at its start, under I w' = I u + R (m - tanh(w / w_e)) - ``need_slope`` (t -
    T / 2): Newton's method on m, the rate and its
    sensitivity to m integrated with RK4 substeps that keep h x stiffness <= HOLD_STEP, from
    the mean of tanh over the sweep (:func:`mean_smooth_sign`).

    Parameters
    ----------
    inertia : float
        I [kg m^2] > 0 (I_a + m r^2 for the wheel of a sticking disk, I_s for the steering).
    resistance : float
        R [N m] >= 0 (f [F_c]_+ or (2/3) mu [F_c]_+ a).
    rate : float
        The rate in the middle of the period [rad/s].
    u : float
        The commanded acceleration [rad/s^2].
    hold : float
        Half the period [s], > 0.
    smoothing_rate : float
        w_e [rad/s].
    need_slope : float
        Rate of change of the channel's other torque needs over the period [N m/s].

    """
    spread = u * hold
    mean = mean_smooth_sign(rate, spread, smoothing_rate)
    if resistance == 0.0 or (spread == 0.0 and need_slope == 0.0):
        return mean
    period = 2.0 * hold
    start, target = rate - spread, rate + spread
    # The stiffness is largest where the sweep comes closest to w = 0.
    nearest = 0.0 if start * target <= 0.0 else min(abs(start), abs(target))
    slope_of_sign = 1.0 - math.tanh(nearest / smoothing_rate) ** 2
    gain = resistance / inertia
    stiffness = gain / smoothing_rate * slope_of_sign
    if stiffness * period <= STIFF_HOLD:
        # tanh is constant over the sweep: its mean is the answer, whatever need_slope.
        return mean
    steps = min(max(math.ceil(stiffness * period / HOLD_STEP), 2), MAX_HOLD_STEPS)
    h = period / steps
    drift = need_slope / inertia
    scale = abs(2.0 * spread) + abs(drift) * period * period
    sign = mean
    for _ in range(HOLD_ITERATIONS):
        w, sensitivity = start, 0.0
        for step in range(steps):
            t0 = step * h - hold
            k_w, k_s = [], []
            for c in (0.0, 0.5, 0.5, 1.0):
                ww = w + c * h * (k_w[-1] if k_w else 0.0)
                ss = sensitivity + c * h * (k_s[-1] if k_s else 0.0)
                t = math.tanh(ww / smoothing_rate)
                k_w.append(u + gain * (sign - t) - drift * (t0 + c * h))
                k_s.append(gain * (1.0 - (1.0 - t * t) / smoothing_rate * ss))
            w += h * (k_w[0] + 2.0 * k_w[1] + 2.0 * k_w[2] + k_w[3]) / 6.0
            sensitivity += h * (k_s[0] + 2.0 * k_s[1] + 2.0 * k_s[2] + k_s[3]) / 6.0
        miss = w - target
        sign -= miss / sensitivity
        if abs(miss) <= HOLD_RATE_TOLERANCE * scale:
            break
    return sign


def rolling_torque(robot: RobotParameters, heading: np.ndarray, u1: Values,
                   rolling_rate: Values, contact_force: Values, hold: float = 0.0,
                   need_slope: float = 0.0) -> Values:
    """
    tau_roll = (I_a + m r^2) u1 - m r (g . gamma) + f_rr [F_c]_+ sgn_e(w_r) [N m].

    ``hold`` [s]: the torque is held for 2 ``hold`` about this state; sgn_e is then
    :func:`held_sign`, which ends the period at the commanded rate (scalars only; ``need_slope``
    [N m/s] the rate of change of the gravity torque over the period).
    """
    m, r = robot.mass, robot.disk_radius
    inertia = robot.wheel_inertia + m * r * r
    resistance = robot.friction_compensation * robot.rolling_resistance_arm \
        * np.maximum(contact_force, 0.0)
    smoothing = robot.friction_smoothing_rate
    sign = held_sign(inertia, float(resistance), float(rolling_rate), float(u1), hold,
                     smoothing, need_slope) if hold > 0.0 \
        else smooth_sign(rolling_rate, smoothing)
    return inertia * u1 - m * r * _dot(heading, robot.gravity) + resistance * sign


def steering_torque(robot: RobotParameters, u2: Values, steering_rate: Values,
                    contact_force: Values, hold: float = 0.0) -> Values:
    """
    tau_steer = I_s u2 + (2/3) mu [F_c]_+ a_patch sgn_e(w_s) [N m].

    ``hold`` [s]: as for :func:`rolling_torque`.
    """
    scrub = robot.friction_compensation * (2.0 / 3.0) * robot.friction_coefficient \
        * np.maximum(contact_force, 0.0) * robot.contact_patch_radius
    smoothing = robot.friction_smoothing_rate
    sign = held_sign(robot.steer_inertia, float(scrub), float(steering_rate), float(u2), hold,
                     smoothing) if hold > 0.0 else smooth_sign(steering_rate, smoothing)
    return robot.steer_inertia * u2 + scrub * sign


def limit_margin(robot: RobotParameters, magnet_need: Values, wheel: Values,
                 steer: Values) -> Values:
    """Smallest unused fraction of the magnet and both torque limits (< 0: infeasible)."""
    return np.minimum(1.0 - magnet_need / robot.max_magnet_force,
                      np.minimum(1.0 - np.abs(wheel) / robot.max_wheel_torque,
                                 1.0 - np.abs(steer) / robot.max_steer_torque))


@dataclass(frozen=True)
class _Contact:
    """
    Geometry and motion at the contact point, as plain floats (the scalar law's input).

    n, gamma and sigma = n x gamma are 3-tuples; kappa_n, v = r w_r and v w_s (the turning
    acceleration's size along sigma) are floats.
    """

    normal: Tuple[float, float, float]
    heading: Tuple[float, float, float]
    sigma: Tuple[float, float, float]
    normal_curvature: float
    speed: float
    turn_rate: float


def _contact(surface: Surface, robot: RobotParameters, position: np.ndarray,
             heading: np.ndarray, rolling_rate: float, steering_rate: float) -> _Contact:
    n, shape = surface.normal_and_shape_operator(np.asarray(position, dtype=float))
    n0, n1, n2 = n.tolist()
    h0, h1, h2 = np.asarray(heading, dtype=float).tolist()
    (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = shape.tolist()
    kappa = (h0 * (s00 * h0 + s01 * h1 + s02 * h2) + h1 * (s10 * h0 + s11 * h1 + s12 * h2)
             + h2 * (s20 * h0 + s21 * h1 + s22 * h2))
    speed = robot.disk_radius * float(rolling_rate)
    return _Contact((n0, n1, n2), (h0, h1, h2),
                    (n1 * h2 - n2 * h1, n2 * h0 - n0 * h2, n0 * h1 - n1 * h0), kappa, speed,
                    speed * float(steering_rate))


def _adhesion_scale(robot: RobotParameters, contact: _Contact, u1: float, g_n: float,
                    g_t: Tuple[float, float, float]) -> float:
    """
    Largest s in [0, 1] with F_req(s u1) <= F_max; the best s if even s = 0 is too much.

    F_req(s) <= F_max  <=>  |s A + B| <= R with A = r u1 gamma, B = v w_s sigma - g_t and
    R = mu (F_max / (SF m) - g . n - v^2 kappa_n): a quadratic in s.
    """
    ru1 = robot.disk_radius * u1
    a0, a1, a2 = (ru1 * h for h in contact.heading)
    turn = contact.turn_rate
    b0, b1, b2 = (turn * s - g for s, g in zip(contact.sigma, g_t))
    reach = robot.friction_coefficient * (
        robot.max_magnet_force / (robot.safety_factor * robot.mass) - g_n
        - contact.speed ** 2 * contact.normal_curvature)
    aa = a0 * a0 + a1 * a1 + a2 * a2
    ab = a0 * b0 + a1 * b1 + a2 * b2
    bb = b0 * b0 + b1 * b1 + b2 * b2
    if aa == 0.0:
        return 0.0
    if reach < 0.0 or bb - ab * ab / aa > reach * reach:
        # Even the best s leaves the requirement above F_max: take the s closest to it.
        return min(1.0, max(0.0, -ab / aa))
    root = math.sqrt(ab * ab - aa * (bb - reach * reach))
    return min(1.0, max(0.0, (-ab + root) / aa))


def actuate(robot: RobotParameters, surface: Surface, state: DiskState, u1: float,
            u2: float, extra_traction: float = 0.0) -> Actuation:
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
    extra_traction : float
        Tangential force [N] >= 0 the contact carries beyond the model's (learnt by
        :class:`~rolling_disk_ros.core.control.wheel_integral.WheelIntegral`): the magnet need
        grows by SF ``extra_traction`` / mu (0: the law as it is).

    Returns
    -------
    Actuation
        Demand, the outputs sent and the flags (see the module docstring for the model).

    """
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    return _actuate(robot, contact, state.rolling_rate, state.steering_rate, u1, u2,
                    extra_traction=extra_traction)


def _actuate(robot: RobotParameters, contact: _Contact, rolling_rate: float,
             steering_rate: float, u1: float, u2: float,
             magnet_floor: float = 0.0, window: float = 0.0,
             headings: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None,
             extra_traction: float = 0.0) -> Actuation:
    """
    Apply the module docstring's law to one state, in plain floats.

    The same formulas as the array functions above (:func:`required_magnet_force`,
    :func:`holding_force`, :func:`contact_normal_force`, :func:`rolling_torque`,
    :func:`steering_torque`, :func:`limit_margin`), written out on the components: the bridge
    runs this at every output, where numpy's per-call cost on 3-vectors would dominate. With a
    ``window`` > 0 (:func:`actuate_ahead`) the resistances are :func:`held_sign`'s and the
    gravity torque is the mean over ``headings`` (the start, middle and end of the hold), as in
    :func:`rolling_torque` and :func:`steering_torque`. ``extra_traction``: as for
    :func:`actuate`.
    """
    m, r, mu = robot.mass, robot.disk_radius, robot.friction_coefficient
    f_max = robot.max_magnet_force
    sf_m = robot.safety_factor * m
    g0, g1, g2 = robot.gravity_components
    n0, n1, n2 = contact.normal
    h0, h1, h2 = contact.heading
    s0, s1, s2 = contact.sigma
    v, kappa, turn = contact.speed, contact.normal_curvature, contact.turn_rate
    centripetal = v * v * kappa
    g_n = g0 * n0 + g1 * n1 + g2 * n2
    gt0, gt1, gt2 = g0 - g_n * n0, g1 - g_n * n1, g2 - g_n * n2
    # a_t - g_t with a_t = r u1 gamma + v w_s sigma.
    ru1 = r * u1
    d0 = ru1 * h0 + turn * s0 - gt0
    d1 = ru1 * h1 + turn * s1 - gt1
    d2 = ru1 * h2 + turn * s2 - gt2
    traction = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    required = sf_m * (traction / mu + g_n + centripetal)
    hold_force = max(0.0, sf_m * (math.sqrt(gt0 * gt0 + gt1 * gt1 + gt2 * gt2) / mu + g_n))
    need = max(required, hold_force, magnet_floor, 0.0) \
        + robot.safety_factor * extra_traction / mu
    magnet = min(need, f_max)
    contact_force = magnet - m * (g_n + centripetal)
    pressed = max(contact_force, 0.0)
    wheel_slope = robot.wheel_inertia + m * r * r
    # The share c of each resistance the law compensates (and believes in, for held_sign).
    share = robot.friction_compensation
    rolling_arm = share * robot.rolling_resistance_arm * pressed
    scrub_torque = share * (2.0 / 3.0) * mu * pressed * robot.contact_patch_radius

    smoothing = robot.friction_smoothing_rate
    gravity_torque = m * r * (g0 * h0 + g1 * h1 + g2 * h2)
    slope = 0.0
    if headings is not None:
        # The gravity torque's mean over the hold (Simpson) and its rate of change.
        (f0, f1, f2), (c0, c1, c2), (l0, l1, l2) = (h.tolist() for h in headings)
        gravity_torque = m * r * (g0 * (f0 + 4.0 * c0 + l0) + g1 * (f1 + 4.0 * c1 + l1)
                                  + g2 * (f2 + 4.0 * c2 + l2)) / 6.0
        slope = -m * r * (g0 * (l0 - f0) + g1 * (l1 - f1) + g2 * (l2 - f2)) / (2.0 * window)

    def resistances(a1: float, a2: float) -> Tuple[float, float]:
        """Return the rolling resistance and pivot scrub [N m] under (a1, a2) held over window."""
        if window <= 0.0:
            return (rolling_arm * math.tanh(rolling_rate / smoothing),
                    scrub_torque * math.tanh(steering_rate / smoothing))
        return (rolling_arm * held_sign(wheel_slope, rolling_arm, rolling_rate, a1, window,
                                        smoothing, slope),
                scrub_torque * held_sign(robot.steer_inertia, scrub_torque, steering_rate, a2,
                                         window, smoothing))

    rolling_resistance, scrub = resistances(u1, u2)
    wheel_demand = wheel_slope * u1 - gravity_torque + rolling_resistance
    steer_demand = robot.steer_inertia * u2 + scrub
    margin = min(1.0 - need / f_max, 1.0 - abs(wheel_demand) / robot.max_wheel_torque,
                 1.0 - abs(steer_demand) / robot.max_steer_torque)
    limited = required > f_max
    if limited:
        scale = _adhesion_scale(robot, contact, u1, g_n, (gt0, gt1, gt2))
        ru1 = r * scale * u1
        d0 = ru1 * h0 + turn * s0 - gt0
        d1 = ru1 * h1 + turn * s1 - gt1
        d2 = ru1 * h2 + turn * s2 - gt2
        traction = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if window > 0.0:
            rolling_resistance, scrub = resistances(scale * u1, scale * u2)
        wheel = wheel_slope * (scale * u1) - gravity_torque + rolling_resistance
        steer = robot.steer_inertia * (scale * u2) + scrub
    else:
        scale = 1.0
        wheel, steer = wheel_demand, steer_demand
    wheel_sent = min(max(wheel, -robot.max_wheel_torque), robot.max_wheel_torque)
    steer_sent = min(max(steer, -robot.max_steer_torque), robot.max_steer_torque)
    return Actuation(
        required_magnet_force=required, holding_force=hold_force, magnet_need=need,
        magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=contact_force,
        traction_force=m * traction,
        wheel_torque_demand=wheel_demand, steer_torque_demand=steer_demand,
        acceleration_scale=scale, wheel_torque=wheel_sent, steer_torque=steer_sent,
        margin=margin, adhesion_limited=limited,
        torque_saturated=wheel_sent != wheel or steer_sent != steer)


def actuate_ahead(robot: RobotParameters, surface: Surface, state: DiskState,
                  command: Tuple[float, float],
                  upcoming: Sequence[Tuple[float, float]] = (),
                  lead: float = 0.0, window: Optional[float] = None,
                  extra_traction: float = 0.0) -> Actuation:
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
    the held torque is the mean need over the period to second order in T. Over the hold
    [lead - window, lead + window] the gravity torque is averaged by Simpson's rule and each
    resistance is compensated with :func:`held_sign`, so that the period ends at the
    commanded rates despite the stiffness the resistances give them (docs/dynamics.md).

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
        Half the time the torques are held about that state [s], at most ``lead`` (default
        ``lead``: the hold period [0, 2 lead]; 0: the law at that state alone). A bridge whose
        state is older than its output instant leads by that age plus half its period, with a
        window of half its period.
    extra_traction : float
        As for :func:`actuate` [N].

    """
    window = lead if window is None else min(window, lead)
    headings = None
    if lead > 0.0:
        u1, u2 = command
        if window > 0.0:
            # Simpson's rule for the mean of g . gamma over the hold [lead - window, lead +
            # window]: its error is O(window^4), where the mid-period heading's O(window^2)
            # has one sign all through a turn and adds up in w_r.
            first = integrate_segment(surface, robot.disk_radius, state, u1, u2,
                                      lead - window) if lead > window else state
            state = integrate_segment(surface, robot.disk_radius, first, u1, u2, window)
            last = integrate_segment(surface, robot.disk_radius, state, u1, u2, window)
            headings = (first.heading, state.heading, last.heading)
        else:
            state = integrate_segment(surface, robot.disk_radius, state, u1, u2, lead)
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    rates = (state.rolling_rate, state.steering_rate)
    others = {tuple(u) for u in upcoming} - {tuple(command)}
    floor = max((_actuate(robot, contact, *rates, *u).magnet_need for u in others),
                default=0.0)
    return _actuate(robot, contact, *rates, *command, floor, window, headings, extra_traction)


def brake_and_hold(robot: RobotParameters, surface: Surface, state: DiskState, period: float,
                   deceleration: float, extra_traction: float = 0.0) -> Actuation:
    """
    Safe output with nothing commanded (idle, watchdog, inactive): brake to rest, then hold.

    The commanded accelerations are u = -(w_r, w_s) / max(D, ``period``), with D the shortest
    time that brings both rates to zero together within ``deceleration``
    (:func:`~rolling_disk_ros.core.model.braking.braking_time`): both rates fall uniformly (the
    disk stops on the curve it was on), and once a rate is within ``deceleration`` x ``period`` of
    zero the next output period ends at rest. That last period leaves the resistances
    uncompensated (the law at rates zero): they only help to stop the disk, and static friction
    holds it, whatever the real contact force. Compensating them with the smooth sign of a rate
    within a few w_e of zero would turn a believed contact force above the real one (a weaker
    magnet) into a negative damping (1 - F_real / F_believed) R / (I w_e) that spins the disk up
    at rest. At rest u = 0, and the torques are the law's for it:
    tau_roll = -m r (g . gamma) (the wheel holds the robot against gravity along its heading:
    m r |g| heading up a wall), tau_steer = 0, clamped to the limits; the magnet setpoint is the
    law's (at least the holding force). On a floor at rest both torques are zero.

    Parameters
    ----------
    robot, surface, state
        As for :func:`actuate`.
    period : float
        The output period [s], > 0: the shortest braking.
    deceleration : float
        Bound on |u1| and |u2| while braking [rad/s^2], > 0.
    extra_traction : float
        As for :func:`actuate` [N].

    """
    duration = max(braking_time(state.rolling_rate, state.steering_rate, deceleration,
                                deceleration), period)
    u1, u2 = -state.rolling_rate / duration, -state.steering_rate / duration
    if duration == period:
        state = replace(state, rolling_rate=0.0, steering_rate=0.0)
    return actuate(robot, surface, state, u1, u2, extra_traction)


def hold(robot: RobotParameters, surface: Surface, state: DiskState) -> Actuation:
    """
    Safe output for an e-stop or a shutdown: zero torques, magnet never below holding.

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
