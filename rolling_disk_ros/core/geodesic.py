"""
Numerical shortest geodesics between two points of any implicit surface.

At unit speed a geodesic of M = {phi = 0} solves the implicit-surface geodesic equation
(reference notes, section 2.1; Simbody's GeodesicOnImplicitSurface)

    x' = v,    v' = -(v^T H(x) v / |grad phi(x)|^2) grad phi(x),

which is also what the disk's (4)-(5) reduce to when it rolls with w_s = 0. It is integrated
with the 8th-order Dormand-Prince tableau, each step followed by the projection of x onto M
(a Newton step along grad phi) and of v onto the unit tangent vectors, with steps that turn the
tangent plane by a bounded angle (|N| h). Every integration is vectorised over all the
geodesics it carries (numpy arrays of shape (k, 6)), so many rays cost little more than one.

The two-point problem x(0) = x0, x(s) = xf is solved in three stages:

1. a global first guess: a fan of geodesics leaving x0 in evenly spaced directions is
   integrated on one arc-length grid with long steps (:data:`FAN_STEP_ANGLE`). Its cells,
   between two neighbouring rays and two grid lengths, are the image of (theta, s) under the
   exponential map. The fan stops a little beyond the first cell that contains xf (geodesics
   much longer than the shortest are never wanted). Cells near xf are split by new rays where
   the rays spread (wider than a fraction of the curvature radius) or where two neighbouring
   rays pass xf on opposite sides (a narrow spike of the wavefront between them), nearest x0
   first; then every cell containing xf gives a candidate (theta, s), interpolated at xf. The
   fan is lengthened (2, 4, 8, 16 chords) until a candidate converges.
2. shooting, all candidates at once: Gauss-Newton on (direction angle theta, length s) with
   the end-point residual x(s) - xf, the theta column of the Jacobian by central differences
   and the s column the end tangent, on fixed uniform step grids (so the discrete map is
   smooth): first the fan's coarse grid, then, for the candidates as short as the shortest,
   a fine grid (:data:`SHOOT_STEP_ANGLE`) sized from the curvature met along the path.
3. verification: each geodesic is integrated again with twice the fine steps; its end must
   lie within :data:`VERIFY_TOLERANCE` of xf, otherwise the grid is refined and the geodesic
   shot again, or it is discarded. A verified geodesic then takes one last Gauss-Newton step
   from the verification run's residual (no new integration; see :func:`_correct`), which
   puts its length and tangents at the finer grid's accuracy.

The shortest verified geodesic is returned (ties, within :data:`TIE_TOLERANCE`, go to the start
tangent nearest the current heading), its points sampled from its verification run (cubic Hermite
between steps); if there is none, :class:`PlanningError` is raised; a wrong path is never returned.
Every loop is bounded (:data:`MAX_FAN_STEPS`, :data:`FAN_LEVELS`, :data:`NEWTON_MAX_ITERATIONS`,
:data:`FINE_ATTEMPTS`), and numerical failures inside (overflow, a degenerate point) end in a
:class:`PlanningError` with a one-line reason.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple, TYPE_CHECKING

import numpy as np
from rolling_disk_ros.core.arc import Geodesic
from rolling_disk_ros.core.errors import PlanningError
from scipy.integrate import DOP853

if TYPE_CHECKING:  # a type only: surfaces.py imports this module (on first use)
    from rolling_disk_ros.core.surfaces import Surface

#: Number of rays of the first-guess fan.
FAN_RAYS = 72
#: Fan lengths tried, in chords |xf - x0|.
FAN_LENGTHS = (2.0, 4.0, 8.0, 16.0)
#: Largest turn of the tangent plane |N| h in one step of the fan and of the coarse shooting
#: grid [rad] (DOP853 is then accurate to about 1e-7 of the length: a first guess).
FAN_STEP_ANGLE = 1.0
#: Largest turn |N| h in one step of the fine shooting grid [rad] (accurate to about 1e-12).
SHOOT_STEP_ANGLE = 0.3
#: Most steps of a fan ray; rays needing shorter steps end there.
MAX_FAN_STEPS = 4000
#: Most steps of a shot; geodesics needing more (too curved for their length) are dropped.
MAX_SHOT_STEPS = 8000
#: Fewest steps of a shot (flat surfaces have N = 0).
MIN_STEPS = 16
#: Candidates (shortest first) longer than the shortest geodesic found by more than this
#: fraction are not refined; the fan stops at twice this fraction beyond its first candidate.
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
#: Candidates refined at most, shortest first.
MAX_CANDIDATES = 16
#: Gauss-Newton iterations per candidate and grid.
NEWTON_MAX_ITERATIONS = 25
#: Step halvings in the Gauss-Newton line search.
LINE_SEARCH_HALVINGS = 12
#: Gauss-Newton on the coarse grid stops when |x(s) - xf| is below this times (1 + |xf|) [m].
COARSE_TOLERANCE = 1e-7
#: Geodesics longer on the coarse grid than this fraction above the best are dropped.
COARSE_MARGIN = 1e-6
#: Gauss-Newton on the fine grid stops when |x(s) - xf| is below this times (1 + |xf|) [m] ...
NEWTON_TOLERANCE = 1e-12
#: ... or, from a residual below this times (1 + |xf|) [m], takes its last step unconfirmed:
#: quadratic convergence puts it far below NEWTON_TOLERANCE, and the verification checks it.
TRUST_TOLERANCE = 1e-5
#: A verified geodesic ends within this times (1 + |xf|) of xf with twice the steps [m].
VERIFY_TOLERANCE = 1e-10
#: Fine grids tried per candidate (each twice as fine) before it is discarded.
FINE_ATTEMPTS = 3
#: Central-difference increment of the direction angle [rad].
ANGLE_INCREMENT = 1e-6
#: Geodesics whose lengths differ by less than this fraction are tied.
TIE_TOLERANCE = 1e-9
#: Points closer than this [m] are the same point (zero-length geodesic).
COINCIDENT_TOLERANCE = 1e-12
#: Gradients smaller than this are degenerate (the unit normal is undefined).
GRADIENT_TOLERANCE = 1e-12

_STAGES = DOP853.n_stages
_A = DOP853.A[:_STAGES, :_STAGES]
_B = DOP853.B
_METHOD = 'shooting (DOP853 with projection, Gauss-Newton from a fan of {rays} rays)'
#: What numerical failures inside the solver look like; they become PlanningError.
_NUMERICAL_FAILURES = (ArithmeticError, np.linalg.LinAlgError, TypeError, ValueError)


@dataclass(frozen=True)
class _Candidate:
    """A first guess: direction angle [rad], length [m] and the largest |N| seen [1/m]."""

    theta: float
    length: float
    curvature: float


@dataclass
class _Shot:
    """
    A geodesic being refined: angle [rad], length [m], |N| along it [1/m], fine steps.

    ``sensitivity`` holds the last Gauss-Newton derivatives of the end point and end tangent
    with respect to theta (shape (2, 3)); ``end_tangent`` is set once verified.
    """

    theta: float
    length: float
    curvature: float
    steps: int = 0
    sensitivity: Optional[np.ndarray] = None
    end_tangent: Optional[np.ndarray] = None


def _rates(surface: Surface, y: np.ndarray) -> np.ndarray:
    """
    Right-hand side (x', v') of the geodesic equation for y of shape (k, 6).

    A degenerate point (|grad phi| below GRADIENT_TOLERANCE) gives NaN in its row. Like every
    integration function here it runs under ``np.errstate(all='ignore')`` (set by
    :func:`shortest_geodesic`): non-finite numbers are detected, not trapped.
    """
    x, v = y[:, :3], y[:, 3:]
    g = surface.gradient(x)
    gg = np.einsum('ki,ki->k', g, g)
    gg[~(gg >= GRADIENT_TOLERANCE ** 2)] = np.nan
    return np.concatenate((v, (-surface.hessian_quadratic(x, v) / gg)[:, None] * g), axis=1)


def _curvature(surface: Surface, x: np.ndarray) -> np.ndarray:
    """Return |N(x)|_F at points of shape (k, 3), shape (k,) [1/m] (NaN where degenerate)."""
    g = surface.gradient(x)
    h = surface.hessians(x)
    gg = np.einsum('ki,ki->k', g, g)
    gg[~(gg >= GRADIENT_TOLERANCE ** 2)] = np.nan
    n = g / np.sqrt(gg)[:, None]
    tangential = h - n[:, :, None] * np.einsum('ki,kij->kj', n, h)[:, None, :]
    return np.sqrt(np.einsum('kij,kij->k', tangential, tangential) / gg)


def _project(surface: Surface, y: np.ndarray) -> np.ndarray:
    """
    Project positions onto M (one Newton step) and velocities onto unit tangents, y (k, 6).

    A step leaves x within about 1e-7 of M at worst, so one Newton step (quadratic) is enough.
    Non-finite results stay NaN in their rows.
    """
    x, v = y[:, :3], y[:, 3:]
    g = surface.gradient(x)
    x = x - (surface.phi(x) / np.einsum('ki,ki->k', g, g))[:, None] * g
    g = surface.gradient(x)
    v = v - (np.einsum('ki,ki->k', v, g) / np.einsum('ki,ki->k', g, g))[:, None] * g
    v = v / np.sqrt(np.einsum('ki,ki->k', v, v))[:, None]
    return np.concatenate((x, v), axis=1)


def _step(surface: Surface, y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """One projected DOP853 step of lengths h (shape (k, 1)) from y (shape (k, 6))."""
    k = np.empty((_STAGES, y.size))
    k[0] = _rates(surface, y).ravel()
    for i in range(1, _STAGES):
        k[i] = _rates(surface, y + h * (_A[i, :i] @ k[:i]).reshape(y.shape)).ravel()
    return _project(surface, y + h * (_B @ k).reshape(y.shape))


def _directions(e1: np.ndarray, e2: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Return the unit tangents cos(theta) e1 + sin(theta) e2, shape (k, 3)."""
    return np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2


def _shoot(surface: Surface, x0: np.ndarray, directions: np.ndarray, lengths: np.ndarray,
           steps: int) -> np.ndarray:
    """
    Integrate geodesics from x0, ray i over ``lengths[i]`` [m], all in ``steps`` equal steps.

    Returns the states after every step, shape (steps + 1, k, 6), starting with the initial
    ones; rays that met a degenerate point are NaN from there on.
    """
    y = np.concatenate((np.tile(x0, (len(directions), 1)), directions), axis=1)
    h = (np.asarray(lengths, dtype=float) / steps)[:, None]
    states = np.empty((steps + 1,) + y.shape)
    states[0] = y
    for i in range(steps):
        y = _step(surface, y, h)
        states[i + 1] = y
    return states


def _steps_for(length: float, curvature: float, step_angle: float) -> int:
    """Return the steps turning the tangent plane by at most ``step_angle`` over ``length``."""
    return max(MIN_STEPS, int(math.ceil(length * curvature / step_angle)))


def _samples(surface: Surface, states: np.ndarray, length: float, samples: int) -> np.ndarray:
    """
    Resample a geodesic of ``length`` [m] given at equal steps (``states``, (m + 1, 6)).

    Cubic Hermite interpolation of x with its derivative v between steps at ``samples`` equal
    steps, each point then projected onto M and its tangent onto the unit tangent vectors
    there; the ends are the states themselves. Returns shape (samples, 6).
    """
    steps = len(states) - 1
    h = length / steps
    at = np.linspace(0.0, steps, samples)
    i = np.minimum(at.astype(int), steps - 1)
    t = (at - i)[:, None]
    x0, v0, x1, v1 = states[i, :3], states[i, 3:], states[i + 1, :3], states[i + 1, 3:]
    x = ((2 * t ** 3 - 3 * t ** 2 + 1) * x0 + (t ** 3 - 2 * t ** 2 + t) * h * v0
         + (3 * t ** 2 - 2 * t ** 3) * x1 + (t ** 3 - t ** 2) * h * v1)
    v = ((6 * t ** 2 - 6 * t) * (x0 - x1) / h + (3 * t ** 2 - 4 * t + 1) * v0
         + (3 * t ** 2 - 2 * t) * v1)
    out = _project(surface, _project(surface, np.concatenate((x, v), axis=1)))
    out[0], out[-1] = states[0], states[-1]
    return out


def _march(surface: Surface, x0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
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
    grid (shape (m + 1,), from 0), the points (m + 1, k, 3) and the largest |N| so far
    (m + 1, k).
    """
    rays = len(theta)
    y = np.concatenate((np.tile(x0, (rays, 1)), _directions(e1, e2, theta)), axis=1)
    lengths = [0.0]
    points = [y[:, :3]]
    curvature = [np.zeros(rays)]
    floor = max_length / MAX_FAN_STEPS
    end = max_length
    while len(lengths) <= MAX_FAN_STEPS and ((lengths[-1] < end) if grid is None
                                             else (len(lengths) < len(grid))):
        if grid is None:
            kappa = _curvature(surface, y[:, :3])
            reach = FAN_STEP_ANGLE / kappa
            y[~(reach >= floor)] = np.nan
            if not np.any(reach >= floor):
                break
            h = min(max_length / MIN_STEPS, float(np.min(reach[reach >= floor])),
                    end - lengths[-1])
            curvature.append(np.fmax(curvature[-1], kappa))
        else:
            h = float(grid[len(lengths)] - grid[len(lengths) - 1])
        y = _step(surface, y, np.full((rays, 1), h))
        lengths.append(lengths[-1] + h)
        points.append(y[:, :3])
        if target is not None and end == max_length and len(_containing(
                np.array(points[-2:]), *target, CELL_MARGIN)[0]):
            end = min(max_length, lengths[-1] * (1.0 + 2.0 * PRUNE_FRACTION))
    rows = len(grid) if grid is not None else len(lengths)
    points_out = np.full((rows, rays, 3), np.nan)
    points_out[:len(points)] = points
    curvature_out = np.full((rows, rays), np.nan)
    if grid is None:
        curvature_out[:len(curvature)] = curvature[:len(points)]
    else:
        # Rays between the first march's: |N| at all their points at once, then the running
        # maximum along each ray (as the first march records it).
        kappa = _curvature(surface, points_out[:-1].reshape(-1, 3)).reshape(rows - 1, rays)
        curvature_out[0] = 0.0
        curvature_out[1:] = np.fmax.accumulate(kappa, axis=0)
    return (np.array(lengths) if grid is None else grid), points_out, curvature_out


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


def _candidates(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                e2: np.ndarray, max_length: float) -> List[_Candidate]:
    """
    First guesses from an adaptive fan of geodesics of length ``max_length`` from x0.

    FAN_RAYS rays on one arc-length grid form cells (the image of (theta, s) under the exponential
    map); the grid ends shortly after the first cell containing xf (see :func:`_march`). Cells near
    xf wider than CELL_SIZE / |N|, or whose rays pass xf on opposite sides (see :func:`_to_split`),
    are split by SPLIT_PARTS - 1 rays evenly spaced in their angle, level after level (at most
    FAN_LEVELS levels and MAX_RAYS rays), so that the cells around xf are small where the geodesics
    spread. Every cell that contains xf gives (theta, s) interpolated at xf. Sorted by length.
    """
    t1, t2 = _tangent_basis(surface, xf)
    theta = np.linspace(0.0, 2.0 * math.pi, FAN_RAYS, endpoint=False)
    grid, points, curvature = _march(surface, x0, e1, e2, theta, max_length,
                                     target=(xf, t1, t2))
    if len(grid) < 2 or not np.any(np.isfinite(curvature)):
        return []
    for _ in range(FAN_LEVELS):
        contained = _containing(points, xf, t1, t2, CELL_MARGIN)[:2]
        following = np.roll(theta, -1)
        following = np.where(following <= theta, following + 2.0 * math.pi, following)
        wide = np.sort(_to_split(surface, grid, points, curvature, xf, contained,
                                 following - theta))
        if len(wide) == 0 or len(theta) + (SPLIT_PARTS - 1) * len(wide) > MAX_RAYS:
            break
        parts = np.arange(1, SPLIT_PARTS) / SPLIT_PARTS
        middle = (theta[wide, None] + parts * (following[wide] - theta[wide])[:, None]).ravel()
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


def _gauss_newton(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                  e2: np.ndarray, shots: Sequence[_Shot], steps: int, tolerance: float,
                  trust: float = 0.0) -> List[bool]:
    """
    Gauss-Newton on (theta, length) of every shot at once until |x(length) - xf| <= tolerance.

    All shots are integrated together in ``steps`` equal steps each. A shot whose residual is
    below ``trust`` takes its Gauss-Newton step and stops there (unconfirmed; the caller
    verifies it). Updates ``shots`` in place; returns which converged. Each shot has at most
    NEWTON_MAX_ITERATIONS iterations and LINE_SEARCH_HALVINGS halvings of a step.
    """
    count = len(shots)
    done = [False] * count
    failed = [False] * count
    accepted: List[Optional[Tuple[float, float, float, np.ndarray]]] = [None] * count
    fraction = [1.0] * count
    for _ in range(NEWTON_MAX_ITERATIONS):
        active = [i for i in range(count) if not (done[i] or failed[i])]
        if not active:
            break
        theta = np.array([shots[i].theta for i in active])
        length = np.array([shots[i].length for i in active])
        angles = np.concatenate((theta, theta + ANGLE_INCREMENT, theta - ANGLE_INCREMENT))
        ends = _shoot(surface, x0, _directions(e1, e2, angles), np.tile(length, 3), steps)[-1]
        m = len(active)
        for row, i in enumerate(active):
            shot = shots[i]
            r = ends[row, :3] - xf
            error = float(np.linalg.norm(r))
            if not math.isfinite(error):
                failed[i] = True
                continue
            if error <= tolerance:
                done[i] = True
                continue
            previous = accepted[i]
            if previous is not None and not error < previous[2]:
                # Backtrack: halve the last Gauss-Newton step.
                fraction[i] *= 0.5
                if fraction[i] < 0.5 ** LINE_SEARCH_HALVINGS:
                    failed[i] = True
                    continue
                shot.theta = previous[0] + fraction[i] * float(previous[3][0])
                shot.length = previous[1] + fraction[i] * float(previous[3][1])
                continue
            shot.sensitivity = (ends[m + row] - ends[2 * m + row]).reshape(2, 3) / (
                2.0 * ANGLE_INCREMENT)
            jacobian = np.column_stack((shot.sensitivity[0], ends[row, 3:]))
            if not np.all(np.isfinite(jacobian)):
                failed[i] = True
                continue
            delta = np.linalg.lstsq(jacobian, -r, rcond=None)[0]
            fraction[i] = 1.0
            for _ in range(LINE_SEARCH_HALVINGS):
                if shot.length + fraction[i] * float(delta[1]) > 0.0:
                    break
                fraction[i] *= 0.5
            else:
                failed[i] = True
                continue
            accepted[i] = (shot.theta, shot.length, error, delta)
            shot.theta += fraction[i] * float(delta[0])
            shot.length += fraction[i] * float(delta[1])
            if error <= trust:
                done[i] = True
    return done


def _correct(surface: Surface, shot: _Shot, end: np.ndarray, xf: np.ndarray) -> None:
    """
    Take one last Gauss-Newton step from the verification run's end state ``end`` (6,).

    The verification grid is twice as fine, so its residual (at most VERIFY_TOLERANCE) is
    mostly the fine grid's own error: correcting theta and the length by it (with the last
    Jacobian, the end tangent as its length column) and the end tangent to first order (its
    theta derivative and the geodesic's acceleration) gives the geodesic to about the
    verification grid's accuracy, 1e-13 of the length instead of 1e-11.
    """
    if shot.sensitivity is None:
        # Converged at its first fine shot (no Jacobian needed): nothing to correct.
        shot.end_tangent = end[3:].copy()
        return
    jacobian = np.column_stack((shot.sensitivity[0], end[3:]))
    delta = np.linalg.lstsq(jacobian, xf - end[:3], rcond=None)[0]
    bend = _rates(surface, end[None])[0, 3:]
    tangent = end[3:] + delta[0] * shot.sensitivity[1] + delta[1] * bend
    g = surface.gradient(xf)
    tangent = tangent - float(tangent @ g) / float(g @ g) * g
    if np.all(np.isfinite(delta)) and np.all(np.isfinite(tangent)):
        shot.theta += float(delta[0])
        shot.length += float(delta[1])
        shot.end_tangent = tangent / np.linalg.norm(tangent)
    else:
        shot.end_tangent = end[3:].copy()


def _path_curvature(surface: Surface, states: np.ndarray) -> np.ndarray:
    """Largest |N| along each ray of ``states`` (m + 1, k, 6), shape (k,) [1/m]."""
    points = states[:, :, :3]
    kappa = _curvature(surface, points.reshape(-1, 3)).reshape(points.shape[:2])
    with np.errstate(invalid='ignore'):
        return np.where(np.all(np.isfinite(kappa), axis=0), np.max(kappa, axis=0), np.nan)


def _refine(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
            guesses: Sequence[_Candidate], best: float
            ) -> Tuple[List[Tuple[float, float]], List[Tuple[_Shot, np.ndarray]]]:
    """
    Shoot from first guesses, all at once: the coarse-converged and the verified geodesics.

    Gauss-Newton runs on the fan's coarse grid to :data:`COARSE_TOLERANCE`; the geodesics not
    longer than the shortest of them (and than ``best`` [m]) by more than COARSE_MARGIN go on to a
    fine grid (sized from the curvature the fan met) to :data:`NEWTON_TOLERANCE`, and are verified
    on a grid twice as fine, at most FINE_ATTEMPTS times with a finer grid each (also when the
    verification meets more curvature). Returns the (theta, length) of every coarse-converged
    geodesic and the verified shots with their verification states (2 steps + 1, 6).
    """
    scale = 1.0 + float(np.linalg.norm(xf))
    shots = [_Shot(g.theta, g.length, g.curvature) for g in guesses
             if g.length * g.curvature / FAN_STEP_ANGLE < MAX_SHOT_STEPS]
    if not shots:
        return [], []
    steps = max(_steps_for(s.length, s.curvature, FAN_STEP_ANGLE) for s in shots)
    done = _gauss_newton(surface, x0, xf, e1, e2, shots, steps, COARSE_TOLERANCE * scale)
    coarse = [s for s, ok in zip(shots, done) if ok and s.length > 0.0]
    if not coarse:
        return [], []
    converged = [(s.theta, s.length) for s in coarse]
    shortest = min(best, min(s.length for s in coarse))
    fine = [s for s in coarse if s.length <= shortest * (1.0 + COARSE_MARGIN)]
    verified: List[Tuple[_Shot, np.ndarray]] = []
    for attempt in range(FINE_ATTEMPTS):
        fine = [s for s in fine if math.isfinite(s.curvature)
                and s.length * s.curvature / SHOOT_STEP_ANGLE < MAX_SHOT_STEPS]
        if not fine:
            break
        for shot in fine:
            shot.steps = max(shot.steps * 2, _steps_for(shot.length, shot.curvature,
                                                        SHOOT_STEP_ANGLE))
        steps = max(s.steps for s in fine)
        done = _gauss_newton(surface, x0, xf, e1, e2, fine, steps, NEWTON_TOLERANCE * scale,
                             TRUST_TOLERANCE * scale if attempt == 0 else 0.0)
        fine = [s for s, ok in zip(fine, done) if ok]
        if not fine:
            break
        check = _shoot(surface, x0, _directions(e1, e2, np.array([s.theta for s in fine])),
                       np.array([s.length for s in fine]), 2 * steps)
        errors = np.linalg.norm(check[-1, :, :3] - xf, axis=1)
        kappa = _path_curvature(surface, check)
        retry = []
        for i, shot in enumerate(fine):
            shot.steps = steps
            if not (errors[i] <= VERIFY_TOLERANCE * scale and math.isfinite(kappa[i])):
                retry.append(shot)
            elif _steps_for(shot.length, float(kappa[i]), SHOOT_STEP_ANGLE) > steps:
                shot.curvature = float(kappa[i])
                retry.append(shot)
            else:
                _correct(surface, shot, check[-1, i], xf)
                verified.append((shot, check[:, i]))
        fine = retry
    return converged, verified


def _solve(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
           chord: float, samples: int) -> Geodesic:
    """Fan, shoot and verify (see the module docstring); PlanningError if nothing verifies."""
    verified: List[Tuple[_Shot, np.ndarray]] = []
    converged: List[Tuple[float, float]] = []
    for factor in FAN_LENGTHS:
        pending = _candidates(surface, x0, xf, e1, e2, factor * chord)[:MAX_CANDIDATES]
        best = math.inf
        while pending:
            # The candidates as short as the shortest pending one (or the best found so far).
            bound = (1.0 + PRUNE_FRACTION) * (best if verified else pending[0].length)
            batch = [c for c in pending if c.length <= bound]
            if not batch:
                break
            pending = [c for c in pending if c.length > bound]
            found, good = _refine(surface, x0, xf, e1, e2, batch, best)
            converged += found
            verified += good
            best = min([best] + [s.length for s, _ in good])
        if verified:
            break
    if not verified:
        raise PlanningError(f'no geodesic found on the {surface.kind} from {x0.tolist()} to '
                            f'{xf.tolist()} (searched up to {FAN_LENGTHS[-1]:g} chords)')
    shortest = min(s.length for s, _ in verified)
    tied = [(s, states) for s, states in verified if s.length <= shortest * (1.0 + TIE_TOLERANCE)]
    # Nearest the heading; between mirror images (equally near), the one turning left.
    shot, states = min(tied, key=lambda f: (round(abs(math.remainder(f[0].theta, 2.0 * math.pi)),
                                                  9), -math.remainder(f[0].theta, 2.0 * math.pi)))
    distinct: List[Tuple[float, float]] = []
    for theta, length in converged:
        if not any(abs(math.remainder(theta - other, 2.0 * math.pi)) < DUPLICATE_ANGLE
                   and abs(length - other_length) < DUPLICATE_ANGLE * length
                   for other, other_length in distinct):
            distinct.append((theta, length))
    path = _samples(surface, states, shot.length, samples)
    points, tangents = path[:, :3].copy(), path[:, 3:].copy()
    points[-1] = xf
    tangents[0] = _directions(e1, e2, np.array([shot.theta]))[0]
    tangents[-1] = shot.end_tangent
    method = f'{_METHOD.format(rays=FAN_RAYS)}, shortest of {len(distinct)} geodesics found'
    return Geodesic(shot.length, tangents[0].copy(), tangents[-1].copy(), points, tangents,
                    method)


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
        If no geodesic joining the points is found and verified, or the surface's numbers
        fail (overflow, a degenerate point) on the way; the message is one line.

    """
    x0 = np.asarray(x0, dtype=float)
    xf = np.asarray(xf, dtype=float)
    try:
        with np.errstate(over='ignore', invalid='ignore', divide='ignore'):
            g0 = surface.gradient(x0)
            norm = float(np.linalg.norm(g0))
        if not GRADIENT_TOLERANCE < norm < math.inf:
            raise PlanningError(f'the gradient of phi vanishes at {x0.tolist()} on the '
                                f'{surface.kind}: no tangent plane there' if not norm > 0.0
                                or norm <= GRADIENT_TOLERANCE else
                                f'the gradient of phi at {x0.tolist()} on the {surface.kind} '
                                f'is not finite')
        n0 = g0 / norm
        t = np.asarray(heading, dtype=float)
        t = t - float(t @ n0) * n0
        if not float(np.linalg.norm(t)) > 0.0:
            t = np.cross(n0, np.eye(3)[int(np.argmin(np.abs(n0)))])
        e1 = t / np.linalg.norm(t)
        e2 = np.cross(n0, e1)
        chord = float(np.linalg.norm(xf - x0))
        if not math.isfinite(chord):
            raise PlanningError(f'no geodesic to the non-finite point {xf.tolist()}')
        if chord <= COINCIDENT_TOLERANCE:
            return Geodesic(0.0, e1, e1.copy(), np.array([x0, xf]), np.array([e1, e1]),
                            _METHOD.format(rays=FAN_RAYS))
        with np.errstate(all='ignore'):
            return _solve(surface, x0, xf, e1, e2, chord, samples)
    except PlanningError:
        raise
    except _NUMERICAL_FAILURES as error:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise PlanningError(f'the geodesic solver failed on the {surface.kind} from '
                            f'{x0.tolist()} to {xf.tolist()}: {reason}') from None
