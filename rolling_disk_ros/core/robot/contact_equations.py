r"""
The dynamic model's equations of motion in one contact mode: forces and rates at a state.

:class:`~rolling_disk_ros.core.robot.contact_dynamics.DynamicModel` integrates these (the
equations, the modes and the scheme are in its module docstring); this module evaluates them at
one state, the hot path (four calls per RK4 substep, and more to locate events), written out in
floats. While the disk sticks, f is what keeps the slip velocity zero and the wheel accelerates
the rolling inertia I_a + m r^2 (the bridge's torque law read backwards); while it slips, f is
kinetic friction against the slip, in the direction :func:`friction_direction` finds where the
slip is slow (stiff) or just starting.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Tuple, TYPE_CHECKING

import numpy as np

from rolling_disk_ros.core.robot.parameters import RobotParameters
from rolling_disk_ros.core.surfaces import Surface

if TYPE_CHECKING:
    from rolling_disk_ros.core.robot.contact_dynamics import DynamicInputs

#: A slow slip is stiff: its direction relaxes at k = mu_k F_c (r^2 / I_a) / |v_s|. Where a
#: substep h has h k above this, the friction direction is taken implicitly (see
#: :func:`friction_direction`) instead of as v_s / |v_s|.
STIFF_SLIP = 1.0
#: Newton iterations for a slip direction (quadratic convergence; a cap only), and the
#: residual of |e|^2 - 1 at which they stop.
DIRECTION_ITERATIONS = 60
DIRECTION_TOLERANCE = 1e-15

#: The state vector y, shape (13,): x, gamma, v (the contact velocity), w_r, w_s, and the two
#: joint angles (roll, steer): its slices and indices.
X, GAMMA, V = slice(0, 3), slice(3, 6), slice(6, 9)
W_R, W_S, ROLL, STEER = 9, 10, 11, 12


@dataclass(frozen=True, eq=False)
class ModeRates:
    """
    Forces and rates at one point of the motion in one mode (vectors as float triples).

    Attributes
    ----------
    normal_force : float
        F_c [N].
    friction : (float, float, float)
        f, the tangential friction force on the robot [N].
    wheel_acceleration, steer_acceleration : float
        dw_r/dt, dw_s/dt [rad/s^2].
    rates : tuple of 13 floats
        dy/dt.

    """

    normal_force: float
    friction: Tuple[float, float, float]
    wheel_acceleration: float
    steer_acceleration: float
    rates: Tuple[float, ...]


def friction_direction(c_gamma: float, c_sigma: float, k_gamma: float,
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


class ContactEquations:
    """
    The equations of motion of the disk on ``surface`` with the physics of ``robot``.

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
        self._weight = tuple((m * robot.gravity).tolist())
        # Diagonal of the compliance A in the (gamma, sigma) basis.
        self._compliance = (1.0 / m + r * r / robot.wheel_inertia, 1.0 / m)

    def evaluate(self, sticking: bool, y: np.ndarray, inputs: DynamicInputs,
                 horizon: float = 0.0) -> ModeRates:
        """
        Return the forces and dy/dt at ``y``, sticking or slipping (``horizon``: the substep).

        Written out in floats (the hot path: four calls per RK4 substep); the resistances are
        the bridge's (:func:`~rolling_disk_ros.core.robot.torque_law.rolling_torque` and
        :func:`~rolling_disk_ros.core.robot.torque_law.steering_torque` at zero acceleration,
        all of them compensated).

        Parameters
        ----------
        sticking : bool
            The stick mode (v = r w_r gamma); else the slip mode.
        y : ndarray, shape (13,)
            The state vector (:data:`X`, :data:`GAMMA`, :data:`V`, ...).
        inputs : DynamicInputs
            Torques, magnet force and disturbance, held.
        horizon : float
            The substep [s] the rates are for (0: the rates at this instant); a slow slip's
            friction direction is then the backward-Euler one over it.

        """
        robot = self.robot
        m, r = robot.mass, robot.disk_radius
        x0, x1, x2, c0, c1, c2, v0, v1, v2, w_r, w_s, _, _ = y.tolist()
        normal, shape = self.surface.normal_and_shape_operator(y[X])
        n0, n1, n2 = normal.tolist()
        (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = shape.tolist()
        sig0, sig1, sig2 = n1 * c2 - n2 * c1, n2 * c0 - n0 * c2, n0 * c1 - n1 * c0
        d0, d1, d2 = inputs.disturbance.tolist()
        g0, g1, g2 = self._weight
        l0, l1, l2 = g0 + d0, g1 + d1, g2 + d2
        load_n = l0 * n0 + l1 * n1 + l2 * n2
        t0, t1, t2 = l0 - load_n * n0, l1 - load_n * n1, l2 - load_n * n2
        if sticking:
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
        if sticking:
            wheel_acc = (inputs.wheel_torque + r * (l0 * c0 + l1 * c1 + l2 * c2)
                         - resistance) / robot.rolling_inertia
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
                    e_gamma, e_sigma = friction_direction(
                        u_gamma + horizon * b_gamma, u_sigma + horizon * b_sigma,
                        horizon * mu * a1, horizon * mu * a2)
                else:
                    e_gamma, e_sigma = friction_direction(b_gamma, b_sigma, mu * a1, mu * a2)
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
        return ModeRates(normal_force, (f0, f1, f2), wheel_acc, steer_acc, rates)
