"""
The disk's body frame (gamma, sigma, n) and its ROS quaternion.

In ROS terms ``base_link`` has x = gamma (forward), y = sigma = n x gamma (left, the wheel
axle) and z = n (away from the surface); the rotation matrix odom <- base_link has these as
columns. Quaternions are in ROS order (x, y, z, w).
"""

from __future__ import annotations

import math

import numpy as np
from rolling_disk_ros.core.model.dynamics import cross3


def body_frame(gamma: np.ndarray, n: np.ndarray) -> np.ndarray:
    """
    Rotation matrix [gamma, n x gamma, n] (columns), shape (3, 3).

    ``gamma`` must be a unit tangent at the point whose unit normal is ``n``.
    """
    return np.array((gamma, cross3(n, gamma), n)).T


def quaternion_from_matrix(rotation: np.ndarray) -> np.ndarray:
    """
    Return the unit quaternion (x, y, z, w), w >= 0, of a rotation matrix, shape (4,).

    Shepperd's method: it divides by the largest of 4 w^2, 4 x^2, 4 y^2, 4 z^2, so it is exact
    to round-off near the identity and at 180 degree rotations alike.
    """
    return _shepperd(np.asarray(rotation, dtype=float).tolist())


def _shepperd(rows) -> np.ndarray:
    """
    Return :func:`quaternion_from_matrix` of a matrix given by its rows, as floats.

    Floats take a tenth of the time of the same steps on numpy scalars (the simulator does
    this for every odometry message).
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = rows
    trace = m00 + m11 + m22
    candidates = (trace, m00, m11, m22)
    k = candidates.index(max(candidates))
    if k == 0:
        w = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
        f = 0.25 / w
        q = ((m21 - m12) * f, (m02 - m20) * f, (m10 - m01) * f, w)
    elif k == 1:
        x = 0.5 * math.sqrt(max(1.0 + m00 - m11 - m22, 0.0))
        f = 0.25 / x
        q = (x, (m01 + m10) * f, (m02 + m20) * f, (m21 - m12) * f)
    elif k == 2:
        y = 0.5 * math.sqrt(max(1.0 - m00 + m11 - m22, 0.0))
        f = 0.25 / y
        q = ((m01 + m10) * f, y, (m12 + m21) * f, (m02 - m20) * f)
    else:
        z = 0.5 * math.sqrt(max(1.0 - m00 - m11 + m22, 0.0))
        f = 0.25 / z
        q = ((m02 + m20) * f, (m12 + m21) * f, z, (m10 - m01) * f)
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[3] < 0.0:
        norm = -norm
    return np.array((q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm))


def matrix_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """
    Rotation matrix of a quaternion (x, y, z, w), normalised first, shape (3, 3).

    Raises
    ------
    ValueError
        If the quaternion is zero or not finite.

    """
    q = np.asarray(quaternion, dtype=float)
    norm = float(np.linalg.norm(q))
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError(f'quaternion {q.tolist()} is zero or not finite')
    x, y, z, w = q / norm
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
    ])


def heading_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
    """Return the body x axis (forward heading) of a quaternion (x, y, z, w), shape (3,)."""
    return matrix_from_quaternion(quaternion)[:, 0]


def pose_quaternion(gamma: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w) of the body frame (gamma, n x gamma, n)."""
    g0, g1, g2 = gamma.tolist()
    n0, n1, n2 = n.tolist()
    return _shepperd(((g0, n1 * g2 - n2 * g1, n0), (g1, n2 * g0 - n0 * g2, n1),
                      (g2, n0 * g1 - n1 * g0, n2)))
