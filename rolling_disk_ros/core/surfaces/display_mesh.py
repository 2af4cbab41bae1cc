"""
A triangle mesh of the surface M = {phi = 0} inside a cube around the working area.

For display (the simulator's ``markers`` topic): any surface kind, closed or not, is meshed the
same way. phi is sampled on a grid of cubes; every cube is split into six tetrahedra sharing
its main diagonal (Kuhn's triangulation, so neighbouring cubes agree and the mesh has no
cracks); in each tetrahedron whose corners change sign, the zero of phi is cut out by one
triangle (one corner apart from three) or two (two against two), with vertices on the edges
by linear interpolation ("marching tetrahedra"). Each vertex is then moved onto M by the
surface's own :meth:`~rolling_disk_ros.core.surfaces.surface.Surface.project`, so every vertex lies
on M to the projection's round-off, and every triangle is wound so that its normal points along
n (the surface's outward side).
"""

from __future__ import annotations

from dataclasses import dataclass
import itertools
from typing import List, Sequence, Tuple

import numpy as np

from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.surfaces.surface import Surface

#: The grid is shifted by this fraction of a cell from the centre, so that surfaces through
#: the centre along grid planes (a plane through the start point) do not pass through grid
#: points (which would give degenerate triangles).
GRID_OFFSET = 0.3819660112501051
#: A vertex that the projection moves farther than this many cells is dropped with its
#: triangles (the projection found another part of M, or none).
MAX_PROJECTION_CELLS = 1.0
#: Triangles with an area below this fraction of a cell's face are dropped (degenerate).
MIN_AREA_FRACTION = 1e-9
#: Most grid cells per side: bounds the memory and time of one mesh.
MAX_CELLS_PER_SIDE = 400

# Corner c of a unit cube is at (c & 1, c >> 1 & 1, c >> 2 & 1); the six tetrahedra of the
# Kuhn triangulation are the monotone corner paths from 0 to 7.
_CORNERS = np.array([(c & 1, c >> 1 & 1, c >> 2 & 1) for c in range(8)])
_TETRAHEDRA = np.array([
    (0, 1 << a, (1 << a) | (1 << b), 7) for a, b in itertools.permutations(range(3), 2)])


def _case_table() -> List[List[Tuple[Tuple[int, int], ...]]]:
    """For each sign mask of a tetrahedron's 4 corners: its triangles, as 3 edges each."""
    table = []
    for mask in range(16):
        inside = [i for i in range(4) if mask >> i & 1]
        outside = [i for i in range(4) if not mask >> i & 1]
        if len(inside) in (1, 3):
            lone, others = (inside, outside) if len(inside) == 1 else (outside, inside)
            table.append([tuple((lone[0], j) for j in others)])
        elif len(inside) == 2:
            (a, b), (c, d) = inside, outside
            table.append([((a, c), (a, d), (b, d)), ((a, c), (b, d), (b, c))])
        else:
            table.append([])
    return table


_CASES = _case_table()


@dataclass(frozen=True)
class SurfaceMesh:
    """
    Triangles on a surface.

    Attributes
    ----------
    vertices : ndarray, shape (k, 3)
        Vertices on M [m].
    triangles : ndarray of int, shape (m, 3)
        Indices into ``vertices``, wound counter-clockwise seen from the side n points to.

    """

    vertices: np.ndarray
    triangles: np.ndarray

    def triangle_points(self) -> np.ndarray:
        """Return the corners of every triangle in order, shape (3 m, 3) (a triangle list)."""
        return self.vertices[self.triangles.reshape(-1)]


def surface_mesh(surface: Surface, center: Sequence[float], half_width: float,
                 cell: float) -> SurfaceMesh:
    """
    Mesh the part of M inside the cube of ``half_width`` around ``center``.

    Parameters
    ----------
    surface : Surface
        The surface M.
    center : array_like, shape (3,)
        Centre of the cube [m] (the working area's, e.g. the start point).
    half_width : float
        Half the cube's side [m], > 0.
    cell : float
        Side of the grid cells [m], > 0; the triangles are about this size.

    Returns
    -------
    SurfaceMesh
        Possibly empty (no part of M in the cube).

    Raises
    ------
    ValueError
        If ``half_width`` or ``cell`` is not positive, or the grid would have more than
        :data:`MAX_CELLS_PER_SIDE` cells per side.

    """
    if not (half_width > 0.0 and cell > 0.0):
        raise ValueError(f'half_width {half_width} and cell {cell} must be positive')
    cells = int(np.ceil(2.0 * half_width / cell))
    if cells > MAX_CELLS_PER_SIDE:
        raise ValueError(f'{cells} cells per side (half_width {half_width} m, cell {cell} m): '
                         f'at most {MAX_CELLS_PER_SIDE}')
    axis = (np.arange(cells + 1) - cells / 2.0 + GRID_OFFSET) * cell
    center = np.asarray(center, dtype=float)
    grid = center + np.stack(np.meshgrid(axis, axis, axis, indexing='ij'), axis=-1)
    with np.errstate(all='ignore'):
        inside = surface.phi(grid) < 0.0  # NaN (outside a domain): False
    shape = np.array(inside.shape)
    flat_inside = inside.reshape(-1)
    strides = np.array([shape[1] * shape[2], shape[2], 1])
    origins = np.stack(np.meshgrid(*(np.arange(cells),) * 3, indexing='ij'),
                       axis=-1).reshape(-1, 3) @ strides
    corner_offsets = _CORNERS @ strides
    # Global grid indices of the 4 corners of every tetrahedron: shape (cubes * 6, 4).
    tets = (origins[:, None, None] + corner_offsets[_TETRAHEDRA][None]).reshape(-1, 4)
    masks = (flat_inside[tets] * (1 << np.arange(4))).sum(axis=1)
    edges = []
    for mask in range(1, 15):
        selected = tets[masks == mask]
        for triangle in _CASES[mask]:
            edges.append(np.stack([np.sort(selected[:, list(edge)], axis=1)
                                   for edge in triangle], axis=1))
    if not edges:
        return SurfaceMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))
    edges = np.concatenate(edges)  # (m, 3, 2): the grid edge of each triangle corner
    unique, corner_vertex = np.unique(edges.reshape(-1, 2), axis=0, return_inverse=True)
    points = grid.reshape(-1, 3)
    with np.errstate(all='ignore'):
        values = surface.phi(points[unique])
    t = values[:, 0] / (values[:, 0] - values[:, 1])
    t = np.where(np.isfinite(t), np.clip(t, 0.0, 1.0), 0.5)
    guesses = points[unique[:, 0]] + t[:, None] * (points[unique[:, 1]] - points[unique[:, 0]])
    vertices, valid = _project_all(surface, guesses, MAX_PROJECTION_CELLS * cell)
    triangles = corner_vertex.reshape(-1, 3)
    triangles = triangles[valid[triangles].all(axis=1)]
    return _oriented(surface, vertices, triangles, MIN_AREA_FRACTION * cell * cell)


def _project_all(surface: Surface, guesses: np.ndarray,
                 max_move: float) -> Tuple[np.ndarray, np.ndarray]:
    """Project each guess onto M; return the points and which ones are good."""
    vertices = np.array(guesses)
    valid = np.zeros(len(guesses), dtype=bool)
    for i, guess in enumerate(guesses):
        try:
            y = surface.project(guess)
        except (PlanningError, ValueError, ArithmeticError):
            continue
        if np.all(np.isfinite(y)) and float(np.linalg.norm(y - guess)) <= max_move:
            vertices[i] = y
            valid[i] = True
    return vertices, valid


def _oriented(surface: Surface, vertices: np.ndarray, triangles: np.ndarray,
              min_area: float) -> SurfaceMesh:
    """Drop degenerate triangles, wind the rest counter-clockwise about n; drop unused vertices."""
    a, b, c = (vertices[triangles[:, i]] for i in range(3))
    normals = np.cross(b - a, c - a)
    keep = 0.5 * np.linalg.norm(normals, axis=1) > min_area
    triangles, normals = triangles[keep], normals[keep]
    centroids = vertices[triangles].mean(axis=1)
    with np.errstate(all='ignore'):
        outward = np.einsum('ij,ij->i', normals, surface.gradient(centroids)) >= 0.0
    triangles = np.where(outward[:, None], triangles, triangles[:, [0, 2, 1]])
    used, compact = np.unique(triangles.reshape(-1), return_inverse=True)
    return SurfaceMesh(vertices[used], compact.reshape(-1, 3))
