"""
Numerical shortest geodesics between two points of any implicit surface.

At unit speed a geodesic of M = {phi = 0} solves the implicit-surface geodesic equation
(reference notes, section 2.1; Simbody's GeodesicOnImplicitSurface)

    x' = v,    v' = -(v^T H(x) v / |grad phi(x)|^2) grad phi(x),

which is also what the disk's (4)-(5) reduce to when it rolls with w_s = 0. It is integrated
with the 8th-order Dormand-Prince tableau, each step followed by the projection of x onto M
(Newton along grad phi) and of v onto the unit tangent vectors, with steps that turn the
tangent plane by a bounded angle (|N| h).

The two-point problem x(0) = x0, x(s) = xf is solved in two stages:

1. a global first guess: a fan of geodesics leaving x0 in evenly spaced directions is
   integrated on one arc-length grid (all rays at once, vectorised). Its cells, between two
   neighbouring rays and two grid lengths, are the image of (theta, s) under the exponential
   map. Cells near xf are split by new rays where the rays spread (wider than a fraction of
   the curvature radius) or where two neighbouring rays pass xf on opposite sides (a narrow
   spike of the wavefront between them), nearest x0 first; then every cell containing xf
   gives a candidate (theta, s), interpolated at xf. The fan is lengthened (2, 4, 8, 16
   chords) until a candidate converges.
2. shooting: Gauss-Newton on (direction angle theta, length s) with the end-point residual
   x(s) - xf, the theta column of the Jacobian by central differences and the s column the
   end tangent, on a fixed uniform step grid (so the discrete map is smooth).

Each converged geodesic is verified by integrating it again with twice the steps: its end must
lie within :data:`VERIFY_TOLERANCE` of xf, otherwise it is discarded. The shortest verified one
is returned (ties, within :data:`TIE_TOLERANCE`, go to the start tangent nearest the current
heading); if there is none, :class:`PlanningError` is raised; a wrong path is never returned.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

import numpy as np
from rolling_disk_ros.core.errors import PlanningError
from rolling_disk_ros.core.surfaces import Geodesic, Surface
from scipy.integrate import DOP853

#: Number of rays of the first-guess fan.
FAN_RAYS = 72
#: Fan lengths tried, in chords |xf - x0|.
FAN_LENGTHS = (2.0, 4.0, 8.0, 16.0)
#: Largest turn of the tangent plane |N| h in one step of the fan [rad].
FAN_STEP_ANGLE = 0.3
#: Largest turn |N| h in one step of the shooting integration [rad].
SHOOT_STEP_ANGLE = 0.15
#: Most steps of a fan ray; rays needing shorter steps end there.
MAX_FAN_STEPS = 4000
#: Fewest steps of a shot (flat surfaces have N = 0).
MIN_STEPS = 16
#: Candidates (shortest first) longer than the shortest geodesic found by more than this
#: fraction are not refined.
PRUNE_FRACTION = 0.05
#: Cells near xf are split until narrower than this over the largest |N| met [rad] ...
CELL_SIZE = 0.3
#: ... in at most this many levels of at most SPLIT_RAYS new rays each (the cells nearest
#: x0 first), the fan keeping at most MAX_RAYS rays.
FAN_LEVELS = 12
SPLIT_RAYS = 64
MAX_RAYS = 1024
#: Closest approaches of neighbouring rays at lengths within this fraction are compared.
BRACKET_LENGTH = 0.25
#: Barycentric slack of the point-in-cell test.
CELL_MARGIN = 1e-9
#: Candidates closer than this in angle [rad] and in relative length are one.
DUPLICATE_ANGLE = 1e-3
#: Candidates refined at most, shortest first.
MAX_CANDIDATES = 16
#: Gauss-Newton iterations per candidate.
NEWTON_MAX_ITERATIONS = 25
#: Step halvings in the Gauss-Newton line search.
LINE_SEARCH_HALVINGS = 12
#: Gauss-Newton on the coarse grid stops when |x(s) - xf| is below this times (1 + |xf|) [m].
COARSE_TOLERANCE = 1e-7
#: Geodesics longer on the coarse grid than this fraction above the best are dropped.
COARSE_MARGIN = 1e-6
#: Gauss-Newton on the fine grid stops when |x(s) - xf| is below this times (1 + |xf|) [m].
NEWTON_TOLERANCE = 1e-12
#: A verified geodesic ends within this times (1 + |xf|) of xf with twice the steps [m].
VERIFY_TOLERANCE = 1e-10
#: Central-difference increment of the direction angle [rad].
ANGLE_INCREMENT = 1e-6
#: Geodesics whose lengths differ by less than this fraction are tied.
TIE_TOLERANCE = 1e-9
#: Points closer than this [m] are the same point (zero-length geodesic).
COINCIDENT_TOLERANCE = 1e-12
#: Gradients smaller than this are degenerate (the unit normal is undefined).
GRADIENT_TOLERANCE = 1e-12
#: Newton steps of the projection onto M after each integration step.
PROJECTION_ITERATIONS = 2

_STAGES = DOP853.n_stages
_A = DOP853.A[:_STAGES, :_STAGES]
_B = DOP853.B
_METHOD = 'shooting (DOP853 with projection, Gauss-Newton from a fan of {rays} rays)'


class _ShotFailed(Exception):
    """A geodesic ran into a degenerate point or produced non-finite numbers."""


@dataclass(frozen=True)
class _Candidate:
    """A first guess: direction angle [rad], length [m] and the largest |N| seen [1/m]."""

    theta: float
    length: float
    curvature: float


def _acceleration(surface: Surface, y: np.ndarray, curvature: bool = False,
                  strict: bool = True) -> Tuple[np.ndarray, Optional[np.ndarray]]:
    """
    Right-hand side (x', v') of the geodesic equation for y of shape (k, 6).

    With ``curvature``, also |N|_F at the points, shape (k,) [1/m], else None. A degenerate
    point (|grad phi| below GRADIENT_TOLERANCE) raises _ShotFailed if ``strict``, else gives
    NaN for that ray.
    """
    x, v = y[:, :3], y[:, 3:]
    g = surface.gradient(x)
    h = surface.hessians(x)
    gg = np.einsum('ki,ki->k', g, g)
    regular = gg >= GRADIENT_TOLERANCE ** 2
    if not np.all(regular):
        if strict:
            raise _ShotFailed
        gg = np.where(regular, gg, np.nan)
    q = np.einsum('ki,kij,kj->k', v, h, v)
    rate = np.concatenate((v, -(q / gg)[:, None] * g), axis=1)
    if not curvature:
        return rate, None
    n = g / np.sqrt(gg)[:, None]
    tangential = h - n[:, :, None] * np.einsum('ki,kij->kj', n, h)[:, None, :]
    return rate, np.sqrt(np.einsum('kij,kij->k', tangential, tangential) / gg)


def _project(surface: Surface, y: np.ndarray, strict: bool = True) -> np.ndarray:
    """
    Project positions onto M and velocities onto unit tangents, y of shape (k, 6).

    Non-finite results raise _ShotFailed if ``strict``, else stay NaN in their rows.
    """
    x, v = y[:, :3], y[:, 3:]
    for _ in range(PROJECTION_ITERATIONS):
        g = surface.gradient(x)
        x = x - (surface.phi(x) / np.einsum('ki,ki->k', g, g))[:, None] * g
    n = surface.normal(x)
    v = v - np.einsum('ki,ki->k', v, n)[:, None] * n
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    y = np.concatenate((x, v), axis=1)
    if strict and not np.all(np.isfinite(y)):
        raise _ShotFailed
    return y


def _step(surface: Surface, y: np.ndarray, h: np.ndarray, first: np.ndarray,
          strict: bool = True) -> np.ndarray:
    """One projected DOP853 step of lengths h (shape (k, 1)); ``first`` is the rhs at y."""
    k = np.empty((_STAGES, y.size))
    k[0] = first.ravel()
    for i in range(1, _STAGES):
        increment = (_A[i, :i] @ k[:i]).reshape(y.shape)
        k[i] = _acceleration(surface, y + h * increment, strict=strict)[0].ravel()
    return _project(surface, y + h * (_B @ k).reshape(y.shape), strict)


def _directions(e1: np.ndarray, e2: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Return the unit tangents cos(theta) e1 + sin(theta) e2, shape (k, 3)."""
    return np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2


def _shoot(surface: Surface, x0: np.ndarray, directions: np.ndarray, length: float, steps: int,
           every: int = 0) -> Tuple[np.ndarray, float, List[np.ndarray]]:
    """
    Integrate geodesics from x0 over ``length`` [m] in ``steps`` equal steps.

    Returns the end states (k, 6), the largest |N| met [1/m], and the states after every
    ``every`` steps (including the start) if ``every`` > 0.
    """
    y = np.concatenate((np.tile(x0, (len(directions), 1)), directions), axis=1)
    h = np.full((len(directions), 1), length / steps)
    samples = [y] if every else []
    curvature = 0.0
    for i in range(steps):
        rate, kappa = _acceleration(surface, y, curvature=True)
        curvature = max(curvature, float(kappa.max()))
        y = _step(surface, y, h, rate)
        if every and (i + 1) % every == 0:
            samples.append(y)
    return y, curvature, samples


def _steps_for(length: float, curvature: float, step_angle: float) -> int:
    return max(MIN_STEPS, int(math.ceil(length * curvature / step_angle)))


def _march(surface: Surface, x0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
           theta: np.ndarray, max_length: float,
           grid: Optional[np.ndarray] = None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    March geodesics in directions ``theta`` (shape (k,)) on one arc-length grid.

    Without ``grid`` the steps are the smallest FAN_STEP_ANGLE / |N| over the rays (at most
    max_length / MIN_STEPS) up to ``max_length``; with it, the grid's steps. A ray ends (NaN
    from then on) at a degenerate point or where it would need steps shorter than
    max_length / MAX_FAN_STEPS (near a singularity such as a cone's apex). Returns the grid
    (shape (m + 1,), from 0), the points (m + 1, k, 3) and the largest |N| so far (m + 1, k).
    """
    rays = len(theta)
    y = np.concatenate((np.tile(x0, (rays, 1)), _directions(e1, e2, theta)), axis=1)
    lengths = [0.0]
    points = [y[:, :3]]
    curvature = [np.zeros(rays)]
    floor = max_length / MAX_FAN_STEPS
    with np.errstate(invalid='ignore', divide='ignore'):
        while (lengths[-1] < max_length) if grid is None else (len(lengths) < len(grid)):
            rate, kappa = _acceleration(surface, y, curvature=True, strict=False)
            reach = FAN_STEP_ANGLE / kappa
            y[~(reach >= floor)] = np.nan
            if grid is None:
                if not np.any(reach >= floor):
                    break
                h = min(max_length / MIN_STEPS, float(np.nanmin(np.where(reach >= floor, reach,
                                                                         np.nan))),
                        max_length - lengths[-1])
            else:
                h = float(grid[len(lengths)] - grid[len(lengths) - 1])
            y = _step(surface, y, np.full((rays, 1), h), rate, strict=False)
            lengths.append(lengths[-1] + h)
            points.append(y[:, :3])
            curvature.append(np.fmax(curvature[-1], kappa))
    rows = len(grid) if grid is not None else len(lengths)
    points_out = np.full((rows, rays, 3), np.nan)
    curvature_out = np.full((rows, rays), np.nan)
    points_out[:len(points)] = points
    curvature_out[:len(curvature)] = curvature
    return (np.array(lengths) if grid is None else grid), points_out, curvature_out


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
    a, d = points[:-1], points[1:]
    b, c = np.roll(a, -1, axis=1), np.roll(d, -1, axis=1)
    corners = np.stack((a, b, c, d))
    diameter = np.maximum(np.linalg.norm(a - c, axis=-1), np.linalg.norm(b - d, axis=-1))
    miss = np.min(np.linalg.norm(corners - xf, axis=-1), axis=0)
    with np.errstate(invalid='ignore'):
        near = miss <= diameter
    rows, cols = np.nonzero(near)
    flat = corners[:, rows, cols] - xf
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


def _to_split(surface: Surface, grid: np.ndarray, points: np.ndarray, xf: np.ndarray,
              size: float) -> np.ndarray:
    """
    Rays j whose cells to ray j + 1 must be split, those nearest x0 first.

    A cell is split if it is wider than ``size`` near xf (xf within the cell's diameter of a
    corner: a cell containing xf always is), or if rays j and j + 1 pass xf on opposite sides
    at their closest approaches at similar lengths (within BRACKET_LENGTH): then the wavefront
    between them sweeps over xf, possibly in a spike narrower than the cell. Returns at most
    SPLIT_RAYS indices, ordered by the arc length of the first such cell.
    """
    a, d = points[:-1], points[1:]
    b, c = np.roll(a, -1, axis=1), np.roll(d, -1, axis=1)
    diameter = np.maximum(np.linalg.norm(a - c, axis=-1), np.linalg.norm(b - d, axis=-1))
    distance = np.linalg.norm(points - xf, axis=-1)
    miss = np.min([distance[:-1], distance[1:], np.roll(distance[:-1], -1, axis=1),
                   np.roll(distance[1:], -1, axis=1)], axis=0)
    rays = points.shape[1]
    first = np.full(rays, np.inf)
    with np.errstate(invalid='ignore'):
        wide = (miss <= diameter) & (diameter > size)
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
        for j in range(rays):
            for length, sign in by_ray[j]:
                if any(abs(length - other) <= BRACKET_LENGTH * max(length, other) and
                       sign * other_sign <= 0.0 for other, other_sign in by_ray[(j + 1) % rays]):
                    first[j] = min(first[j], length)
    order = np.argsort(first, kind='stable')
    return order[np.isfinite(first[order])][:SPLIT_RAYS]


def _tangent_basis(surface: Surface, x: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    n = surface.normal(x)
    t1 = np.cross(n, np.eye(3)[int(np.argmin(np.abs(n)))])
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(n, t1)


def _candidates(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                e2: np.ndarray, max_length: float) -> List[_Candidate]:
    """
    First guesses from an adaptive fan of geodesics of length ``max_length`` from x0.

    FAN_RAYS rays on one arc-length grid form cells (the image of (theta, s) under the
    exponential map). Cells near xf wider than CELL_SIZE / |N|max, or whose rays pass xf on
    opposite sides (see :func:`_to_split`), are split by a ray through the middle of their
    angle, level after level (at most FAN_LEVELS levels and MAX_RAYS rays), so that the cells
    around xf are small where the geodesics spread. Every cell that contains xf gives
    (theta, s) interpolated at xf. Sorted by length.
    """
    theta = np.linspace(0.0, 2.0 * math.pi, FAN_RAYS, endpoint=False)
    grid, points, curvature = _march(surface, x0, e1, e2, theta, max_length)
    size = CELL_SIZE / max(float(np.nanmax(curvature)), 1.0 / max_length)
    t1, t2 = _tangent_basis(surface, xf)
    for _ in range(FAN_LEVELS):
        wide = np.sort(_to_split(surface, grid, points, xf, size))
        if len(wide) == 0 or len(theta) + len(wide) > MAX_RAYS:
            break
        following = np.roll(theta, -1)
        following = np.where(following <= theta, following + 2.0 * math.pi, following)
        middle = 0.5 * (theta[wide] + following[wide])
        _, new_points, new_curvature = _march(surface, x0, e1, e2, middle, max_length, grid)
        theta = np.concatenate((theta, np.mod(middle, 2.0 * math.pi)))
        order = np.argsort(theta)
        theta = theta[order]
        points = np.concatenate((points, new_points), axis=1)[:, order]
        curvature = np.concatenate((curvature, new_curvature), axis=1)[:, order]
    rows, cols, _, weights = _containing(points, xf, t1, t2, CELL_MARGIN)
    following = np.roll(theta, -1)
    following = np.where(following <= theta, following + 2.0 * math.pi, following)
    angles = weights @ np.array([1.0, 0.0, 0.0, 1.0]) * theta[cols] + \
        weights @ np.array([0.0, 1.0, 1.0, 0.0]) * following[cols]
    lengths = weights @ np.array([1.0, 1.0, 0.0, 0.0]) * grid[rows] + \
        weights @ np.array([0.0, 0.0, 1.0, 1.0]) * grid[rows + 1]
    candidates: List[_Candidate] = []
    for i, j, angle, length in zip(rows, cols, angles, lengths):
        if not any(abs(angle - c.theta) < DUPLICATE_ANGLE and
                   abs(length - c.length) < DUPLICATE_ANGLE * length for c in candidates):
            kappa = np.nanmax(curvature[i + 1, [j, (j + 1) % len(theta)]])
            candidates.append(_Candidate(float(angle), float(length), float(kappa)))
    return sorted(candidates, key=lambda c: c.length)


def _residual(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
              e2: np.ndarray, theta: float, length: float, steps: int) -> np.ndarray:
    y, _, _ = _shoot(surface, x0, _directions(e1, e2, np.array([theta])), length, steps)
    return y[0, :3] - xf


def _gauss_newton(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                  e2: np.ndarray, theta: float, length: float, curvature: float,
                  step_angle: float, tolerance: float) -> Optional[Tuple[float, float, int]]:
    """
    Gauss-Newton on (theta, length) until |x(length) - xf| <= tolerance, or None.

    Steps turn the tangent plane by at most ``step_angle``; the grid is refined (and the
    iteration repeated) while the curvature met along the converged geodesic asks for more.
    Returns (theta, length, steps).
    """
    for _ in range(3):
        steps = _steps_for(length, curvature, step_angle)
        accepted = None
        fraction = 1.0
        for _ in range(NEWTON_MAX_ITERATIONS):
            angles = np.array([theta, theta + ANGLE_INCREMENT, theta - ANGLE_INCREMENT])
            y, kappa, _ = _shoot(surface, x0, _directions(e1, e2, angles), length, steps)
            r = y[0, :3] - xf
            error = float(np.linalg.norm(r))
            if error <= tolerance:
                curvature = kappa
                break
            if accepted is not None and not error < accepted[2]:
                # Backtrack: halve the last Gauss-Newton step.
                fraction *= 0.5
                if fraction < 0.5 ** LINE_SEARCH_HALVINGS:
                    return None
                theta = accepted[0] + fraction * accepted[3][0]
                length = accepted[1] + fraction * accepted[3][1]
                continue
            jacobian = np.column_stack(((y[1, :3] - y[2, :3]) / (2.0 * ANGLE_INCREMENT),
                                        y[0, 3:]))
            delta = np.linalg.lstsq(jacobian, -r, rcond=None)[0]
            fraction = 1.0
            while length + fraction * delta[1] <= 0.0:
                fraction *= 0.5
            accepted = (theta, length, error, delta)
            theta, length = theta + fraction * delta[0], length + fraction * delta[1]
        else:
            return None
        if _steps_for(length, curvature, step_angle) <= steps:
            return theta, length, steps
    return None


def _refine(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
            guess: _Candidate, best: float) -> Optional[Tuple[float, float, int]]:
    """
    Shoot from a first guess; (theta, length, steps) of a verified geodesic or None.

    Gauss-Newton runs on the fan's coarse grid to :data:`COARSE_TOLERANCE`, then on the fine
    grid to :data:`NEWTON_TOLERANCE`; the result is verified on a grid twice as fine. A
    geodesic already longer than ``best`` [m] on the coarse grid is not refined further and
    comes back with steps = 0.
    """
    scale = 1.0 + float(np.linalg.norm(xf))
    coarse = _gauss_newton(surface, x0, xf, e1, e2, guess.theta, guess.length,
                           guess.curvature, FAN_STEP_ANGLE, COARSE_TOLERANCE * scale)
    if coarse is None:
        return None
    theta, length, steps = coarse
    if length > best * (1.0 + COARSE_MARGIN):
        return theta, length, 0
    fine = _gauss_newton(surface, x0, xf, e1, e2, theta, length,
                         steps * FAN_STEP_ANGLE / length, SHOOT_STEP_ANGLE,
                         NEWTON_TOLERANCE * scale)
    if fine is None:
        return None
    theta, length, steps = fine
    check = _residual(surface, x0, xf, e1, e2, theta, length, 2 * steps)
    if float(np.linalg.norm(check)) > VERIFY_TOLERANCE * scale:
        return None
    return math.remainder(theta, 2.0 * math.pi), length, steps


def shortest_geodesic(surface: Surface, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                      samples: int = 65) -> Geodesic:
    """
    Shortest geodesic from x0 to xf on ``surface`` found numerically.

    Parameters
    ----------
    surface : Surface
        The surface M; needs phi, gradient and (batched) Hessians.
    x0, xf : ndarray, shape (3,)
        End points on M [m].
    heading : ndarray, shape (3,)
        Current heading at x0 (tangent); breaks ties between equally short geodesics and is the
        tangent of a zero-length geodesic.
    samples : int
        Number of points of the returned arc, >= 2.

    Returns
    -------
    Geodesic
        With ``method`` naming the solver.

    Raises
    ------
    PlanningError
        If no geodesic joining the points is found and verified.

    """
    x0 = np.asarray(x0, dtype=float)
    xf = np.asarray(xf, dtype=float)
    g0 = surface.gradient(x0)
    if not float(np.linalg.norm(g0)) > GRADIENT_TOLERANCE:
        raise PlanningError(f'the gradient of phi vanishes at {x0.tolist()} on the '
                            f'{surface.kind}: no tangent plane there')
    n0 = g0 / np.linalg.norm(g0)
    t = np.asarray(heading, dtype=float)
    t = t - float(t @ n0) * n0
    if not float(np.linalg.norm(t)) > 0.0:
        t = np.cross(n0, np.eye(3)[int(np.argmin(np.abs(n0)))])
    e1 = t / np.linalg.norm(t)
    e2 = np.cross(n0, e1)
    chord = float(np.linalg.norm(xf - x0))
    if chord <= COINCIDENT_TOLERANCE:
        return Geodesic(0.0, e1, e1.copy(), np.array([x0, xf]), np.array([e1, e1]),
                        _METHOD.format(rays=FAN_RAYS))
    found: List[Tuple[float, float, int]] = []
    converged: List[Tuple[float, float, int]] = []
    for factor in FAN_LENGTHS:
        best = math.inf
        for guess in _candidates(surface, x0, xf, e1, e2, factor * chord)[:MAX_CANDIDATES]:
            if guess.length > best * (1.0 + PRUNE_FRACTION):
                break
            result = _refine(surface, x0, xf, e1, e2, guess, best)
            if result is None:
                continue
            converged.append(result)
            if result[2] > 0:
                found.append(result)
                best = min(best, result[1])
        if found:
            break
    if not found:
        raise PlanningError(f'no geodesic found on the {surface.kind} from {x0.tolist()} to '
                            f'{xf.tolist()} (searched up to {FAN_LENGTHS[-1]:g} chords)')
    shortest = min(length for _, length, _ in found)
    tied = [f for f in found if f[1] <= shortest * (1.0 + TIE_TOLERANCE)]
    # Nearest the heading; between mirror images (equally near), the one turning left.
    theta, length, steps = min(tied, key=lambda f: (round(abs(f[0]), 9), -f[0]))
    distinct: List[Tuple[float, float, int]] = []
    for f in converged:
        if not any(abs(math.remainder(f[0] - g[0], 2.0 * math.pi)) < DUPLICATE_ANGLE
                   and abs(f[1] - g[1]) < DUPLICATE_ANGLE * f[1] for g in distinct):
            distinct.append(f)
    every = int(math.ceil(steps / (samples - 1)))
    _, _, states = _shoot(surface, x0, _directions(e1, e2, np.array([theta])), length,
                          every * (samples - 1), every)
    path = np.array([s[0] for s in states])
    points, tangents = path[:, :3], path[:, 3:]
    points[-1] = xf
    method = f'{_METHOD.format(rays=FAN_RAYS)}, shortest of {len(distinct)} geodesics found'
    return Geodesic(length, tangents[0].copy(), tangents[-1].copy(), points, tangents, method)
