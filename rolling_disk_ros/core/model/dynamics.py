"""
The rolling disk's state and its dynamics, equations (4)-(7) of the paper.

    (4) x'     = r w_r gamma
    (5) gamma' = w_s S(n(x)) gamma - r w_r (gamma^T N(x) gamma) n(x)
    (6) w_r'   = u1
    (7) w_s'   = u2

The state vector z used by :func:`vector_field` is ``(x[3], gamma[3], w_r, w_s)``, shape (8,).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import math
from typing import Tuple

import numpy as np

from rolling_disk_ros.core.surfaces import Surface


@dataclass(frozen=True, eq=False)
class DiskState:
    """
    State of the disk (paper, section III) plus the accumulated joint angles.

    Attributes
    ----------
    position : ndarray, shape (3,)
        Contact point x on M [m].
    heading : ndarray, shape (3,)
        Unit heading gamma, tangent to M at x.
    rolling_rate : float
        w_r [rad/s], positive when rolling forward along gamma.
    steering_rate : float
        w_s [rad/s], positive counter-clockwise about n.
    roll_angle, steer_angle : float
        Integrals of w_r and w_s since the start [rad] (the joint positions).

    """

    position: np.ndarray
    heading: np.ndarray
    rolling_rate: float = 0.0
    steering_rate: float = 0.0
    roll_angle: float = 0.0
    steer_angle: float = 0.0

    def as_vector(self) -> np.ndarray:
        """Return the state vector z = (x, gamma, w_r, w_s), shape (8,)."""
        return np.concatenate((self.position, self.heading,
                               (self.rolling_rate, self.steering_rate)))

    def at_rest(self) -> 'DiskState':
        """Return the same pose with both rates zero."""
        return replace(self, rolling_rate=0.0, steering_rate=0.0)


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product a x b = S(a) b of two 3-vectors (ten times faster than np.cross here)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def vector_field(surface: Surface, radius: float, z: np.ndarray, u1: float,
                 u2: float) -> np.ndarray:
    """
    Right-hand side of (4)-(7) at state z, shape (8,) -> (8,).

    Parameters
    ----------
    surface : Surface
        The surface M.
    radius : float
        Disk radius r [m].
    z : ndarray, shape (8,)
        (x, gamma, w_r, w_s).
    u1, u2 : float
        Rolling and steering accelerations [rad/s^2].

    """
    x, gamma, w_r, w_s = z[:3], z[3:6], z[6], z[7]
    n, shape = surface.normal_and_shape_operator(x)
    v = radius * w_r
    dgamma = w_s * cross3(n, gamma) - v * float(gamma @ shape @ gamma) * n
    return np.concatenate((v * gamma, dgamma, (u1, u2)))


def invariant_residuals(surface: Surface, position: np.ndarray,
                        heading: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Residuals of the invariant set: distance from M [m], | |gamma| - 1 |, |gamma . n|.

    Accepts one state (shape (3,)) or many (shape (k, 3)); returns arrays of shape () or (k,).
    """
    n = surface.normal(position)
    return (surface.distance(position),
            np.abs(np.linalg.norm(heading, axis=-1) - 1.0),
            np.abs(np.einsum('...i,...i->...', heading, n)))


def max_invariant_residual(surface: Surface, position: np.ndarray, heading: np.ndarray) -> float:
    """Largest of the three :func:`invariant_residuals` over all given states."""
    return float(max(np.max(r) for r in invariant_residuals(surface, position, heading)))


def project_state(surface: Surface, position: np.ndarray,
                  heading: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Orthogonal projection onto the invariant set: x onto M, then gamma onto T_x M, unit."""
    x = surface.project(position)
    n = surface.normal(x)
    t = heading - float(heading @ n) * n
    return x, t / math.sqrt(float(t @ t))
