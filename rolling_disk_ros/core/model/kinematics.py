"""
The disk's body twist: angular and linear velocity of ``base_link`` in ``base_link``.

The body frame (gamma, sigma, n), sigma = n x gamma, moves with the contact point. With
v = r w_r the forward speed, kappa_n = gamma^T N gamma the normal curvature along gamma and
tau_g = sigma^T N gamma the geodesic torsion, its angular velocity in body coordinates is
(differentiate the frame along (4)-(5): d gamma/dt = w_s sigma - v kappa_n n)::

    omega = (-v tau_g, v kappa_n, w_s)

and the contact point moves at (v, 0, 0) in body coordinates, by (4). These are what
``nav_msgs/Odometry`` carries in its twist, expressed in ``child_frame_id = base_link``.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from rolling_disk_ros.core.model.dynamics import cross3, DiskState
from rolling_disk_ros.core.surfaces import Surface


def body_twist(surface: Surface, radius: float,
               state: DiskState) -> Tuple[np.ndarray, np.ndarray]:
    """
    Angular and linear velocity of the body frame, in body coordinates.

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m].
    state : DiskState
        The state (x, gamma, w_r, w_s), on the invariant set.

    Returns
    -------
    angular : ndarray, shape (3,)
        (-r w_r sigma^T N gamma, r w_r gamma^T N gamma, w_s) [rad/s].
    linear : ndarray, shape (3,)
        (r w_r, 0, 0) [m/s].

    """
    v = radius * state.rolling_rate
    kappa = surface.umbilic_curvature()
    if kappa is not None:
        # N = kappa (I - n n^T): kappa_n = kappa, tau_g = kappa sigma . gamma = 0.
        return np.array((0.0, v * kappa, state.steering_rate)), np.array((v, 0.0, 0.0))
    n, shape = surface.normal_and_shape_operator(state.position)
    gamma = state.heading
    sigma = cross3(n, gamma)
    shape_gamma = shape @ gamma
    angular = np.array([-v * float(sigma @ shape_gamma), v * float(gamma @ shape_gamma),
                        state.steering_rate])
    return angular, np.array([v, 0.0, 0.0])


def contact_twist(surface: Surface, position: np.ndarray, heading: np.ndarray,
                  velocity: np.ndarray, steering_rate: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Body twist for any tangent velocity of the contact point (a slipping disk).

    The frame (gamma, sigma, n) follows the normal, whose rate is N v, and turns about n at
    the steering rate, so its angular velocity is n x (N v) + w_s n. With v = r w_r gamma
    this is :func:`body_twist`.

    Parameters
    ----------
    surface : Surface
        The surface M.
    position, heading : ndarray, shape (3,)
        Contact point x [m] on M and unit tangent heading gamma.
    velocity : ndarray, shape (3,)
        Tangent velocity v of the contact point [m/s].
    steering_rate : float
        w_s [rad/s].

    Returns
    -------
    angular : ndarray, shape (3,)
        (-(N v) . sigma, (N v) . gamma, w_s) [rad/s], in body coordinates.
    linear : ndarray, shape (3,)
        (v . gamma, v . sigma, 0) [m/s], in body coordinates.

    """
    n, shape = surface.normal_and_shape_operator(position)
    sigma = cross3(n, heading)
    v = np.asarray(velocity, dtype=float)
    shape_v = shape @ v
    angular = np.array([-float(sigma @ shape_v), float(heading @ shape_v), float(steering_rate)])
    return angular, np.array([float(heading @ v), float(sigma @ v), 0.0])
