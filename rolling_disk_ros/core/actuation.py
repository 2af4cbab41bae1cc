"""
From commanded accelerations (u1, u2) to wheel and steering torques and a magnet setpoint.

The robot is treated as a point mass m at the contact point x, carried by a disk of radius r
(DESIGN.md section 6, reference/math_numerics.md sections 5.2 and 5.3). With the body frame
(gamma, sigma = n x gamma, n), the speed v = r w_r and the normal curvature
kappa_n = gamma^T N gamma, the contact point accelerates by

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

The magnet itself (:class:`MagnetModel`) follows F(I) = F_sat tanh(k I^2 / F_sat): k I^2 for
small currents (force proportional to B^2, B to the current), saturating at F_sat.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Callable, Optional, Sequence, Tuple, Union

import numpy as np

from rolling_disk_ros.core.dynamics import cross3, DiskState
from rolling_disk_ros.core.errors import InfeasiblePlanError, InvalidParameterError
from rolling_disk_ros.core.integrator import simulate, Trajectory
from rolling_disk_ros.core.plane_section import ROLL_SUBSEGMENTS
from rolling_disk_ros.core.planner import Plan, plan_maneuver, SURFACE_TOLERANCE
from rolling_disk_ros.core.surfaces import Surface

#: Samples per phase when a plan is run through the model (switch instants are always sampled).
SAMPLES_PER_PHASE = 200
#: Default smallest margin (unused fraction of every limit) that ``phase_time: auto`` keeps.
DEFAULT_PLAN_MARGIN = 0.1
#: The auto phase time is found to this relative precision.
PHASE_TIME_TOLERANCE = 1e-3
#: Doublings / halvings of the phase time tried while bracketing the shortest feasible one.
MAX_BRACKET_STEPS = 40
#: Geometric check points above the bisected phase time that must be feasible as well.
CHECK_POINTS = 16


def _check(name: str, value: float, allowed: str, ok: Callable[[float], bool]) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, allowed) from None
    if not (math.isfinite(number) and ok(number)):
        raise InvalidParameterError(name, value, allowed)
    return number


@dataclass(frozen=True)
class MagnetModel:
    """
    Electromagnet force as a function of coil current, F(I) = F_sat tanh(k I^2 / F_sat).

    For small currents F = k I^2 (pole flux proportional to the current, force to its square;
    reference/math_numerics.md section 5.2 gives k = mu0 N^2 A / (4 g^2) for a U-core with pole
    area A and air gap g); the iron saturates and the force levels off at F_sat.

    Attributes
    ----------
    gain : float
        k [N/A^2], > 0.
    saturation_force : float
        F_sat [N], > 0.

    """

    gain: float
    saturation_force: float

    def __post_init__(self) -> None:
        """Validate both constants."""
        _check('magnet_gain', self.gain, 'a finite number > 0 [N/A^2]', lambda v: v > 0.0)
        _check('magnet_saturation_force', self.saturation_force, 'a finite number > 0 [N]',
               lambda v: v > 0.0)

    def force(self, current: float) -> float:
        """Pull force [N] at coil current ``current`` [A] (either sign: F depends on I^2)."""
        return self.saturation_force * math.tanh(self.gain * current * current
                                                 / self.saturation_force)

    def current(self, force: float) -> float:
        """
        Coil current [A] >= 0 giving ``force`` [N]: sqrt(F_sat atanh(F / F_sat) / k).

        Raises
        ------
        ValueError
            If ``force`` is negative or not below the saturation force.

        """
        if not 0.0 <= force < self.saturation_force:
            raise ValueError(f'magnet force {force!r} N is outside [0, {self.saturation_force}) N')
        return math.sqrt(self.saturation_force * math.atanh(force / self.saturation_force)
                         / self.gain)


@dataclass(frozen=True, eq=False)
class RobotParameters:
    """
    Physical parameters and limits of a magnetic-adhesion rolling robot (SI units).

    The field names are the command bridge's node parameter names; every error names the field.

    Attributes
    ----------
    mass : float
        m [kg], > 0.
    disk_radius : float
        r [m], > 0.
    friction_coefficient : float
        Static mu of the tread on the surface, > 0.
    gravity : ndarray, shape (3,)
        g in the odom frame [m/s^2].
    max_wheel_torque, max_steer_torque : float
        Torque limits [N m], > 0.
    max_magnet_force : float
        Largest magnet pull [N], > 0 and below ``magnet.saturation_force``.
    magnet : MagnetModel
        Force-current map of the electromagnet.
    safety_factor : float
        SF >= 1 applied to the required magnet force.
    wheel_inertia, steer_inertia : float, optional
        I_a about the axle and I_s about the normal [kg m^2], > 0; None (or 0.0) gives the solid
        disk values m r^2 / 2 and m r^2 / 4.
    rolling_resistance_arm : float
        Lever arm f_rr of the normal force [m], >= 0 (steel on steel 0.5 mm, plastic 2 mm).
    contact_patch_radius : float
        Radius a_patch of the contact patch for the pivot-scrub torque [m], >= 0.
    friction_smoothing_rate : float
        w_e of the smooth sign tanh(w / w_e) of both resistances [rad/s], > 0.

    """

    mass: float
    disk_radius: float
    friction_coefficient: float
    gravity: np.ndarray
    max_wheel_torque: float
    max_steer_torque: float
    max_magnet_force: float
    magnet: MagnetModel
    safety_factor: float = 1.25
    wheel_inertia: Optional[float] = None
    steer_inertia: Optional[float] = None
    rolling_resistance_arm: float = 0.0
    contact_patch_radius: float = 0.0
    friction_smoothing_rate: float = 0.01

    def __post_init__(self) -> None:
        """Validate every field and fill in the solid-disk inertias."""
        positive = 'a finite number > 0'
        for name, unit in (('mass', 'kg'), ('disk_radius', 'm'), ('friction_coefficient', ''),
                           ('max_wheel_torque', 'N m'), ('max_steer_torque', 'N m'),
                           ('max_magnet_force', 'N'), ('friction_smoothing_rate', 'rad/s')):
            _check(name, getattr(self, name), f'{positive} {unit}'.strip(), lambda v: v > 0.0)
        for name in ('rolling_resistance_arm', 'contact_patch_radius'):
            _check(name, getattr(self, name), 'a finite number >= 0 m', lambda v: v >= 0.0)
        _check('safety_factor', self.safety_factor, 'a finite number >= 1', lambda v: v >= 1.0)
        if self.max_magnet_force >= self.magnet.saturation_force:
            raise InvalidParameterError(
                'max_magnet_force', self.max_magnet_force,
                f'below magnet_saturation_force = {self.magnet.saturation_force} N')
        g = np.asarray(self.gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise InvalidParameterError('gravity', self.gravity, 'three finite numbers [m/s^2]')
        object.__setattr__(self, 'gravity', g)
        mr2 = self.mass * self.disk_radius ** 2
        for name, default in (('wheel_inertia', 0.5 * mr2), ('steer_inertia', 0.25 * mr2)):
            value = getattr(self, name)
            if value is None or value == 0.0:
                object.__setattr__(self, name, default)
            else:
                _check(name, value, 'a finite number > 0 kg m^2 (0.0: solid disk)',
                       lambda v: v > 0.0)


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


#: A scalar, or an array of many samples (every model function below takes either).
Values = Union[float, np.ndarray]


def smooth_sign(rate: Values, smoothing_rate: float) -> Values:
    """tanh(rate / smoothing_rate): the sign of ``rate``, continuous through zero."""
    return np.tanh(rate / smoothing_rate)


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


def rolling_torque(robot: RobotParameters, heading: np.ndarray, u1: Values,
                   rolling_rate: Values, contact_force: Values) -> Values:
    """tau_roll = (I_a + m r^2) u1 - m r (g . gamma) + f_rr [F_c]_+ sgn_e(w_r) [N m]."""
    m, r = robot.mass, robot.disk_radius
    return ((robot.wheel_inertia + m * r * r) * u1 - m * r * _dot(heading, robot.gravity)
            + robot.rolling_resistance_arm * np.maximum(contact_force, 0.0)
            * smooth_sign(rolling_rate, robot.friction_smoothing_rate))


def steering_torque(robot: RobotParameters, u2: Values, steering_rate: Values,
                    contact_force: Values) -> Values:
    """tau_steer = I_s u2 + (2/3) mu [F_c]_+ a_patch sgn_e(w_s) [N m]."""
    scrub = (2.0 / 3.0) * robot.friction_coefficient * np.maximum(contact_force, 0.0) \
        * robot.contact_patch_radius
    return robot.steer_inertia * u2 + scrub * smooth_sign(steering_rate,
                                                          robot.friction_smoothing_rate)


def _margin(robot: RobotParameters, magnet_need: Values, wheel: Values,
            steer: Values) -> Values:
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
             magnet_floor: float = 0.0) -> Actuation:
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
                                        contact_force))
    steer_demand = float(steering_torque(robot, u2, steering_rate, contact_force))
    margin = float(_margin(robot, need, wheel_demand, steer_demand))
    limited = required > f_max
    scale = _adhesion_scale(robot, contact, u1) if limited else 1.0
    if limited:
        a_t = r * scale * u1 * contact.heading + contact.turn_acceleration
        wheel = float(rolling_torque(robot, contact.heading, scale * u1, rolling_rate,
                                     contact_force))
        steer = float(steering_torque(robot, scale * u2, steering_rate, contact_force))
    else:
        wheel, steer = wheel_demand, steer_demand
    wheel_sent = min(max(wheel, -robot.max_wheel_torque), robot.max_wheel_torque)
    steer_sent = min(max(steer, -robot.max_steer_torque), robot.max_steer_torque)
    g_t = robot.gravity - float(robot.gravity @ n) * n
    return Actuation(
        required_magnet_force=required, holding_force=hold, magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=contact_force,
        traction_force=robot.mass * float(np.linalg.norm(a_t - g_t)),
        wheel_torque_demand=wheel_demand, steer_torque_demand=steer_demand,
        acceleration_scale=scale, wheel_torque=wheel_sent, steer_torque=steer_sent,
        margin=margin, adhesion_limited=limited,
        torque_saturated=wheel_sent != wheel or steer_sent != steer)


def actuate_ahead(robot: RobotParameters, surface: Surface, state: DiskState,
                  command: Tuple[float, float],
                  upcoming: Sequence[Tuple[float, float]] = ()) -> Actuation:
    """
    Compute the actuation for ``command``, the magnet raised to cover ``upcoming`` ones too.

    The magnet cannot follow a step in the requirement at once (coil L/R time constant), and
    the state a setpoint is computed from is already a little old. So the command bridge sets
    the magnet to the largest setpoint of every command in force between the state's stamp
    and a short lookahead; the torques are those of ``command`` alone.

    Parameters
    ----------
    robot, surface, state
        As for :func:`actuate`.
    command : (float, float)
        (u1, u2) in force now [rad/s^2].
    upcoming : sequence of (float, float)
        Other commands whose requirement the magnet must already cover.

    """
    contact = _contact(surface, robot, state.position, state.heading, state.rolling_rate,
                       state.steering_rate)
    rates = (state.rolling_rate, state.steering_rate)
    others = {tuple(u) for u in upcoming} - {tuple(command)}
    floor = max((_actuate(robot, contact, *rates, *u).magnet_force for u in others),
                default=0.0)
    return _actuate(robot, contact, *rates, *command, floor)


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
        required_magnet_force=need, holding_force=need, magnet_force=magnet,
        magnet_current=robot.magnet.current(magnet), contact_force=0.0, traction_force=0.0,
        wheel_torque_demand=0.0, steer_torque_demand=0.0,
        acceleration_scale=0.0, wheel_torque=0.0, steer_torque=0.0,
        margin=1.0 - need / robot.max_magnet_force,
        adhesion_limited=need > robot.max_magnet_force, torque_saturated=False)


@dataclass(frozen=True)
class PlanLoad:
    """
    Peak loads of a plan run through the actuation model.

    Attributes
    ----------
    phase_time : float
        The plan's phase time T [s] (0.0 for the static evaluation).
    peak_wheel_torque, peak_steer_torque : float
        Largest |tau_roll| and |tau_steer| demanded [N m].
    peak_magnet_force : float
        Largest max(F_req, F_hold, 0) [N] (what the plan needs, before the cap).
    min_margin : float
        Smallest margin over the plan (negative: infeasible somewhere).
    min_margin_time : float
        Time of the smallest margin since the plan's start [s].
    min_margin_position : tuple of float
        Contact point there [m].
    samples : int
        Number of (state, command) pairs evaluated.

    """

    phase_time: float
    peak_wheel_torque: float
    peak_steer_torque: float
    peak_magnet_force: float
    min_margin: float
    min_margin_time: float
    min_margin_position: Tuple[float, float, float]
    samples: int

    @property
    def feasible(self) -> bool:
        """Whether every sample of the plan is within every limit."""
        return self.min_margin >= 0.0


def _sample(surface: Surface, robot: RobotParameters, plan: Plan,
            samples_per_phase: int) -> Trajectory:
    step = plan.duration / (max(len(plan.phases), 1) * samples_per_phase)
    return simulate(surface, robot.disk_radius, plan.start, plan.segments, sample_time=step)


@dataclass(frozen=True, eq=False)
class _Samples:
    """A sampled plan as arrays, each sample twice: with the input before and after it."""

    times: np.ndarray
    positions: np.ndarray
    normals: np.ndarray
    headings: np.ndarray
    curvatures: np.ndarray
    rates: np.ndarray
    inputs: np.ndarray
    turn: np.ndarray


def _samples(surface: Surface, robot: RobotParameters, trajectory: Trajectory) -> _Samples:
    normals, curvatures = [], []
    for x, gamma in zip(trajectory.positions, trajectory.headings):
        n, shape = surface.normal_and_shape_operator(x)
        normals.append(n)
        curvatures.append(float(gamma @ shape @ gamma))
    normals = np.array(normals)
    before = np.vstack((trajectory.inputs[:1], trajectory.inputs[:-1]))
    # v w_s sigma at speed-up 1 (it scales with the square of the speed-up).
    turn = (robot.disk_radius * trajectory.rates[:, 0] * trajectory.rates[:, 1])[:, None] \
        * np.cross(normals, trajectory.headings)

    def twice(a: np.ndarray) -> np.ndarray:
        return np.concatenate((a, a))

    return _Samples(twice(trajectory.times), twice(trajectory.positions), twice(normals),
                    twice(trajectory.headings), twice(np.array(curvatures)),
                    twice(trajectory.rates), np.concatenate((before, trajectory.inputs)),
                    twice(turn))


def _load(robot: RobotParameters, samples: _Samples, speedup: float,
          phase_time: float) -> PlanLoad:
    """
    Evaluate the sampled plan run ``speedup`` times faster (rates x k, inputs x k^2).

    At every sample both the input before and after it are evaluated, so that the switch
    instants of the bang-bang profile, where the loads jump, are covered exactly. These are the
    model functions :func:`actuate` uses, on arrays: the demand, before scaling or clamping.
    """
    k2 = speedup * speedup
    w_r, w_s = speedup * samples.rates[:, 0], speedup * samples.rates[:, 1]
    u1, u2 = k2 * samples.inputs[:, 0], k2 * samples.inputs[:, 1]
    speed = robot.disk_radius * w_r
    n, kappa = samples.normals, samples.curvatures
    a_t = (robot.disk_radius * u1)[:, None] * samples.headings + k2 * samples.turn
    required = required_magnet_force(robot, n, a_t, speed, kappa)
    need = np.maximum(np.maximum(required, holding_force(robot, n)), 0.0)
    contact = contact_normal_force(robot, n, speed, kappa,
                                   np.minimum(need, robot.max_magnet_force))
    wheel = rolling_torque(robot, samples.headings, u1, w_r, contact)
    steer = steering_torque(robot, u2, w_s, contact)
    margin = _margin(robot, need, wheel, steer)
    i = int(np.argmin(margin))
    return PlanLoad(float(phase_time), float(np.max(np.abs(wheel))),
                    float(np.max(np.abs(steer))), float(np.max(need)), float(margin[i]),
                    float(samples.times[i]) / speedup if speedup else 0.0,
                    tuple(float(c) for c in samples.positions[i]), int(margin.size))


def plan_load(robot: RobotParameters, surface: Surface, plan: Plan,
              samples_per_phase: int = SAMPLES_PER_PHASE) -> PlanLoad:
    """
    Run a whole plan through :func:`actuate`: peak torques, peak magnet force, least margin.

    The plan is integrated with :func:`~rolling_disk_ros.core.integrator.simulate` and sampled
    ``samples_per_phase`` times per phase plus at every switch, where both the input before and
    after the switch are evaluated. On a plane every load is piecewise monotone between those
    instants, so its peaks are exact; on curved surfaces they are exact to the sampling.
    """
    trajectory = _sample(surface, robot, plan, samples_per_phase)
    phase_time = plan.phases[0].duration if plan.phases else 0.0
    return _load(robot, _samples(surface, robot, trajectory), 1.0, phase_time)


def shortest_feasible_phase_time(
        robot: RobotParameters, surface: Surface, start_position: np.ndarray,
        start_heading: np.ndarray, goal_position: np.ndarray, goal_heading: np.ndarray,
        margin: float = DEFAULT_PLAN_MARGIN, initial_phase_time: float = 2.0,
        surface_tolerance: float = SURFACE_TOLERANCE,
        samples_per_phase: int = SAMPLES_PER_PHASE,
        path: str = 'geodesic',
        section_segments: int = ROLL_SUBSEGMENTS) -> Tuple[float, Plan, PlanLoad]:
    """
    Find the shortest phase time T whose plan keeps at least ``margin`` on every limit.

    Time scaling: the plan for phase time T is the plan for T0 run k = T0 / T times faster. Its
    path and headings at the normalised time t / T do not depend on T ((4)-(5) are homogeneous of
    degree one in the rates), rates scale by k and accelerations by k^2. So the plan is
    integrated once and evaluated for every candidate T, and the static case (k = 0: the robot
    at rest at every point of the path) is the limit T -> infinity.

    What is searched, and why bisection is sound: with c = k^2, the magnet requirement at every
    sample is |c A - g_t| / mu + g . n + c V kappa_n, convex in c, and so is its maximum over the
    plan; the inertial and gravity torques c U - m r (g . gamma) are affine in c, their
    magnitudes convex. A convex function below a bound at c = 0 stays below it on an interval
    [0, c*]: the feasible T form [T*, infinity). Only the two resistance terms (proportional to
    the contact force, with the smooth sign) break exact convexity, so the search guards itself:
    it brackets T* by halving / doubling from ``initial_phase_time``, bisects on log T to
    ``PHASE_TIME_TOLERANCE``, then checks ``CHECK_POINTS`` geometric points between the result
    and the largest phase time checked, and bisects again above any that fails.

    Parameters
    ----------
    robot : RobotParameters
        The robot (its ``disk_radius`` is the planner's r).
    surface : Surface
        The surface M.
    start_position, start_heading, goal_position, goal_heading : array_like, shape (3,)
        As for :func:`~rolling_disk_ros.core.planner.plan_maneuver`.
    margin : float
        Smallest unused fraction of every limit to keep, in [0, 1).
    initial_phase_time : float
        Where the bracketing starts [s], > 0.
    surface_tolerance : float
        As for :func:`~rolling_disk_ros.core.planner.plan_maneuver`.
    samples_per_phase : int
        As for :func:`plan_load`.
    path, section_segments
        As for :func:`~rolling_disk_ros.core.planner.plan_maneuver` (the time scaling holds
        for either path: w_s = kappa_g v scales with the rates).

    Returns
    -------
    (T, plan, load) : float, Plan, PlanLoad
        The phase time [s], its plan and its loads (``load.min_margin >= margin``).

    Raises
    ------
    InvalidParameterError
        ``margin`` outside [0, 1) or a non-positive ``initial_phase_time``.
    InfeasiblePlanError
        No phase time can work: at rest somewhere on the path the robot already needs more than
        the limits allow (for instance a magnet too weak to hold it, or a wheel motor too weak to
        hold it against gravity). The message says where and what.
    PlanningError
        An invalid start or goal pose.

    """
    margin = _check('margin', margin, 'a number in [0, 1)', lambda v: 0.0 <= v < 1.0)
    t0 = _check('initial_phase_time', initial_phase_time, 'a finite number > 0 s',
                lambda v: v > 0.0)

    def make(phase_time: float) -> Plan:
        return plan_maneuver(surface, robot.disk_radius, start_position, start_heading,
                             goal_position, goal_heading, phase_time, surface_tolerance, path,
                             section_segments)

    plan = make(t0)
    if not plan.phases:
        return t0, plan, plan_load(robot, surface, plan, samples_per_phase)
    samples = _samples(surface, robot, _sample(surface, robot, plan, samples_per_phase))

    def load(phase_time: float) -> PlanLoad:
        return _load(robot, samples, t0 / phase_time if phase_time else 0.0, phase_time)

    def ok(phase_time: float) -> bool:
        return load(phase_time).min_margin >= margin

    static = _load(robot, samples, 0.0, 0.0)
    if static.min_margin < margin:
        raise InfeasiblePlanError(_static_reason(robot, static, margin))
    hi = t0
    steps = 0
    while not ok(hi):
        hi *= 2.0
        steps += 1
        if steps > MAX_BRACKET_STEPS:
            raise InfeasiblePlanError(f'no phase time up to {hi:g} s keeps a margin of {margin:g}')
    top = hi
    lo = hi / 2.0
    while ok(lo):
        hi, lo = lo, lo / 2.0
        steps += 1
        if steps > 2 * MAX_BRACKET_STEPS:
            return hi, make(hi), load(hi)
    for _ in range(MAX_BRACKET_STEPS):
        while hi / lo - 1.0 > PHASE_TIME_TOLERANCE:
            mid = math.sqrt(lo * hi)
            if ok(mid):
                hi = mid
            else:
                lo = mid
        failing = [t for t in np.geomspace(hi, top, CHECK_POINTS)[1:] if not ok(t)]
        if not failing:
            break
        lo = max(failing)
        hi = min(t for t in np.geomspace(hi, top, CHECK_POINTS) if t > lo)
    return hi, make(hi), load(hi)


def _static_reason(robot: RobotParameters, static: PlanLoad, margin: float) -> str:
    where = ', '.join(f'{c:.6g}' for c in static.min_margin_position)
    keep = 1.0 - margin
    if static.peak_magnet_force > keep * robot.max_magnet_force:
        return (f'no phase time can be feasible: at rest at ({where}) holding the robot needs a '
                f'magnet force of {static.peak_magnet_force:.6g} N (safety_factor '
                f'{robot.safety_factor:g}, friction_coefficient {robot.friction_coefficient:g}), '
                f'more than {keep:g} x max_magnet_force = '
                f'{keep * robot.max_magnet_force:.6g} N')
    if static.peak_wheel_torque > keep * robot.max_wheel_torque:
        return (f'no phase time can be feasible: at rest at ({where}) holding the robot against '
                f'gravity needs a wheel torque of {static.peak_wheel_torque:.6g} N m, more than '
                f'{keep:g} x max_wheel_torque = {keep * robot.max_wheel_torque:.6g} N m')
    return (f'no phase time can be feasible: at rest at ({where}) the margin is only '
            f'{static.min_margin:.6g} < {margin:g}')
