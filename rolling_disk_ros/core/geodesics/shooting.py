"""
Multiple shooting for the two-point geodesic problem x(0) = x0, x(s) = xf, many shots at once.

A shot (theta, s) is cut into :data:`SEGMENTS` equal arcs of s / SEGMENTS: arc 0 leaves x0
along cos(theta) e1 + sin(theta) e2, arc m >= 1 leaves its junction state (x_m, v_m) (x_m on
M, v_m a unit tangent there). Gauss-Newton solves for theta, s and the junctions together so
that every arc ends at the next junction (6 components) and the last arc at xf (3 components).
The Jacobian's blocks for the arcs' starts come from central differences: every arc is also
integrated with its start moved in theta (arc 0) or in each of its junction's three
coordinates (a step along v_m, one along n x v_m, a turn of v_m in the tangent plane); the
length column is the arcs' end rates over SEGMENTS and the junction side the coordinates'
derivatives (no integration). All arcs of all shots with their perturbations are the rows of
one integration of ``steps`` equal steps per arc: an iteration costs ``steps`` sequential steps
where single shooting costs SEGMENTS * steps, and a step costs mostly numpy's overhead, a row
little (:mod:`rolling_disk_ros.core.geodesics.integration`).
"""

from __future__ import annotations

from dataclasses import dataclass
import math
from typing import List, Optional, Sequence, Tuple, TYPE_CHECKING

import numpy as np
from rolling_disk_ros.core.geodesics.integration import directions, integrate, project, rates, \
    shoot

if TYPE_CHECKING:  # a type only: surfaces.py imports the solver (on first use)
    from rolling_disk_ros.core.surfaces import Surface

#: Equal arcs of a shot (even, so that half the arcs' steps is a whole number of steps).
SEGMENTS = 16
#: Gauss-Newton iterations per shot and grid.
NEWTON_MAX_ITERATIONS = 25
#: Step halvings in the Gauss-Newton line search.
LINE_SEARCH_HALVINGS = 12
#: Central-difference increment of theta [rad] and of the junction coordinates [m, m, rad].
INCREMENT = 1e-6
#: Newton projections of a moved junction onto M (a Gauss-Newton step moves it by up to about
#: 1e-2 of the curvature radius: three quadratic steps reach rounding).
PROJECTIONS = 3

#: Start offsets of an arc's seven rows: itself, then +- INCREMENT in each coordinate.
_OFFSETS = np.concatenate((np.zeros((1, 3)), np.kron(np.eye(3), [[1.0], [-1.0]]))) * INCREMENT
_ROWS = len(_OFFSETS)


@dataclass
class Shot:
    """
    A geodesic being solved: angle [rad], length [m], |N| along it [1/m] and the junctions.

    ``junctions`` (shape (SEGMENTS - 1, 6)) are the states at the inner ends of the arcs;
    ``steps`` is the verification grid's step count once one was tried and ``end`` the end
    state (6,) of the last arc once converged.
    """

    theta: float
    length: float
    curvature: float
    junctions: np.ndarray
    steps: int = 0
    end: Optional[np.ndarray] = None


class _LineSearch:
    """
    One shot's damped Gauss-Newton bookkeeping: the last accepted point, its step, the fraction.

    A residual no smaller than the accepted point's halves the step from there (backtracking);
    a smaller one makes the shot the new accepted point, with a new full step (halved until the
    length stays positive).
    """

    def __init__(self) -> None:
        self.origin: Optional[Tuple[float, float, np.ndarray]] = None
        self.error = math.inf
        self.delta = np.zeros(0)
        self.fraction = 1.0

    def backtracks(self, error: float) -> bool:
        """Whether ``error`` fails to improve on the accepted point's (then :meth:`halve`)."""
        return self.origin is not None and not error < self.error

    def halve(self) -> bool:
        """Halve the step; False once LINE_SEARCH_HALVINGS halvings are used up."""
        self.fraction *= 0.5
        return self.fraction >= 0.5 ** LINE_SEARCH_HALVINGS

    def accept(self, shot: Shot, error: float, delta: np.ndarray) -> bool:
        """Accept ``shot`` with step ``delta`` (theta, s, ...); False: no fraction keeps s > 0."""
        self.fraction = 1.0
        for _ in range(LINE_SEARCH_HALVINGS):
            if shot.length + self.fraction * float(delta[1]) > 0.0:
                self.origin = (shot.theta, shot.length, shot.junctions)
                self.error, self.delta = error, delta
                return True
            self.fraction *= 0.5
        return False

    def apply(self, surface: Surface, shot: Shot) -> None:
        """Set ``shot`` to the accepted point plus the fraction of its step (junctions too)."""
        theta, length, junctions = self.origin
        step = self.fraction * self.delta
        shot.theta = theta + float(step[0])
        shot.length = length + float(step[1])
        if len(step) > 2:
            shot.junctions = _move(surface, junctions, step[2:].reshape(-1, 3))


def _move(surface: Surface, states: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """
    Move states (k, 6) by ``offsets`` (k, 3): along v [m], along n x v [m], v turned [rad].

    The moved point is projected onto M and the turned tangent onto its unit tangents.
    """
    x, v = states[:, :3], states[:, 3:]
    side = np.cross(surface.normal(x), v)
    a, b, c = offsets[:, :1], offsets[:, 1:2], offsets[:, 2:]
    y = np.concatenate((x + a * v + b * side, np.cos(c) * v + np.sin(c) * side), axis=1)
    for _ in range(PROJECTIONS):
        y = project(surface, y)
    return y


def _evaluate(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
              e2: np.ndarray, shots: Sequence[Shot], steps: int
              ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Integrate every arc of ``shots`` with its perturbations; the residuals and Jacobians.

    Returns the residuals (shape (k, 6 SEGMENTS - 3): the gaps at the junctions, then the
    miss at xf), the Jacobians (k, 6 SEGMENTS - 3, 3 SEGMENTS - 1) on (theta, s, junction
    coordinates) and the last arcs' end states (k, 6).
    """
    count, arcs = len(shots), SEGMENTS
    theta = np.array([s.theta for s in shots])
    length = np.array([s.length for s in shots])
    starts = np.empty((count, arcs, _ROWS, 6))
    angles = theta[:, None] + _OFFSETS[:, 0]
    starts[:, 0, :, :3] = x0
    starts[:, 0, :, 3:] = directions(e1, e2, angles.ravel()).reshape(count, _ROWS, 3)
    junctions = np.stack([s.junctions for s in shots]).reshape(-1, 6)
    starts[:, 1:] = _move(surface, np.repeat(junctions, _ROWS, axis=0),
                          np.tile(_OFFSETS, (len(junctions), 1))).reshape(count, arcs - 1,
                                                                          _ROWS, 6)
    ends = integrate(surface, starts.reshape(-1, 6), np.repeat(length / arcs, arcs * _ROWS),
                     steps)[-1].reshape(count, arcs, _ROWS, 6)
    base = ends[:, :, 0]
    residual = np.concatenate(((base[:, :-1] - starts[:, 1:, 0]).reshape(count, -1),
                               base[:, -1, :3] - xf), axis=1)
    # d(end of arc m) / d(start coordinate k) and d(junction m) / d(coordinate k): (.., 3, 6).
    sensitivity = (ends[:, :, 1::2] - ends[:, :, 2::2]) / (2.0 * INCREMENT)
    chart = (starts[:, 1:, 1::2] - starts[:, 1:, 2::2]) / (2.0 * INCREMENT)
    jacobian = np.zeros((count, 6 * arcs, 3 * arcs - 1))
    jacobian[:, :6, 0] = sensitivity[:, 0, 0]
    jacobian[:, :, 1] = (rates(surface, base.reshape(-1, 6)) / arcs).reshape(count, -1)
    for m in range(1, arcs):
        columns = slice(3 * m - 1, 3 * m + 2)
        jacobian[:, 6 * m:6 * m + 6, columns] = sensitivity[:, m].transpose(0, 2, 1)
        jacobian[:, 6 * m - 6:6 * m, columns] = -chart[:, m - 1].transpose(0, 2, 1)
    return residual, jacobian[:, :6 * arcs - 3], base[:, -1]


def solve(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
          shots: Sequence[Shot], steps: int, tolerance: float,
          iterations: int = NEWTON_MAX_ITERATIONS) -> List[bool]:
    """
    Gauss-Newton on every shot at once until its residual norm is at most ``tolerance``.

    Every arc is integrated in ``steps`` equal steps. Updates ``shots`` in place (and sets
    ``end`` of the converged ones); returns which converged. Each shot has at most
    ``iterations`` iterations and LINE_SEARCH_HALVINGS halvings of a step; a shot that meets
    non-finite numbers fails.
    """
    count = len(shots)
    done = [False] * count
    failed = [False] * count
    searches = [_LineSearch() for _ in range(count)]
    for _ in range(iterations):
        active = [i for i in range(count) if not (done[i] or failed[i])]
        if not active:
            break
        residuals, jacobians, ends = _evaluate(surface, x0, xf, e1, e2,
                                               [shots[i] for i in active], steps)
        for row, i in enumerate(active):
            shot, search = shots[i], searches[i]
            error = float(np.linalg.norm(residuals[row]))
            if not math.isfinite(error):
                failed[i] = True
            elif error <= tolerance:
                done[i] = True
                shot.end = ends[row].copy()
            elif search.backtracks(error):
                failed[i] = not search.halve()
            elif not np.all(np.isfinite(jacobians[row])):
                failed[i] = True
            else:
                delta = np.linalg.lstsq(jacobians[row], -residuals[row], rcond=None)[0]
                failed[i] = not search.accept(shot, error, delta)
            if not (done[i] or failed[i]):
                search.apply(surface, shot)
    return done


def solve_single(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                 e2: np.ndarray, shots: Sequence[Shot], steps: int,
                 tolerance: float) -> List[bool]:
    """
    Single shooting: Gauss-Newton on (theta, length) of every shot until |x(s) - xf| <= tolerance.

    For first guesses too poor for multiple shooting (its junctions would be far off): each
    shot is integrated from x0 in ``steps`` equal steps with theta +- INCREMENT beside it for
    the Jacobian's theta column (central differences), its s column the end tangent. Updates
    ``shots`` in place (their junctions become the states at the arcs' ends once converged,
    with ``steps`` a multiple of SEGMENTS); returns which converged. At most
    NEWTON_MAX_ITERATIONS iterations and LINE_SEARCH_HALVINGS halvings of a step each.
    """
    count = len(shots)
    done = [False] * count
    failed = [False] * count
    searches = [_LineSearch() for _ in range(count)]
    for _ in range(NEWTON_MAX_ITERATIONS):
        active = [i for i in range(count) if not (done[i] or failed[i])]
        if not active:
            break
        theta = np.array([shots[i].theta for i in active])
        length = np.array([shots[i].length for i in active])
        angles = np.concatenate((theta, theta + INCREMENT, theta - INCREMENT))
        states = shoot(surface, x0, directions(e1, e2, angles), np.tile(length, 3), steps)
        ends = states[-1]
        m = len(active)
        for row, i in enumerate(active):
            shot, search = shots[i], searches[i]
            r = ends[row, :3] - xf
            error = float(np.linalg.norm(r))
            if not math.isfinite(error):
                failed[i] = True
            elif error <= tolerance:
                done[i] = True
                shot.junctions = states[steps // SEGMENTS:-1:steps // SEGMENTS, row].copy()
            elif search.backtracks(error):
                failed[i] = not search.halve()
            else:
                sensitivity = (ends[m + row, :3] - ends[2 * m + row, :3]) / (2.0 * INCREMENT)
                jacobian = np.column_stack((sensitivity, ends[row, 3:]))
                if np.all(np.isfinite(jacobian)):
                    delta = np.linalg.lstsq(jacobian, -r, rcond=None)[0]
                    failed[i] = not search.accept(shot, error, delta)
                else:
                    failed[i] = True
            if not (done[i] or failed[i]):
                search.apply(surface, shot)
    return done
