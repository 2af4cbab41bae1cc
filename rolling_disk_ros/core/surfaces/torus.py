"""
The torus of revolution about the z axis (pipe bends).

phi = (rho - R)^2 + dz^2 - r^2 with d = x - center and rho = |d_xy|, so |grad phi| = 2 r on
the surface. phi is smooth away from the z axis, which lies R - r > 0 from the surface. The
meridians and the outer and inner equators are geodesics; shortest geodesics between general
points come from the numerical solver of :mod:`rolling_disk_ros.core.geodesics.solver`.
"""

from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.surfaces.registry import register_surface
from rolling_disk_ros.core.surfaces.surface import LENGTH_RANGE, length_spec, position_spec, \
    Surface

#: Points closer than this [m] to the z axis or to the core circle cannot be projected.
CORE_TOLERANCE = 1e-12


@register_surface
class Torus(Surface):
    """The torus with core circle of radius R (``major_radius``) and tube radius r < R."""

    kind = 'torus'
    parameters = (
        length_spec('major_radius', 2.0, 'radius R of the core circle'),
        length_spec('minor_radius', 0.5, 'tube radius r < R'),
        position_spec('center', (0.0, 0.0, 0.0), 'centre (the axis is along z)'),
    )

    def __init__(self, major_radius: float = 2.0, minor_radius: float = 0.5,
                 center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        low, high = LENGTH_RANGE
        if not (math.isfinite(major_radius) and low <= major_radius <= high):
            raise InvalidParameterError('major_radius', major_radius,
                                        f'a number in [{low:g}, {high:g}] m')
        if not (math.isfinite(minor_radius) and low <= minor_radius < major_radius):
            raise InvalidParameterError('minor_radius', minor_radius,
                                        f'a number in [{low:g}, major_radius = '
                                        f'{major_radius:g}) m')
        self.major_radius = float(major_radius)
        self.minor_radius = float(minor_radius)
        self.center = np.asarray(center, dtype=float)
        self._center = tuple(self.center.tolist())

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'major_radius': self.major_radius,
                'minor_radius': self.minor_radius, 'center': self.center.tolist()}

    def phi(self, x: np.ndarray) -> np.ndarray:
        """(rho - R)^2 + dz^2 - r^2."""
        d = np.asarray(x) - self.center
        rho = np.hypot(d[..., 0], d[..., 1])
        return (rho - self.major_radius) ** 2 + d[..., 2] ** 2 - self.minor_radius ** 2

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """2 ((rho - R) d_xy / rho, dz), shape (..., 3)."""
        d = np.asarray(x) - self.center
        rho = np.hypot(d[..., 0], d[..., 1])
        out = 2.0 * d
        out[..., :2] *= ((rho - self.major_radius) / rho)[..., None]
        return out

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Return the Hessian at one point, shape (3, 3)."""
        return self.hessians(x)

    def hessians(self, x: np.ndarray) -> np.ndarray:
        """2 [u u^T + (rho - R)/rho (I - u u^T)] on the xy block (u = d_xy/rho), 2 at zz."""
        d = np.asarray(x, dtype=float) - self.center
        rho = np.hypot(d[..., 0], d[..., 1])
        u = d[..., :2] / rho[..., None]
        ratio = (rho - self.major_radius) / rho
        uu = u[..., :, None] * u[..., None, :]
        h = np.zeros(np.shape(d) + (3,))
        h[..., :2, :2] = 2.0 * (uu + ratio[..., None, None] * (np.eye(2) - uu))
        h[..., 2, 2] = 2.0
        return h

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """2 [(u.v)^2 + (rho - R)/rho (|v_xy|^2 - (u.v)^2) + v_z^2], shape (...)."""
        d = np.asarray(x, dtype=float) - self.center
        v = np.asarray(v, dtype=float)
        rho = np.hypot(d[..., 0], d[..., 1])
        along = np.einsum('...i,...i->...', d[..., :2], v[..., :2]) / rho
        along *= along
        flat = np.einsum('...i,...i->...', v[..., :2], v[..., :2])
        return 2.0 * (along + (rho - self.major_radius) / rho * (flat - along) + v[..., 2] ** 2)

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return grad phi and v^T H v at one point as floats (see :meth:`hessian_quadratic`)."""
        c0, c1, c2 = self._center
        d0, d1, d2 = x[0] - c0, x[1] - c1, x[2] - c2
        rho = math.hypot(d0, d1)
        ratio = (rho - self.major_radius) / rho
        along = (d0 * v[0] + d1 * v[1]) / rho
        across = v[0] * v[0] + v[1] * v[1] - along * along
        return (2.0 * ratio * d0, 2.0 * ratio * d1, 2.0 * d2,
                2.0 * (along * along + ratio * across + v[2] * v[2]))

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance |dist(x, core circle) - r|."""
        d = np.asarray(x) - self.center
        rho = np.hypot(d[..., 0], d[..., 1])
        return np.abs(np.hypot(rho - self.major_radius, d[..., 2]) - self.minor_radius)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Closest point: along the ray from the nearest point of the core circle."""
        x = np.asarray(x, dtype=float)
        d = x - self.center
        rho = math.hypot(float(d[0]), float(d[1]))
        if not rho > CORE_TOLERANCE:
            raise PlanningError(f'cannot project {x.tolist()} onto the torus: it is on its axis')
        offset = math.hypot(rho - self.major_radius, float(d[2]))
        if not offset > CORE_TOLERANCE:
            raise PlanningError(f'cannot project {x.tolist()} onto the torus: it is on the core '
                                'circle')
        tube = self.minor_radius / offset
        radial = self.major_radius + (rho - self.major_radius) * tube
        return self.center + np.array([d[0] * radial / rho, d[1] * radial / rho, d[2] * tube])
