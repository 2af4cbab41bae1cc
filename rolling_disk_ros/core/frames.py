"""
The disk's body frame (gamma, sigma, n) and its ROS quaternion.

In ROS terms ``base_link`` has x = gamma (forward), y = sigma = n x gamma (left, the wheel
axle) and z = n (away from the surface); the rotation matrix odom <- base_link has these as
columns. Quaternions are in ROS order (x, y, z, w).
"""

from __future__ import annotations

import math

import numpy as np
from rolling_disk_ros.core.dynamics import cross3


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
    m = rotation
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    candidates = (trace, m[0, 0], m[1, 1], m[2, 2])
    k = int(np.argmax(candidates))
    if k == 0:
        w = 0.5 * math.sqrt(max(1.0 + trace, 0.0))
        f = 0.25 / w
        q = np.array([(m[2, 1] - m[1, 2]) * f, (m[0, 2] - m[2, 0]) * f,
                      (m[1, 0] - m[0, 1]) * f, w])
    elif k == 1:
        x = 0.5 * math.sqrt(max(1.0 + m[0, 0] - m[1, 1] - m[2, 2], 0.0))
        f = 0.25 / x
        q = np.array([x, (m[0, 1] + m[1, 0]) * f, (m[0, 2] + m[2, 0]) * f,
                      (m[2, 1] - m[1, 2]) * f])
    elif k == 2:
        y = 0.5 * math.sqrt(max(1.0 - m[0, 0] + m[1, 1] - m[2, 2], 0.0))
        f = 0.25 / y
        q = np.array([(m[0, 1] + m[1, 0]) * f, y, (m[1, 2] + m[2, 1]) * f,
                      (m[0, 2] - m[2, 0]) * f])
    else:
        z = 0.5 * math.sqrt(max(1.0 - m[0, 0] - m[1, 1] + m[2, 2], 0.0))
        f = 0.25 / z
        q = np.array([(m[0, 2] + m[2, 0]) * f, (m[1, 2] + m[2, 1]) * f, z,
                      (m[1, 0] - m[0, 1]) * f])
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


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
    return quaternion_from_matrix(body_frame(gamma, n))
