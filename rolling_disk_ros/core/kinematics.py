"""
The disk's body twist: angular and linear velocity of ``base_link`` in ``base_link``.

The body frame (gamma, sigma, n), sigma = n x gamma, moves with the contact point. With
v = r w_r the forward speed, kappa_n = gamma^T N gamma the normal curvature along gamma and
tau_g = sigma^T N gamma the geodesic torsion, its angular velocity in body coordinates is
(DESIGN.md section 2; reference/math_numerics.md section 4)::

    omega = (-v tau_g, v kappa_n, w_s)

and the contact point moves at (v, 0, 0) in body coordinates, by (4). These are what
``nav_msgs/Odometry`` carries in its twist, expressed in ``child_frame_id = base_link``.
"""

from __future__ import annotations

from typing import Tuple

import numpy as np

from rolling_disk_ros.core.dynamics import cross3, DiskState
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
    n, shape = surface.normal_and_shape_operator(state.position)
    gamma = state.heading
    sigma = cross3(n, gamma)
    v = radius * state.rolling_rate
    shape_gamma = shape @ gamma
    angular = np.array([-v * float(sigma @ shape_gamma), v * float(gamma @ shape_gamma),
                        state.steering_rate])
    return angular, np.array([v, 0.0, 0.0])
