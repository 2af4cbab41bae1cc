"""
The first guesses of the geodesic solver: an adaptive fan of geodesics from the start point.

A fan of geodesics leaving x0 in evenly spaced directions is integrated on one arc-length grid
with long steps (:data:`FAN_STEP_ANGLE`). Its cells, between two neighbouring rays and two grid
lengths, are the image of (theta, s) under the exponential map. The fan stops a little beyond
the first cell that contains xf (geodesics much longer than the shortest are never wanted).
Cells near xf are split by new rays where the rays spread (wider than a fraction of the
curvature radius) or where two neighbouring rays pass xf on opposite sides (a narrow spike of
the wavefront between them), nearest x0 first; then every cell containing xf gives a candidate
(theta, s), interpolated at xf, with first guesses of its states along the way.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple, TYPE_CHECKING

import numpy as np
from rolling_disk_ros.core.geodesics.integration import curvature, directions, MIN_STEPS, \
    project, step

if TYPE_CHECKING:  # a type only: surfaces.py imports the solver (on first use)
    from rolling_disk_ros.core.surfaces import Surface

#: Number of rays of the first fan.
FAN_RAYS = 72
#: Largest turn of the tangent plane |N| h in one step of the fan [rad] (DOP853 is then
#: accurate to about 1e-7 of the length: a first guess).
FAN_STEP_ANGLE = 1.0
#: Most steps of a fan ray; rays needing shorter steps end there.
MAX_FAN_STEPS = 4000
#: The fan stops twice this fraction beyond its first cell containing xf (and the solver does
#: not refine candidates longer than the shortest by more than this fraction).
PRUNE_FRACTION = 0.05
#: Cells near xf are split until narrower than this over the largest |N| met [rad] ...
CELL_SIZE = 1.0
#: ... into SPLIT_PARTS equal angles each, in at most this many levels of at most SPLIT_CELLS
#: cells each (those nearest x0 first), the fan keeping at most MAX_RAYS rays: the angles
#: between rays can shrink by SPLIT_PARTS ** FAN_LEVELS = 4096 (a level costs a whole march,
#: a ray little).
FAN_LEVELS = 6
SPLIT_PARTS = 4
SPLIT_CELLS = 64
MAX_RAYS = 1024
SPLIT_RAYS = 48
MAX_SPLIT_PARTS = 16
#: Closest approaches of neighbouring rays at lengths within this fraction are compared ...
BRACKET_LENGTH = 0.25
#: ... while the rays are at least this far apart [rad] (a fold of the wavefront, where rays
#: cross past a conjugate point, would otherwise be split to the last level; the shortest
#: geodesic never passes a conjugate point).
BRACKET_ANGLE = 2e-3
#: Barycentric slack of the point-in-cell test.
CELL_MARGIN = 1e-9
#: Candidates closer than this in angle [rad] and in relative length are one.
DUPLICATE_ANGLE = 1e-3
#: Newton projections of an interpolated state onto M (its offset is at most about 1e-2 of
#: the curvature radius: three quadratic steps reach rounding).
PROJECTIONS = 3


@dataclass(frozen=True)
class Candidate:
    """
    A first guess: direction angle [rad], length [m], the largest |N| seen [1/m], junctions.

    ``junctions`` (shape (segments - 1, 6)) are guesses of the states at the inner ends of
    ``segments`` equal parts of the geodesic, or None where the fan gives none.
    """

    theta: float
    length: float
    curvature: float
    junctions: Optional[np.ndarray]


def march(surface: Surface, x0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
          theta: np.ndarray, max_length: float, grid: Optional[np.ndarray] = None,
          target: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None
          ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    March geodesics in directions ``theta`` (shape (k,)) on one arc-length grid.

    Without ``grid`` the steps are the smallest FAN_STEP_ANGLE / |N| over the rays (at most
    max_length / MIN_STEPS) up to ``max_length``, or, with ``target`` = (xf, t1, t2), up to
    PRUNE_FRACTION twice beyond the first cell containing xf; with ``grid``, the grid's steps.
    On the first march a ray ends (NaN from then on) at a degenerate point or where it would
    need steps shorter than max_length / MAX_FAN_STEPS (near a singularity such as a cone's
    apex); rays marched on a ``grid`` end only at degenerate points (NaN). Returns the
    grid (shape (m + 1,), from 0), the states (m + 1, k, 6) and the largest |N| so far
    (m + 1, k).
    """
    rays = len(theta)
    y = np.concatenate((np.tile(x0, (rays, 1)), directions(e1, e2, theta)), axis=1)
    lengths = [0.0]
    states = [y]
    kappas = [np.zeros(rays)]
    floor = max_length / MAX_FAN_STEPS
    end = max_length
    while len(lengths) <= MAX_FAN_STEPS and ((lengths[-1] < end) if grid is None
                                             else (len(lengths) < len(grid))):
        if grid is None:
            kappa = curvature(surface, y[:, :3])
            reach = FAN_STEP_ANGLE / kappa
            y[~(reach >= floor)] = np.nan
            if not np.any(reach >= floor):
                break
            h = min(max_length / MIN_STEPS, float(np.min(reach[reach >= floor])),
                    end - lengths[-1])
            kappas.append(np.fmax(kappas[-1], kappa))
        else:
            h = float(grid[len(lengths)] - grid[len(lengths) - 1])
        y = step(surface, y, np.full((rays, 1), h))
        lengths.append(lengths[-1] + h)
        states.append(y)
        if target is not None and end == max_length and len(_containing(
                np.array(states[-2:])[..., :3], *target, CELL_MARGIN)[0]):
            end = min(max_length, lengths[-1] * (1.0 + 2.0 * PRUNE_FRACTION))
    rows = len(grid) if grid is not None else len(lengths)
    states_out = np.full((rows, rays, 6), np.nan)
    states_out[:len(states)] = states
    curvature_out = np.full((rows, rays), np.nan)
    if grid is None:
        curvature_out[:len(kappas)] = kappas[:len(states)]
    else:
        # Rays between the first march's: |N| at all their points at once, then the running
        # maximum along each ray (as the first march records it).
        kappa = curvature(surface, states_out[:-1, :, :3].reshape(-1, 3)).reshape(rows - 1, rays)
        curvature_out[0] = 0.0
        curvature_out[1:] = np.fmax.accumulate(kappa, axis=0)
    return (np.array(lengths) if grid is None else grid), states_out, curvature_out


def _corners(points: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Corners a, b, c, d of the cells: rows i, i + 1 of rays j (a, d) and j + 1 (b, c)."""
    a, d = points[:-1], points[1:]
    return a, np.roll(a, -1, axis=1), np.roll(d, -1, axis=1), d


def _containing(points: np.ndarray, xf: np.ndarray, t1: np.ndarray, t2: np.ndarray,
                margin: float) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Cells of the fan that contain xf, seen in the tangent plane (t1, t2) at xf.

    Rays are the columns of ``points`` (m + 1, k, 3) in cyclic order; cell (i, j) spans rows
    i, i + 1 and rays j, j + 1 (mod k) and contains xf if one of its triangles (a, b, c) and
    (a, c, d) does with barycentric coordinates >= -``margin``, and xf is within the cell's
    diameter of a corner. Returns the rows, the columns, the cell diameters [m] and the
    interpolation weights (shape (n, 4), on the corners a, b, c, d).
    """
    a, b, c, d = _corners(points)
    diameter = np.maximum(np.linalg.norm(a - c, axis=-1), np.linalg.norm(b - d, axis=-1))
    distance = np.linalg.norm(points - xf, axis=-1)
    miss = np.minimum(np.minimum(distance[:-1], distance[1:]),
                      np.roll(np.minimum(distance[:-1], distance[1:]), -1, axis=1))
    with np.errstate(invalid='ignore'):
        near = miss <= diameter
    rows, cols = np.nonzero(near)
    flat = np.stack((a[rows, cols], b[rows, cols], c[rows, cols], d[rows, cols])) - xf
    plane = np.stack((flat @ t1, flat @ t2), axis=-1)
    weights = np.zeros((len(rows), 4))
    inside = np.zeros(len(rows), dtype=bool)
    for second, third in ((1, 2), (2, 3)):
        e, f, g = plane[0], plane[second], plane[third]
        u_vec, v_vec = f - e, g - e
        det = u_vec[:, 0] * v_vec[:, 1] - u_vec[:, 1] * v_vec[:, 0]
        with np.errstate(divide='ignore', invalid='ignore'):
            u = (-e[:, 0] * v_vec[:, 1] + e[:, 1] * v_vec[:, 0]) / det
            v = (-u_vec[:, 0] * e[:, 1] + u_vec[:, 1] * e[:, 0]) / det
        hit = (~inside & (np.abs(det) > 0.0) & (u >= -margin) & (v >= -margin)
               & (u + v <= 1.0 + margin))
        weights[hit, 0] = 1.0 - u[hit] - v[hit]
        weights[hit, second] = u[hit]
        weights[hit, third] = v[hit]
        inside |= hit
    return rows[inside], cols[inside], diameter[rows[inside], cols[inside]], weights[inside]


def _to_split(surface: Surface, grid: np.ndarray, points: np.ndarray, curvature: np.ndarray,
              xf: np.ndarray, contained: np.ndarray, gaps: np.ndarray) -> np.ndarray:
    """
    Rays j whose cells to ray j + 1 must be split, those nearest x0 first.

    A cell is split if it is wider across the rays than CELL_SIZE over the largest |N| its rays met
    so far (``curvature``, shape (m + 1, k)) near xf (xf within the cell's diameter of a corner),
    or if rays j and j + 1 pass xf on opposite sides at their closest approaches at similar lengths
    (within BRACKET_LENGTH) and none of their cells at such a length contains xf (``contained``:
    rows and columns of the cells that do, shape (2, n)) and the rays are BRACKET_ANGLE or more
    apart (``gaps``, shape (k,) [rad]): then the wavefront between them sweeps over xf, possibly in
    a spike narrower than the cell. Returns at most SPLIT_CELLS indices, ordered by the arc length
    of the first such cell.
    """
    a, b, c, d = _corners(points)
    diameter = np.maximum(np.linalg.norm(a - c, axis=-1), np.linalg.norm(b - d, axis=-1))
    width = np.maximum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(d - c, axis=-1))
    distance = np.linalg.norm(points - xf, axis=-1)
    miss = np.min([distance[:-1], distance[1:], np.roll(distance[:-1], -1, axis=1),
                   np.roll(distance[1:], -1, axis=1)], axis=0)
    rays = points.shape[1]
    first = np.full(rays, np.inf)
    kappa = np.fmax(curvature[1:], np.roll(curvature[1:], -1, axis=1))
    with np.errstate(invalid='ignore'):
        wide = (miss <= diameter) & (width * np.fmax(kappa, 1.0 / grid[-1]) > CELL_SIZE)
    first[np.any(wide, axis=0)] = grid[np.argmax(wide, axis=0)[np.any(wide, axis=0)]]
    with np.errstate(invalid='ignore'):
        minimum = (distance[1:-1] <= distance[:-2]) & (distance[1:-1] < distance[2:])
    rows, cols = np.nonzero(minimum)
    rows = rows + 1
    if len(rows):
        at = points[rows, cols]
        left = np.cross(surface.normal(at), points[rows + 1, cols] - points[rows - 1, cols])
        side = np.einsum('ki,ki->k', xf - at, left)
        by_ray: List[List[Tuple[float, float]]] = [[] for _ in range(rays)]
        for i, j, sign in zip(rows, cols, side):
            by_ray[j].append((float(grid[i]), float(sign)))
        inside: List[List[float]] = [[] for _ in range(rays)]
        for i, j in zip(*contained):
            inside[j].append(float(grid[i]))
        for j in range(rays):
            for length, sign in by_ray[j]:
                if gaps[j] < BRACKET_ANGLE or any(
                        abs(length - other) <= BRACKET_LENGTH * max(length, other)
                        for other in inside[j]):
                    continue
                if any(abs(length - other) <= BRACKET_LENGTH * max(length, other) and
                       sign * other_sign <= 0.0 for other, other_sign in by_ray[(j + 1) % rays]):
                    first[j] = min(first[j], length)
    order = np.argsort(first, kind='stable')
    return order[np.isfinite(first[order])][:SPLIT_CELLS]


def _tangent_basis(surface: Surface, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    n = surface.normal(x)
    t1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def candidates(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
               e2: np.ndarray, max_length: float, segments: int) -> List[Candidate]:
    """
    First guesses from an adaptive fan of geodesics of length ``max_length`` from x0.

    FAN_RAYS rays on one arc-length grid form cells (the image of (theta, s) under the exponential
    map); the grid ends shortly after the first cell containing xf (see :func:`march`). Cells near
    xf wider than CELL_SIZE / |N|, or whose rays pass xf on opposite sides (see :func:`_to_split`),
    are split by SPLIT_PARTS - 1 rays evenly spaced in their angle, level after level (at most
    FAN_LEVELS levels and MAX_RAYS rays), so that the cells around xf are small where the geodesics
    spread. Every cell that contains xf gives (theta, s) interpolated at xf, and the states at
    ``segments`` equal parts of s along it (see :func:`_junctions`). Sorted by length.
    """
    t1, t2 = _tangent_basis(surface, xf)
    theta = np.linspace(0.0, 2.0 * math.pi, FAN_RAYS, endpoint=False)
    grid, states, kappa_run = march(surface, x0, e1, e2, theta, max_length,
                                    target=(xf, t1, t2))
    if len(grid) < 2 or not np.any(np.isfinite(kappa_run)):
        return []
    for _ in range(FAN_LEVELS):
        contained = _containing(states[..., :3], xf, t1, t2, CELL_MARGIN)[:2]
        following = np.roll(theta, -1)
        following = np.where(following <= theta, following + 2.0 * math.pi, following)
        wide = np.sort(_to_split(surface, grid, states[..., :3], kappa_run, xf, contained,
                                 following - theta))
        split = min(MAX_SPLIT_PARTS, max(SPLIT_PARTS, 1 + SPLIT_RAYS // max(len(wide), 1)))
        if len(wide) == 0 or len(theta) + (split - 1) * len(wide) > MAX_RAYS:
            break
        parts = np.arange(1, split) / split
        middle = (theta[wide, None] + parts * (following[wide] - theta[wide])[:, None]).ravel()
        _, new_states, new_kappa = march(surface, x0, e1, e2, middle, max_length, grid)
        theta = np.concatenate((theta, np.mod(middle, 2.0 * math.pi)))
        order = np.argsort(theta)
        theta = theta[order]
        states = np.concatenate((states, new_states), axis=1)[:, order]
        kappa_run = np.concatenate((kappa_run, new_kappa), axis=1)[:, order]
    rows, cols, _, weights = _containing(states[..., :3], xf, t1, t2, CELL_MARGIN)
    following = np.roll(theta, -1)
    following = np.where(following <= theta, following + 2.0 * math.pi, following)
    angles = weights @ np.array([1.0, 0.0, 0.0, 1.0]) * theta[cols] + \
        weights @ np.array([0.0, 1.0, 1.0, 0.0]) * following[cols]
    lengths = weights @ np.array([1.0, 1.0, 0.0, 0.0]) * grid[rows] + \
        weights @ np.array([0.0, 0.0, 1.0, 1.0]) * grid[rows + 1]
    found: List[Candidate] = []
    for i, j, angle, length, weight in zip(rows, cols, angles, lengths, weights):
        if not any(abs(angle - c.theta) < DUPLICATE_ANGLE and
                   abs(length - c.length) < DUPLICATE_ANGLE * length for c in found):
            pair = [j, (j + 1) % len(theta)]
            kappa = np.nanmax(kappa_run[i + 1, pair])
            junctions = _junctions(surface, grid, states[:, pair], float(weight[1] + weight[2]),
                                   float(length), float(kappa), segments)
            found.append(Candidate(float(angle), float(length), float(kappa), junctions))
    return sorted(found, key=lambda c: c.length)


def _junctions(surface: Surface, grid: np.ndarray, pair: np.ndarray, fraction: float,
               length: float, kappa: float, segments: int) -> Optional[np.ndarray]:
    """
    States at arc lengths m length / segments (m = 1 .. segments - 1) between two fan rays.

    ``pair`` holds the rays' states on the fan's grid (shape (m + 1, 2, 6)); each is
    interpolated in arc length (cubic Hermite, x with its derivative v), the two are blended
    with weight ``fraction`` on the second, and the result is projected onto M and its unit
    tangents. Returns shape (segments - 1, 6), the junctions' first guesses for multiple
    shooting (:mod:`rolling_disk_ros.core.geodesics.shooting`), or None where the rays are
    farther apart than CELL_SIZE / ``kappa`` [1/m] at a junction (a blend of geodesics that
    far apart is no guess; the solver then shoots the candidate instead).
    """
    at = length * np.arange(1, segments) / segments
    i = np.clip(np.searchsorted(grid, at, side='right') - 1, 0, len(grid) - 2)
    h = (grid[i + 1] - grid[i])[:, None, None]
    t = ((at - grid[i])[:, None, None]) / h
    x0, v0, x1, v1 = pair[i, :, :3], pair[i, :, 3:], pair[i + 1, :, :3], pair[i + 1, :, 3:]
    x = ((2 * t ** 3 - 3 * t ** 2 + 1) * x0 + (t ** 3 - 2 * t ** 2 + t) * h * v0
         + (3 * t ** 2 - 2 * t ** 3) * x1 + (t ** 3 - t ** 2) * h * v1)
    v = ((6 * t ** 2 - 6 * t) * (x0 - x1) / h + (3 * t ** 2 - 4 * t + 1) * v0
         + (3 * t ** 2 - 2 * t) * v1)
    if not np.max(np.linalg.norm(x[:, 0] - x[:, 1], axis=1)) * kappa <= CELL_SIZE:
        return None
    y = np.concatenate(((1.0 - fraction) * x[:, 0] + fraction * x[:, 1],
                        (1.0 - fraction) * v[:, 0] + fraction * v[:, 1]), axis=1)
    for _ in range(PROJECTIONS):
        y = project(surface, y)
    return y
