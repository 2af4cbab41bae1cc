"""
The bridge's torque law: from commanded accelerations (u1, u2) to torques and a magnet force.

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
patch of radius a_patch (each resistance times the share ``friction_compensation`` the law
compensates), and the smooth sign sgn_e(w) = tanh(w / w_e) (w_e = ``friction_smoothing_rate``,
:mod:`rolling_disk_ros.core.robot.smooth_sign`) that makes both resistances vanish continuously
at rest.

Feasibility and margin: a command is feasible when F_req <= ``max_magnet_force`` and both
torques are within their limits. The margin is the smallest unused fraction of the three limits,

    margin = min(1 - max(F_req, F_hold, 0) / F_max, 1 - |tau_roll| / tau_roll_max,
                 1 - |tau_steer| / tau_steer_max),

so margin >= 0 exactly when feasible.

These array functions are the law's definition: each takes a float or arrays of many samples.
The ``*_projected`` ones take gravity already projected onto n and gamma (and the traction
|a_t - g_t|), for callers that have those scalars (the reachability's loads); the others take
the vectors. The command bridge evaluates the same law in plain floats
(:mod:`rolling_disk_ros.core.robot.actuation`, tested against these); whole plans run through
them in :mod:`rolling_disk_ros.core.feasibility.phase_time` and
:mod:`rolling_disk_ros.core.feasibility.maneuver_loads`; while the disk sticks, the dynamic model
:mod:`rolling_disk_ros.core.robot.contact_dynamics` is the exact inverse of this law. The robot
and its magnet are :mod:`rolling_disk_ros.core.robot.parameters`.
"""

from __future__ import annotations

import math
from typing import Tuple

import numpy as np

from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.robot.smooth_sign import held_sign, smooth_sign, Values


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


def required_magnet_force_projected(robot: RobotParameters, traction: Values,
                                    gravity_normal: Values, centripetal: Values) -> Values:
    """
    F_req = SF m (|a_t - g_t| / mu + g . n + v^2 kappa_n) [N] from its scalars (may be < 0).

    Parameters
    ----------
    robot : RobotParameters
        The robot.
    traction : float or ndarray, shape (...)
        |a_t - g_t| [m/s^2].
    gravity_normal : float or ndarray, shape (...)
        g . n [m/s^2].
    centripetal : float or ndarray, shape (...)
        v^2 kappa_n [m/s^2].

    """
    return robot.safety_factor * robot.mass * (traction / robot.friction_coefficient
                                               + gravity_normal + centripetal)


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
    return required_magnet_force_projected(robot, traction, g_n,
                                           speed * speed * normal_curvature)


def contact_normal_force_projected(robot: RobotParameters, gravity_normal: Values,
                                   centripetal: Values, magnet_force: Values) -> Values:
    """F_c = F_mag - m (g . n) - m v^2 kappa_n [N] from g . n and v^2 kappa_n [m/s^2]."""
    return magnet_force - robot.mass * (gravity_normal + centripetal)


def contact_normal_force(robot: RobotParameters, normal: np.ndarray, speed: Values,
                         normal_curvature: Values, magnet_force: Values) -> Values:
    """F_c = F_mag - m (g . n) - m v^2 kappa_n [N] (negative means lift-off)."""
    return contact_normal_force_projected(robot, _dot(normal, robot.gravity),
                                          speed * speed * normal_curvature, magnet_force)


def rolling_torque_projected(robot: RobotParameters, gravity_along: Values, u1: Values,
                             rolling_rate: Values, contact_force: Values, hold: float = 0.0,
                             need_slope: float = 0.0) -> Values:
    """
    tau_roll = (I_a + m r^2) u1 - m r (g . gamma) + f_rr [F_c]_+ sgn_e(w_r) [N m].

    ``gravity_along`` is g . gamma [m/s^2]. ``hold`` [s]: the torque is held for 2 ``hold``
    about this state; sgn_e is then :func:`~rolling_disk_ros.core.robot.smooth_sign.held_sign`,
    which ends the period at the commanded rate (scalars only; ``need_slope`` [N m/s] the rate
    of change of the gravity torque over the period).
    """
    m, r = robot.mass, robot.disk_radius
    inertia = robot.rolling_inertia
    resistance = robot.friction_compensation * robot.rolling_resistance_arm \
        * np.maximum(contact_force, 0.0)
    smoothing = robot.friction_smoothing_rate
    sign = held_sign(inertia, float(resistance), float(rolling_rate), float(u1), hold,
                     smoothing, need_slope) if hold > 0.0 \
        else smooth_sign(rolling_rate, smoothing)
    return inertia * u1 - m * r * gravity_along + resistance * sign


def rolling_torque(robot: RobotParameters, heading: np.ndarray, u1: Values,
                   rolling_rate: Values, contact_force: Values, hold: float = 0.0,
                   need_slope: float = 0.0) -> Values:
    """
    tau_roll = (I_a + m r^2) u1 - m r (g . gamma) + f_rr [F_c]_+ sgn_e(w_r) [N m].

    ``heading`` is gamma, shape (..., 3); the rest as for :func:`rolling_torque_projected`.
    """
    return rolling_torque_projected(robot, _dot(heading, robot.gravity), u1, rolling_rate,
                                    contact_force, hold, need_slope)


def steering_torque(robot: RobotParameters, u2: Values, steering_rate: Values,
                    contact_force: Values, hold: float = 0.0) -> Values:
    """
    tau_steer = I_s u2 + (2/3) mu [F_c]_+ a_patch sgn_e(w_s) [N m].

    ``hold`` [s]: as for :func:`rolling_torque_projected`.
    """
    scrub = robot.friction_compensation * (2.0 / 3.0) * robot.friction_coefficient \
        * np.maximum(contact_force, 0.0) * robot.contact_patch_radius
    smoothing = robot.friction_smoothing_rate
    sign = held_sign(robot.steer_inertia, float(scrub), float(steering_rate), float(u2), hold,
                     smoothing) if hold > 0.0 else smooth_sign(steering_rate, smoothing)
    return robot.steer_inertia * u2 + scrub * sign


def limit_margins(robot: RobotParameters, magnet_need: Values, wheel: Values,
                  steer: Values) -> Tuple[Values, Values, Values]:
    """
    Unused fractions of the magnet, the wheel torque and the steering torque limits.

    (1 - F_need / F_max, 1 - |tau_roll| / tau_roll_max, 1 - |tau_steer| / tau_steer_max), in
    the order of the limits' names in
    :data:`~rolling_disk_ros.core.feasibility.maneuver_loads.LIMITS`.
    """
    return (1.0 - magnet_need / robot.max_magnet_force,
            1.0 - np.abs(wheel) / robot.max_wheel_torque,
            1.0 - np.abs(steer) / robot.max_steer_torque)


def limit_margin(robot: RobotParameters, magnet_need: Values, wheel: Values,
                 steer: Values) -> Values:
    """Smallest unused fraction of the magnet and both torque limits (< 0: infeasible)."""
    magnet, wheel_margin, steer_margin = limit_margins(robot, magnet_need, wheel, steer)
    return np.minimum(magnet, np.minimum(wheel_margin, steer_margin))
