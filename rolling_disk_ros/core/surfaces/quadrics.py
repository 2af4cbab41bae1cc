"""
Axis-aligned quadrics: cylinder, ellipsoid, hyperboloid of one sheet and cone.

Each is phi(x) = sum_i w_i d_i^2 - k with d = x - center, so grad phi = 2 w * d and the
Hessian is the constant diag(2 w). The cylinder and the cone are developable: unrolled onto
the plane their geodesics are straight lines, which gives their shortest geodesics and their
geodesic flow in closed form (reference notes, section 0.2). The ellipsoid and the hyperboloid
use the numerical solver of :mod:`rolling_disk_ros.core.geodesics.solver`.
"""

from __future__ import annotations

import math
from typing import Dict, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic
from rolling_disk_ros.core.surfaces.registry import register_surface
from rolling_disk_ros.core.surfaces.surface import (LENGTH_RANGE, length_spec, ParameterSpec,
                                                    position_spec, Surface)

#: Points closer than this to the cone's apex [m] are rejected (no tangent plane there).
APEX_TOLERANCE = 1e-6
#: Points closer than this to the axis of a cylinder [m] cannot be projected onto it.
AXIS_TOLERANCE = 1e-12
#: Unrolled angles within this of +-pi [rad] have two equally short geodesics.
TIE_ANGLE = 1e-12
#: Points closer than this [m] are the same point (zero-length geodesic).
COINCIDENT_TOLERANCE = 1e-12
#: Range of the cone's half-angle [rad]: 1 mrad from a line and from a plane, so that
#: tan(alpha)^2 stays within [1e-6, 1e6].
HALF_ANGLE_RANGE = (1e-3, 0.5 * math.pi - 1e-3)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / math.sqrt(float(v @ v))


def _semi_axes(value: Sequence[float]) -> np.ndarray:
    axes = np.asarray(value, dtype=float)
    low, high = LENGTH_RANGE
    if axes.shape != (3,) or not np.all((axes >= low) & (axes <= high)):
        raise InvalidParameterError('semi_axes', tuple(value),
                                    f'three numbers, each in [{low:g}, {high:g}] m')
    return axes


def _semi_axes_spec(description: str, default: Tuple[float, float, float]) -> ParameterSpec:
    return ParameterSpec('semi_axes', default, description, 'm', *LENGTH_RANGE)


def _angle_frame(d: np.ndarray) -> Tuple[float, np.ndarray]:
    """Azimuth theta of the offset d from the z axis and the unit e_theta, shape (3,)."""
    theta = math.atan2(float(d[1]), float(d[0]))
    return theta, np.array([-math.sin(theta), math.cos(theta), 0.0])


class _CentredQuadric(Surface):
    """phi = sum_i w_i (x_i - c_i)^2 - k with constant weights w and constant k."""

    def __init__(self, weights: Sequence[float], constant: float,
                 center: Sequence[float]) -> None:
        self.weights = np.asarray(weights, dtype=float)
        self.constant = float(constant)
        self.center = np.asarray(center, dtype=float)
        self._hessian = np.diag(2.0 * self.weights)
        self._weights = tuple(self.weights.tolist())
        self._center = tuple(self.center.tolist())

    def phi(self, x: np.ndarray) -> np.ndarray:
        """sum_i w_i d_i^2 - k."""
        d = np.asarray(x) - self.center
        return np.einsum('...i,i,...i->...', d, self.weights, d) - self.constant

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """2 w * d, shape (..., 3)."""
        return 2.0 * self.weights * (np.asarray(x) - self.center)

    def hessian(self, x: np.ndarray) -> np.ndarray:
        """Return the constant diag(2 w)."""
        return self._hessian.copy()

    def hessians(self, x: np.ndarray) -> np.ndarray:
        """diag(2 w) at every point, shape (..., 3, 3)."""
        return np.broadcast_to(self._hessian, np.shape(x) + (3,)).copy()

    def hessian_quadratic(self, x: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v^T diag(2 w) v, shape (...)."""
        return 2.0 * np.einsum('...i,i,...i->...', v, self.weights, v)

    def gradient_and_quadratic(self, x: Sequence[float],
                               v: Sequence[float]) -> Tuple[float, float, float, float]:
        """Return 2 w * d and 2 sum_i w_i v_i^2 as floats."""
        w0, w1, w2 = self._weights
        c0, c1, c2 = self._center
        return (2.0 * w0 * (x[0] - c0), 2.0 * w1 * (x[1] - c1), 2.0 * w2 * (x[2] - c2),
                2.0 * (w0 * v[0] * v[0] + w1 * v[1] * v[1] + w2 * v[2] * v[2]))

    def normal_and_shape_operator(self, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Return n and N = (I - n n^T) H / |grad phi| with the constant H."""
        g = 2.0 * self.weights * (x - self.center)
        norm = math.sqrt(float(g @ g))
        n = g / norm
        return n, (self._hessian - np.outer(n, 2.0 * self.weights * n)) / norm


@register_surface
class Cylinder(_CentredQuadric):
    """
    The circular cylinder of radius a about the z axis through ``center``.

    phi = (x - c_x)^2 + (y - c_y)^2 - a^2 (reference notes, section 0.2). Geodesics are the
    helices x(s) = (a cos(theta0 + s sin(beta) / a), a sin(...), z0 + s cos(beta)), beta the
    angle of the heading to the axis: straight lines of the unrolled (a theta, z) plane.
    """

    kind = 'cylinder'
    parameters = (
        length_spec('radius', 1.0, 'cylinder radius a'),
        position_spec('center', (0.0, 0.0, 0.0), 'a point of the axis (the axis is along z)'),
    )

    def __init__(self, radius: float = 1.0, center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        if not (math.isfinite(radius) and radius > 0.0):
            raise InvalidParameterError('radius', radius, 'a number > 0')
        self.radius = float(radius)
        super().__init__((1.0, 1.0, 0.0), self.radius ** 2, center)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'radius': self.radius, 'center': self.center.tolist()}

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance | |d_xy| - a |."""
        d = np.asarray(x) - self.center
        return np.abs(np.hypot(d[..., 0], d[..., 1]) - self.radius)

    def project(self, x: np.ndarray) -> np.ndarray:
        """Radial projection away from the axis (undefined on the axis)."""
        x = np.asarray(x, dtype=float)
        d = x - self.center
        rho = math.hypot(float(d[0]), float(d[1]))
        if not rho > AXIS_TOLERANCE:
            raise PlanningError(f'cannot project {x.tolist()}: it is on the axis of the '
                                'cylinder')
        scale = self.radius / rho
        return self.center + np.array([d[0] * scale, d[1] * scale, d[2]])

    def _point(self, theta: np.ndarray, z: np.ndarray) -> np.ndarray:
        return self.center + np.stack((self.radius * np.cos(theta), self.radius * np.sin(theta),
                                       z), axis=-1)

    def _tangent(self, theta: np.ndarray, along: np.ndarray, up: np.ndarray) -> np.ndarray:
        """Return along e_theta(theta) + up e_z, shape (..., 3)."""
        return np.stack((-along * np.sin(theta), along * np.cos(theta),
                         np.broadcast_to(up, np.shape(theta))), axis=-1)

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Follow the helix: theta += s (gamma . e_theta) / a, z += s gamma_z, same components."""
        theta, e_theta = _angle_frame(x - self.center)
        along, up = float(gamma @ e_theta), float(gamma[2])
        theta_s = theta + s * along / self.radius
        return (self._point(np.array(theta_s), np.array(x[2] - self.center[2] + s * up)),
                self._tangent(np.array(theta_s), np.array(along), np.array(up)))

    def closed_form_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                             samples: int = 65) -> Geodesic:
        """
        Return the shorter helix, a straight line of the unrolled cylinder.

        The azimuth change is taken in (-pi, pi]; at exactly pi (two mirror helices of one
        length) the one turning the way ``heading`` points is taken.
        """
        theta0, e_theta = _angle_frame(x0 - self.center)
        thetaf, _ = _angle_frame(xf - self.center)
        dtheta = math.remainder(thetaf - theta0, 2.0 * math.pi)
        if abs(abs(dtheta) - math.pi) <= TIE_ANGLE:
            dtheta = math.copysign(math.pi, float(heading @ e_theta) or 1.0)
        dz = float(xf[2] - x0[2])
        length = math.hypot(self.radius * dtheta, dz)
        if length <= COINCIDENT_TOLERANCE:
            t = _unit(heading)
            return Geodesic(0.0, t, t.copy(), np.array([x0, xf]), np.array([t, t]))
        along, up = self.radius * dtheta / length, dz / length
        fraction = np.linspace(0.0, 1.0, samples)
        theta = theta0 + fraction * dtheta
        points = self._point(theta, x0[2] - self.center[2] + fraction * dz)
        points[-1] = xf
        tangents = self._tangent(theta, np.full(samples, along), np.full(samples, up))
        return Geodesic(length, tangents[0].copy(), tangents[-1].copy(), points, tangents,
                        'closed form (unrolled cylinder)')


@register_surface
class Ellipsoid(_CentredQuadric):
    """The ellipsoid sum_i (x_i - c_i)^2 / a_i^2 = 1 with semi-axes (a, b, c) along x, y, z."""

    kind = 'ellipsoid'
    parameters = (
        _semi_axes_spec('semi-axes (a, b, c) along x, y, z', (2.0, 1.5, 1.0)),
        position_spec('center', (0.0, 0.0, 0.0), 'ellipsoid centre'),
    )

    def __init__(self, semi_axes: Sequence[float] = (2.0, 1.5, 1.0),
                 center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.semi_axes = _semi_axes(semi_axes)
        super().__init__(1.0 / self.semi_axes ** 2, 1.0, center)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'semi_axes': self.semi_axes.tolist(),
                'center': self.center.tolist()}


@register_surface
class Hyperboloid(_CentredQuadric):
    """
    The hyperboloid of one sheet x^2/a^2 + y^2/b^2 - z^2/c^2 = 1 (offsets from ``center``).

    Its two families of rulings are straight lines, hence geodesics (and the shortest paths
    between their points).
    """

    kind = 'hyperboloid'
    parameters = (
        _semi_axes_spec('semi-axes (a, b, c); the waist ellipse has semi-axes a, b',
                        (1.0, 1.0, 1.0)),
        position_spec('center', (0.0, 0.0, 0.0), 'centre of the waist'),
    )

    def __init__(self, semi_axes: Sequence[float] = (1.0, 1.0, 1.0),
                 center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.semi_axes = _semi_axes(semi_axes)
        super().__init__(np.array([1.0, 1.0, -1.0]) / self.semi_axes ** 2, 1.0, center)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'semi_axes': self.semi_axes.tolist(),
                'center': self.center.tolist()}


@register_surface
class Cone(_CentredQuadric):
    """
    The double circular cone of half-angle alpha, apex at ``center``, axis along z.

    phi = (x - c_x)^2 + (y - c_y)^2 - tan(alpha)^2 (z - c_z)^2. The apex (where grad phi = 0)
    is not part of the usable surface: points within :data:`APEX_TOLERANCE` of it are rejected
    by :meth:`project`, by the geodesic flow and by :meth:`closed_form_geodesic`, and the two
    nappes, which meet only there, are not joined. Unrolled, a point at slant distance R and
    azimuth theta goes to polar coordinates (R, theta sin(alpha)); geodesics are straight lines.
    """

    kind = 'cone'
    parameters = (
        ParameterSpec('half_angle', math.pi / 6.0, 'half-angle alpha between axis and surface',
                      'rad', *HALF_ANGLE_RANGE),
        position_spec('center', (0.0, 0.0, 0.0), 'apex (the axis is along z)'),
    )

    def __init__(self, half_angle: float = math.pi / 6.0,
                 center: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        low, high = HALF_ANGLE_RANGE
        if not (math.isfinite(half_angle) and low <= half_angle <= high):
            raise InvalidParameterError('half_angle', half_angle,
                                        f'a number in [{low:g}, {high:g}] rad')
        self.half_angle = float(half_angle)
        self._sin = math.sin(self.half_angle)
        self._cos = math.cos(self.half_angle)
        super().__init__((1.0, 1.0, -math.tan(self.half_angle) ** 2), 0.0, center)

    def describe(self) -> Dict[str, object]:
        """Return the kind and parameters as plain values."""
        return {'kind': self.kind, 'half_angle': self.half_angle,
                'center': self.center.tolist()}

    def _check_apex(self, x: np.ndarray, what: str = 'point') -> None:
        if not float(np.linalg.norm(x - self.center)) >= APEX_TOLERANCE:
            raise PlanningError(f'{what} {np.asarray(x).tolist()} is within '
                                f'{APEX_TOLERANCE:g} m of the apex of the cone, where it has '
                                'no tangent plane')

    def distance(self, x: np.ndarray) -> np.ndarray:
        """Exact distance from the double cone, apex included."""
        d = np.asarray(x) - self.center
        rho = np.hypot(d[..., 0], d[..., 1])
        along = rho * self._sin + np.abs(d[..., 2]) * self._cos
        off = np.abs(rho * self._cos - np.abs(d[..., 2]) * self._sin)
        return np.where(along > 0.0, off, np.linalg.norm(d, axis=-1))

    def project(self, x: np.ndarray) -> np.ndarray:
        """Closest point on the nearer nappe; PlanningError near the apex or on the axis."""
        x = np.asarray(x, dtype=float)
        self._check_apex(x)
        d = x - self.center
        rho = math.hypot(float(d[0]), float(d[1]))
        sign = 1.0 if d[2] >= 0.0 else -1.0
        slant = rho * self._sin + abs(float(d[2])) * self._cos
        if not rho > 0.0 or not slant > 0.0:
            raise PlanningError(f'cannot project {x.tolist()} onto the cone: its closest '
                                'points are the apex or a whole circle')
        y = self.center + slant * np.array([self._sin * d[0] / rho, self._sin * d[1] / rho,
                                            sign * self._cos])
        self._check_apex(y, 'projected point')
        return y

    def _unrolled(self, x: np.ndarray,
                  gamma: np.ndarray) -> Tuple[float, float, float, np.ndarray]:
        """Slant distance R, azimuth theta, nappe sign and tangent (gamma.e_R, gamma.e_theta)."""
        d = x - self.center
        slant = float(np.linalg.norm(d))
        theta, e_theta = _angle_frame(d)
        return slant, theta, 1.0 if d[2] >= 0.0 else -1.0, np.array(
            [float(gamma @ d) / slant, float(gamma @ e_theta)])

    def _rolled(self, slant: np.ndarray, theta: np.ndarray, sign: float, radial: np.ndarray,
                along: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Points and tangents radial e_R + along e_theta at (R, theta) on nappe ``sign``."""
        c, s = np.cos(theta), np.sin(theta)
        e_r = np.stack((self._sin * c, self._sin * s, np.full(np.shape(theta), sign * self._cos)),
                       axis=-1)
        e_theta = np.stack((-s, c, np.zeros(np.shape(theta))), axis=-1)
        return (self.center + slant[..., None] * e_r,
                radial[..., None] * e_r + along[..., None] * e_theta)

    def _line(self, start: np.ndarray, end: np.ndarray, direction: np.ndarray,
              fraction: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """
        Sample the unrolled segment start -> end: R, developed angle, tangent components.

        ``direction`` is the unit heading carried along the segment (its direction or the
        opposite when rolling backwards). ``start`` lies on the positive developed x axis, so
        the developed angle of every point is atan2 (continuous: a segment clear of the apex
        subtends less than pi).
        """
        delta = end - start
        closest = float(np.clip(-(start @ delta) / float(delta @ delta), 0.0, 1.0))
        gap = float(np.linalg.norm(start + closest * delta))
        if not gap >= APEX_TOLERANCE:
            raise PlanningError(f'the geodesic passes {gap:.3g} m from the apex of the cone '
                                f'(closer than {APEX_TOLERANCE:g} m)')
        q = start + fraction[:, None] * delta
        slant = np.linalg.norm(q, axis=1)
        unit = q / slant[:, None]
        radial = unit @ direction
        along = unit[:, 0] * direction[1] - unit[:, 1] * direction[0]
        return slant, np.arctan2(q[:, 1], q[:, 0]), radial, along

    def geodesic_flow(self, x: np.ndarray, gamma: np.ndarray,
                      s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Follow the straight line of the unrolled cone, rolled back (PlanningError at apex)."""
        if s == 0.0:
            return x, gamma
        slant, theta, sign, tangent = self._unrolled(x, gamma)
        start = np.array([slant, 0.0])
        slant_s, angle, radial, along = self._line(start, start + s * tangent, tangent,
                                                   np.array([1.0]))
        point, heading = self._rolled(slant_s, theta + angle / self._sin, sign, radial, along)
        return point[0], heading[0]

    def closed_form_geodesic(self, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                             samples: int = 65) -> Geodesic:
        """
        Return the straight segment of the unrolled cone with the smallest developed angle.

        The developed angle between the points is (thetaf - theta0) sin(alpha) with the azimuth
        change in (-pi, pi], so less than pi and the segment is the shortest path; at exactly
        +-pi (two mirror geodesics) the one turning the way ``heading`` points is taken.

        Raises
        ------
        PlanningError
            If the points are on different nappes, or x0, xf or the segment come within
            :data:`APEX_TOLERANCE` of the apex.

        """
        self._check_apex(x0, 'start')
        self._check_apex(xf, 'goal')
        slant0, theta0, sign0, tangent0 = self._unrolled(x0, heading)
        slantf, thetaf, signf, _ = self._unrolled(xf, heading)
        if sign0 != signf:
            raise PlanningError(f'{x0.tolist()} and {xf.tolist()} are on the two nappes of the '
                                'cone, which meet only at the apex')
        dtheta = math.remainder(thetaf - theta0, 2.0 * math.pi)
        if abs(abs(dtheta) - math.pi) <= TIE_ANGLE:
            dtheta = math.copysign(math.pi, float(tangent0[1]) or 1.0)
        developed = dtheta * self._sin
        start = np.array([slant0, 0.0])
        end = slantf * np.array([math.cos(developed), math.sin(developed)])
        length = float(np.linalg.norm(end - start))
        if length <= COINCIDENT_TOLERANCE:
            t = _unit(heading)
            return Geodesic(0.0, t, t.copy(), np.array([x0, xf]), np.array([t, t]))
        slant, angle, radial, along = self._line(start, end, (end - start) / length,
                                                 np.linspace(0.0, 1.0, samples))
        points, tangents = self._rolled(slant, theta0 + angle / self._sin, sign0, radial, along)
        points[-1] = xf
        return Geodesic(length, tangents[0].copy(), tangents[-1].copy(), points, tangents,
                        'closed form (unrolled cone)')
