"""
The plane and the sphere: the paper's two surfaces, with closed-form geodesics and flow.

Both are umbilic (N = kappa (I - n n^T), kappa = 0 or 1 / R), so the integrator rolls and
steers on them exactly (:mod:`rolling_disk_ros.core.model.umbilic`).
"""

from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic
from rolling_disk_ros.core.surfaces.registry import register_surface
from rolling_disk_ros.core.surfaces.surface import (length_spec, PARALLEL_TOLERANCE,
                                                    ParameterSpec, position_spec, safe_unit,
                                                    Surface, unit)


@register_surface
class Plane(Surface):
    """The plane through ``point`` with normal ``normal`` (need not be unit): phi = n.(x - p)."""

    kind = 'plane'
    parameters = (
        position_spec('point', (0.0, 0.0, 0.0), 'a point of the plane'),
        ParameterSpec('normal', (0.0, 0.0, 1.0), 'normal direction, need not be unit', unit='1',
                      direction=True),
    )

    def __init__(self, point: Sequence[float] = (0.0, 0.0, 0.0),
                 normal: Sequence[float] = (0.0, 0.0, 1.0)) -> None:
        self.point = np.asarray(point, dtype=float)
        self.unit_normal = safe_unit('normal', normal)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'point': self.point.tolist(),
                'normal': self.unit_normal.tolist()}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """Signed distance n.(x - p)."""
        return (np.asarray(x) - self.point) @ self.unit_normal

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """Constant unit normal."""
        return np.broadcast_to(self.unit_normal, np.shape(x)).copy()

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Zero."""
        return np.zeros((3, 3))

    def normal(self, x: np.ndarray) -> np.ndarray:
        """Return the constant unit normal at points of shape (..., 3)."""
        normals = np.empty(np.shape(x))
        normals[...] = self.unit_normal
        return normals

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Zero (H = 0), shape (...)."""
        return np.zeros(np.shape(v)[:-1])

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return n and N = 0."""
        return self.unit_normal, np.zeros((3, 3))

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return the unit normal and 0 (H = 0)."""
        n0, n1, n2 = self.unit_normal.tolist()
        return n0, n1, n2, 0.0

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance |n.(x - p)|."""
        return np.abs(self.phi(x))

    def project(self, x: np.ndarray) -> np.ndarray:
        """Exact orthogonal projection."""
        x = np.asarray(x, dtype=float)
        return x - float(self.phi(x)) * self.unit_normal

    def closed_form_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                             samples: int = 65) -> Geodesic:
        """Return the straight segment (zero length and tangent ``heading`` if x0 = xf)."""
        delta = xf - x0
        length = float(np.linalg.norm(delta))
        tangent = delta / length if length > 0.0 else unit(heading)
        s = np.linspace(0.0, 1.0, samples)[:, None]
        points = x0 + s * delta
        return Geodesic(length, tangent, tangent.copy(), points, np.tile(tangent, (samples, 1)))

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Straight line: x + s gamma, gamma unchanged."""
        return x + s * gamma, gamma

    def umbilic_curvature(self) -> float:
        """Zero: N = 0."""
        return 0.0


@register_surface
class Sphere(Surface):
    """The sphere |x - c| = R, written as phi = |x - c|^2 - R^2 as in the paper, section V."""

    kind = 'sphere'
    parameters = (
        length_spec('radius', 1.0, 'sphere radius R'),
        position_spec('center', (0.0, 0.0, 0.0), 'sphere centre c'),
    )

    def __init__(self, radius: float = 1.0, center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if not radius > 0.0:
            raise InvalidParameterError('radius', radius, 'a number > 0')
        self.radius = float(radius)
        self.center = np.asarray(center, dtype=float)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'radius': self.radius, 'center': self.center.tolist()}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """|x - c|^2 - R^2."""
        d = np.asarray(x) - self.center
        return np.einsum('...i,...i->...', d, d) - self.radius ** 2

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """2 (x - c)."""
        return 2.0 * (np.asarray(x) - self.center)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """2 I."""
        return 2.0 * np.eye(3)

    def normal(self, x: np.ndarray) -> np.ndarray:
        """Return (x - c) / |x - c|."""
        d = np.asarray(x, dtype=float) - self.center
        if d.shape == (3,):
            return d / math.sqrt(float(d @ d))
        return d / np.sqrt(np.einsum('...i,...i->...', d, d))[..., None]

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return 2 (x - c) and 2 |v|^2."""
        c0, c1, c2 = self.center.tolist()
        return (2.0 * (x[0] - c0), 2.0 * (x[1] - c1), 2.0 * (x[2] - c2),
                2.0 * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Return 2 |v|^2 (H = 2 I), shape (...)."""
        return 2.0 * np.einsum('...i,...i->...', v, v)

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return n = (x - c)/|x - c| and N = (I - n n^T)/|x - c|."""
        d = x - self.center
        rho = math.sqrt(float(d @ d))
        n = d / rho
        return n, (np.eye(3) - np.outer(n, n)) / rho

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance ||x - c| - R|."""
        return np.abs(np.linalg.norm(np.asarray(x) - self.center, axis=-1) - self.radius)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Radial projection (undefined at the centre)."""
        d = np.asarray(x, dtype=float) - self.center
        rho = math.sqrt(float(d @ d))
        if not rho > 0.0:
            raise PlanningError('cannot project the centre of the sphere onto it')
        return self.center + d * (self.radius / rho)

    def closed_form_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                             samples: int = 65) -> Geodesic:
        """
        Great-circle arc; for antipodal points, the great circle along ``heading``.

        With n0, nf the unit normals, sigma1 = unit(n0 x nf), the arc starts along
        gamma1 = sigma1 x n0, ends along gamma2 = sigma1 x nf and has length R atan2(|n0 x nf|,
        n0 . nf) (paper, section V-B, with atan2 instead of tan^-1).
        """
        n0 = unit(x0 - self.center)
        nf = unit(xf - self.center)
        cross = np.cross(n0, nf)
        s = float(np.linalg.norm(cross))
        theta = math.atan2(s, float(n0 @ nf))
        if s > PARALLEL_TOLERANCE:
            sigma = cross / s
        else:
            # Coincident (theta = 0) or antipodal (theta = pi): every great circle through x0
            # qualifies; take the one along the current heading.
            t = unit(heading - (heading @ n0) * n0)
            sigma = np.cross(n0, t)
        gamma1 = np.cross(sigma, n0)
        angles = np.linspace(0.0, theta, samples)
        radial = np.cos(angles)[:, None] * n0 + np.sin(angles)[:, None] * gamma1
        tangents = -np.sin(angles)[:, None] * n0 + np.cos(angles)[:, None] * gamma1
        end_tangent = np.cross(sigma, nf) if s > PARALLEL_TOLERANCE else tangents[-1]
        return Geodesic(self.radius * theta, gamma1, end_tangent,
                        self.center + self.radius * radial, tangents)

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Rotation about sigma = n x gamma by the angle s / R."""
        d = x - self.center
        n = d / math.sqrt(float(d @ d))
        angle = s / self.radius
        c, si = math.cos(angle), math.sin(angle)
        return (self.center + self.radius * (c * n + si * gamma), c * gamma - si * n)

    def umbilic_curvature(self) -> float:
        """1 / R: N = (I - n n^T) / R."""
        return 1.0 / self.radius
