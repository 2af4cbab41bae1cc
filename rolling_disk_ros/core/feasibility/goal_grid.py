"""
Grids of goal points over a surface, for the reachability map (:mod:`.reachability`).

Every surface kind is covered by a rows x cols grid of a chart of its own, so that the points
form a quadrilateral mesh that a figure can colour: the plane by a square in its tangent
coordinates around the start, the sphere and the ellipsoid by longitude and latitude (cell
centres, so that no row collapses to a pole), the torus by its two angles, the cylinder and the
hyperboloid by azimuth and height around the start, the cone by azimuth and slant distance on
the start's nappe. A surface without a known chart (``implicit``) is seen from the centroid c of
its mesh around the start (:func:`~rolling_disk_ros.core.surfaces.display_mesh.surface_mesh`): the
grid point of direction d(longitude, latitude) is the projection of c + rho d onto M, rho the
mesh's mean distance from c; where the projection fails the point is NaN (star-shaped surfaces,
like the ellipsoid of ``config/implicit.yaml``, are covered whole).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import InvalidParameterError, PlanningError
from rolling_disk_ros.core.surfaces import InsideSurface, Plane, Sphere, Surface
from rolling_disk_ros.core.surfaces.display_mesh import surface_mesh
from rolling_disk_ros.core.surfaces.quadrics import APEX_TOLERANCE, Cone, Cylinder, Ellipsoid, \
    Hyperboloid
from rolling_disk_ros.core.surfaces.torus import Torus

#: Range of the grid size (points per side): 2 x 2 to 200 x 200 maneuvers.
GRID_SIZE_RANGE = (2, 200)
#: The cone's slant distances stay this fraction of the start's slant distance off the apex.
APEX_CLEARANCE = 0.05
#: Cells per side of the mesh whose centroid is the centre of a chart-less surface's grid.
CENTROID_MESH_CELLS = 24


@dataclass(frozen=True, eq=False)
class GoalGrid:
    """
    Goal points on a surface, on a rows x cols grid of a chart.

    Attributes
    ----------
    points : ndarray, shape (rows, cols, 3)
        Points on M [m]; NaN where the chart has no point of M.
    u, v : ndarray, shape (rows,) and (cols,)
        The chart's coordinates of the rows and the columns.
    labels : tuple of str
        Names (with units) of u and v, for figure axes.
    planar : bool
        The surface is a plane: (u, v) are its own Cartesian coordinates [m].
    periodic : tuple of bool
        Whether u, v go once round (the last row or column neighbours the first).

    """

    points: np.ndarray
    u: np.ndarray
    v: np.ndarray
    labels: Tuple[str, str]
    planar: bool = False
    periodic: Tuple[bool, bool] = (False, False)


def _cells(low: float, high: float, count: int) -> np.ndarray:
    """``count`` cell centres evenly spread over [low, high]."""
    return low + (np.arange(count) + 0.5) * (high - low) / count


def _periodic(count: int) -> np.ndarray:
    """``count`` angles over one turn, from -pi, endpoint excluded."""
    return -math.pi + 2.0 * math.pi * np.arange(count) / count


def _tangent_frame(surface: Surface, x0: np.ndarray,
                   heading: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    n = surface.normal(x0)
    e1 = heading - float(heading @ n) * n
    length = float(np.linalg.norm(e1))
    if not length > 0.0:
        e1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
        length = float(np.linalg.norm(e1))
    e1 = e1 / length
    return e1, np.cross(n, e1)


def goal_grid(surface: Surface, start: Sequence[float], start_heading: Sequence[float],
              size: int, extent: float) -> GoalGrid:
    """
    Cover the surface (or its part within ``extent`` of the start) with size x size goals.

    Parameters
    ----------
    surface : Surface
        The surface M (either side: the chart is that of its point set).
    start, start_heading : array_like, shape (3,)
        The start point (on M) and heading: the plane's chart is centred there, along the
        heading, and the unbounded kinds are cut around it.
    size : int
        Points per side, in :data:`GRID_SIZE_RANGE`.
    extent : float
        Half the side of the plane's square, half the height range of the cylinder and the
        hyperboloid, the slant range of the cone either side of the start [m], > 0; also the
        half side of the mesh cube of a chart-less surface. The closed kinds are covered whole.

    Raises
    ------
    InvalidParameterError
        A size or an extent out of range.

    """
    low, high = GRID_SIZE_RANGE
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) \
            or not low <= size <= high:
        raise InvalidParameterError('grid', size, f'an integer in [{low}, {high}]')
    if not (math.isfinite(extent) and extent > 0.0):
        raise InvalidParameterError('extent', extent, 'a finite number > 0 m')
    x0 = np.asarray(start, dtype=float)
    geometry = surface.outside if isinstance(surface, InsideSurface) else surface
    if isinstance(geometry, Plane):
        e1, e2 = _tangent_frame(geometry, x0, np.asarray(start_heading, dtype=float))
        u = np.linspace(-extent, extent, size)
        uu, vv = np.meshgrid(u, u, indexing='ij')
        points = x0 + uu[..., None] * e1 + vv[..., None] * e2
        return GoalGrid(points, u, u.copy(), ('u (start heading) [m]', 'v [m]'), True)
    if isinstance(geometry, (Sphere, Ellipsoid)):
        axes = (np.full(3, geometry.radius) if isinstance(geometry, Sphere)
                else geometry.semi_axes)
        lon, lat = _periodic(size), _cells(-0.5 * math.pi, 0.5 * math.pi, size)
        lo, la = np.meshgrid(lon, lat, indexing='ij')
        unit = np.stack((np.cos(la) * np.cos(lo), np.cos(la) * np.sin(lo), np.sin(la)), axis=-1)
        return GoalGrid(geometry.center + axes * unit, lon, lat,
                        ('longitude [rad]', 'latitude [rad]'), periodic=(True, False))
    if isinstance(geometry, Torus):
        theta = _periodic(size)
        azimuth, tube = np.meshgrid(theta, theta, indexing='ij')
        rho = geometry.major_radius + geometry.minor_radius * np.cos(tube)
        points = geometry.center + np.stack((rho * np.cos(azimuth), rho * np.sin(azimuth),
                                             geometry.minor_radius * np.sin(tube)), axis=-1)
        return GoalGrid(points, theta, theta.copy(), ('azimuth [rad]', 'tube angle [rad]'),
                        periodic=(True, True))
    if isinstance(geometry, (Cylinder, Hyperboloid)):
        z0 = float(x0[2] - geometry.center[2])
        theta, z = _periodic(size), np.linspace(z0 - extent, z0 + extent, size)
        azimuth, height = np.meshgrid(theta, z, indexing='ij')
        if isinstance(geometry, Cylinder):
            a = b = geometry.radius
            scale = np.ones_like(height)
        else:
            a, b, c = geometry.semi_axes
            scale = np.sqrt(1.0 + (height / c) ** 2)
        points = geometry.center + np.stack((a * scale * np.cos(azimuth),
                                             b * scale * np.sin(azimuth), height), axis=-1)
        return GoalGrid(points, theta, z, ('azimuth [rad]', 'height above the centre [m]'),
                        periodic=(True, False))
    if isinstance(geometry, Cone):
        d = x0 - geometry.center
        slant0 = float(np.linalg.norm(d))
        sign = 1.0 if d[2] >= 0.0 else -1.0
        nearest = max(APEX_CLEARANCE * slant0, slant0 - extent, 2.0 * APEX_TOLERANCE)
        theta, slant = _periodic(size), np.linspace(nearest, slant0 + extent, size)
        azimuth, s = np.meshgrid(theta, slant, indexing='ij')
        sin, cos = math.sin(geometry.half_angle), math.cos(geometry.half_angle)
        points = geometry.center + s[..., None] * np.stack(
            (sin * np.cos(azimuth), sin * np.sin(azimuth), np.full(s.shape, sign * cos)),
            axis=-1)
        return GoalGrid(points, theta, slant, ('azimuth [rad]', 'slant distance [m]'),
                        periodic=(True, False))
    return _radial_grid(surface, x0, size, extent)


def _radial_grid(surface: Surface, x0: np.ndarray, size: int, extent: float) -> GoalGrid:
    """Cover a surface without a chart: directions from its mesh's centroid."""
    mesh = surface_mesh(surface, x0, extent, 2.0 * extent / CENTROID_MESH_CELLS)
    center = mesh.vertices.mean(axis=0) if len(mesh.vertices) else x0 - surface.normal(x0)
    rho = float(np.mean(np.linalg.norm(mesh.vertices - center, axis=1))) \
        if len(mesh.vertices) else 1.0
    lon, lat = _periodic(size), _cells(-0.5 * math.pi, 0.5 * math.pi, size)
    points = np.full((size, size, 3), np.nan)
    for i, a in enumerate(lon):
        for j, b in enumerate(lat):
            guess = center + rho * np.array([math.cos(b) * math.cos(a),
                                             math.cos(b) * math.sin(a), math.sin(b)])
            try:
                points[i, j] = surface.project(guess)
            except (PlanningError, ValueError, ArithmeticError):
                continue
    return GoalGrid(points, lon, lat, ('longitude from the centroid [rad]',
                                       'latitude from the centroid [rad]'), periodic=(True, False))
