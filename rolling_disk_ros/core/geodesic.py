"""Numerical shortest geodesics between two points of any implicit surface.

At unit speed a geodesic of M = {phi = 0} solves the implicit-surface geodesic equation
(reference notes, section 2.1; Simbody's GeodesicOnImplicitSurface)

    x' = v,    v' = -(v^T H(x) v / |grad phi(x)|^2) grad phi(x),

which is also what the disk's (4)-(5) reduce to when it rolls with w_s = 0. It is integrated
with the 8th-order Dormand-Prince tableau, each step followed by the projection of x onto M
(Newton along grad phi) and of v onto the unit tangent vectors, with steps that turn the
tangent plane by a bounded angle (|N| h).

The two-point problem x(0) = x0, x(s) = xf is solved in two stages:

1. a global first guess: a fan of geodesics leaving x0 in evenly spaced directions is
   integrated (all at once, vectorised); every closest approach of a ray to xf that lies
   within the spacing of the neighbouring rays is a candidate (direction, length). The fan is
   lengthened (2, 4, 8, 16 chords) until a candidate converges.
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
#: Fewest steps of a shot (flat surfaces have N = 0).
MIN_STEPS = 16
#: Candidates whose length minus miss distance exceeds the shortest geodesic found by more
#: than this fraction are not refined.
PRUNE_FRACTION = 0.05
#: Two closest approaches of neighbouring rays bracket a geodesic if their lengths differ by
#: less than this fraction.
BRACKET_LENGTH = 0.25
#: Rays marched inside a bracket per narrowing round, and the number of rounds.
BISECTION_RAYS = 8
BISECTION_ROUNDS = 3
#: Brackets followed at a time inside one initial bracket.
MAX_BRANCHES = 4
#: A narrowed bracket is a candidate if it misses xf by less than this fraction of its length.
BISECTION_MISS = 0.05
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
    """A first guess: direction angle [rad], length [m], largest |N| seen [1/m], miss [m]."""

    theta: float
    length: float
    curvature: float
    distance: float


def _acceleration(surface: Surface, y: np.ndarray,
                  curvature: bool = False) -> Tuple[np.ndarray, Optional[np.ndarray]]:
    """Right-hand side (x', v') of the geodesic equation for y of shape (k, 6).

    With ``curvature``, also |N|_F at the points, shape (k,) [1/m], else None.
    """
    x, v = y[:, :3], y[:, 3:]
    g = surface.gradient(x)
    h = surface.hessians(x)
    gg = np.einsum('ki,ki->k', g, g)
    if not gg.min() >= GRADIENT_TOLERANCE ** 2:
        raise _ShotFailed
    q = np.einsum('ki,kij,kj->k', v, h, v)
    rate = np.concatenate((v, -(q / gg)[:, None] * g), axis=1)
    if not curvature:
        return rate, None
    n = g / np.sqrt(gg)[:, None]
    tangential = h - n[:, :, None] * np.einsum('ki,kij->kj', n, h)[:, None, :]
    return rate, np.sqrt(np.einsum('kij,kij->k', tangential, tangential) / gg)


def _project(surface: Surface, y: np.ndarray) -> np.ndarray:
    """Project positions onto M and velocities onto unit tangents, y of shape (k, 6)."""
    x, v = y[:, :3], y[:, 3:]
    for _ in range(PROJECTION_ITERATIONS):
        g = surface.gradient(x)
        x = x - (surface.phi(x) / np.einsum('ki,ki->k', g, g))[:, None] * g
    n = surface.normal(x)
    v = v - np.einsum('ki,ki->k', v, n)[:, None] * n
    v = v / np.linalg.norm(v, axis=1, keepdims=True)
    y = np.concatenate((x, v), axis=1)
    if not np.all(np.isfinite(y)):
        raise _ShotFailed
    return y


def _step(surface: Surface, y: np.ndarray, h: np.ndarray,
          first: np.ndarray) -> np.ndarray:
    """One projected DOP853 step of lengths h (shape (k, 1)); ``first`` is the rhs at y."""
    k = np.empty((_STAGES, y.size))
    k[0] = first.ravel()
    for i in range(1, _STAGES):
        increment = (_A[i, :i] @ k[:i]).reshape(y.shape)
        k[i] = _acceleration(surface, y + h * increment)[0].ravel()
    return _project(surface, y + h * (_B @ k).reshape(y.shape))


def _directions(e1: np.ndarray, e2: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Return the unit tangents cos(theta) e1 + sin(theta) e2, shape (k, 3)."""
    return np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2


def _shoot(surface: Surface, x0: np.ndarray, directions: np.ndarray, length: float, steps: int,
           every: int = 0) -> Tuple[np.ndarray, float, List[np.ndarray]]:
    """Integrate geodesics from x0 over ``length`` [m] in ``steps`` equal steps.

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


@dataclass(frozen=True, eq=False)
class _Fan:
    """Geodesics marched from x0: per step (rows) and ray (columns).

    ``points`` and ``velocities`` have shape (steps, rays, 3); ``lengths`` (arc length after
    the step), ``steps`` (its length, 0 once a ray has ended) and ``curvature`` (largest |N|
    so far) have shape (steps, rays).
    """

    theta: np.ndarray
    points: np.ndarray
    velocities: np.ndarray
    lengths: np.ndarray
    steps: np.ndarray
    curvature: np.ndarray


def _march(surface: Surface, x0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
           theta: np.ndarray, max_length: np.ndarray) -> Optional[_Fan]:
    """March geodesics in directions ``theta`` to ``max_length`` (each) with coarse steps."""
    rays = len(theta)
    y = np.concatenate((np.tile(x0, (rays, 1)), _directions(e1, e2, theta)), axis=1)
    travelled = np.zeros(rays)
    curvature = np.zeros(rays)
    max_length = np.broadcast_to(max_length, (rays,))
    h_max = max_length / MIN_STEPS
    history = []
    while np.any(travelled < max_length):
        try:
            rate, kappa = _acceleration(surface, y, curvature=True)
            curvature = np.maximum(curvature, kappa)
            h = np.minimum(h_max, FAN_STEP_ANGLE / np.maximum(kappa, 1e-300))
            h = np.maximum(np.minimum(h, max_length - travelled), 0.0)
            y = _step(surface, y, h[:, None], rate)
        except _ShotFailed:
            break
        travelled = travelled + h
        history.append((y.copy(), travelled.copy(), h, curvature.copy()))
    if not history:
        return None
    states = np.array([state for state, _, _, _ in history])
    return _Fan(theta, states[:, :, :3], states[:, :, 3:],
                np.array([s for _, s, _, _ in history]), np.array([h for _, _, h, _ in history]),
                np.array([c for _, _, _, c in history]))


def _approaches(surface: Surface, fan: _Fan,
                xf: np.ndarray) -> List[List[Tuple[float, float, float, float]]]:
    """Closest approaches of each ray to xf: lists of (length, miss, signed side, |N|).

    The side is (xf - x) . (n x v): positive when xf lies to the left of the ray.
    """
    distance = np.linalg.norm(fan.points - xf, axis=2)
    rays = distance.shape[1]
    before = np.vstack((np.full((1, rays), np.inf), distance[:-1]))
    after = np.vstack((distance[1:], np.full((1, rays), np.inf)))
    rows, cols = np.nonzero((distance <= before) & (distance < after) & (fan.steps > 0.0))
    result: List[List[Tuple[float, float, float, float]]] = [[] for _ in range(rays)]
    if len(rows) == 0:
        return result
    points = fan.points[rows, cols]
    left = np.cross(surface.normal(points), fan.velocities[rows, cols])
    side = np.einsum('ki,ki->k', xf - points, left)
    for i, j, sign in zip(rows, cols, side):
        result[j].append((float(fan.lengths[i, j]), float(distance[i, j]), float(sign),
                          float(fan.curvature[i, j])))
    return result


def _brackets(theta: np.ndarray, approaches: List[List[Tuple[float, float, float, float]]],
              cyclic: bool) -> List[Tuple[float, float, Tuple[float, ...], Tuple[float, ...]]]:
    """Pairs of neighbouring rays passing xf on opposite sides at similar lengths."""
    pairs = []
    count = len(theta)
    for j in range(count if cyclic else count - 1):
        k = (j + 1) % count
        upper = theta[k] + (2.0 * math.pi if k < j else 0.0)
        for a in approaches[j]:
            matches = [b for b in approaches[k]
                       if abs(a[0] - b[0]) <= BRACKET_LENGTH * max(a[0], b[0]) and
                       a[2] * b[2] <= 0.0]
            if matches:
                b = min(matches, key=lambda m: abs(a[0] - m[0]))
                pairs.append((float(theta[j]), float(upper), a, b))
    return pairs


def _narrow(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
            brackets: List[Tuple[float, float, Tuple[float, ...], Tuple[float, ...]]]
            ) -> List[_Candidate]:
    """Narrow brackets by marching BISECTION_RAYS rays inside each, BISECTION_ROUNDS times.

    All brackets are marched as one batch, each only a little past its own closest approaches.
    Every sign change found is followed (the MAX_BRANCHES closest per initial bracket), since
    one bracket can hold several geodesics; ends that still miss xf by more than BISECTION_MISS
    times their length (a fold of the wavefront, not a geodesic to xf) are dropped.
    """
    width = BISECTION_RAYS + 2
    current = [(origin,) + bracket for origin, bracket in enumerate(brackets)]
    for _ in range(BISECTION_ROUNDS):
        if not current:
            return []
        theta = np.concatenate([np.linspace(low, high, width) for _, low, high, _, _ in current])
        reach = np.repeat([(1.0 + BRACKET_LENGTH) * max(a[0], b[0])
                           for _, _, _, a, b in current], width)
        fan = _march(surface, x0, e1, e2, theta, reach)
        if fan is None:
            return []
        approaches = _approaches(surface, fan, xf)
        narrower = []
        for q, (origin, _, _, a, b) in enumerate(current):
            target = 0.5 * (a[0] + b[0])
            nearest = [min(found, key=lambda m: abs(m[0] - target)) if found else None
                       for found in approaches[q * width:(q + 1) * width]]
            angles = theta[q * width:(q + 1) * width]
            narrower.extend(
                (origin, angles[j], angles[j + 1], nearest[j], nearest[j + 1])
                for j in range(width - 1)
                if nearest[j] is not None and nearest[j + 1] is not None
                and abs(nearest[j][0] - nearest[j + 1][0])
                <= BRACKET_LENGTH * max(nearest[j][0], nearest[j + 1][0])
                and nearest[j][2] * nearest[j + 1][2] <= 0.0)
        narrower.sort(key=lambda q: min(q[3][1], q[4][1]))
        current = [q for i, q in enumerate(narrower)
                   if sum(1 for p in narrower[:i] if p[0] == q[0]) < MAX_BRANCHES]
    candidates = []
    for _, low, high, a, b in current:
        angle, best = (low, a) if a[1] <= b[1] else (high, b)
        if best[1] <= BISECTION_MISS * best[0]:
            candidates.append(_Candidate(float(angle), best[0], best[3], best[1]))
    return candidates


def _candidates(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                e2: np.ndarray, max_length: float) -> List[_Candidate]:
    """First guesses from a fan of FAN_RAYS geodesics of length ``max_length`` from x0.

    Every pair of neighbouring rays that pass xf on opposite sides at similar lengths brackets
    a geodesic to xf; the bracket is narrowed by :func:`_bisect`. Sorted by length less miss.
    """
    theta = np.linspace(0.0, 2.0 * math.pi, FAN_RAYS, endpoint=False)
    fan = _march(surface, x0, e1, e2, theta, max_length)
    if fan is None:
        return []
    candidates = []
    brackets = _brackets(theta, _approaches(surface, fan, xf), cyclic=True)
    for candidate in _narrow(surface, x0, xf, e1, e2, brackets):
        if not any(abs(candidate.theta - c.theta) < DUPLICATE_ANGLE and
                   abs(candidate.length - c.length) < DUPLICATE_ANGLE * candidate.length
                   for c in candidates):
            candidates.append(candidate)
    return sorted(candidates, key=lambda c: c.length - c.distance)


def _residual(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
              e2: np.ndarray, theta: float, length: float, steps: int) -> np.ndarray:
    y, _, _ = _shoot(surface, x0, _directions(e1, e2, np.array([theta])), length, steps)
    return y[0, :3] - xf


def _gauss_newton(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray,
                  e2: np.ndarray, theta: float, length: float, curvature: float,
                  step_angle: float, tolerance: float) -> Optional[Tuple[float, float, int]]:
    """Gauss-Newton on (theta, length) until |x(length) - xf| <= tolerance, or None.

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
    """Shoot from a first guess; (theta, length, steps) of a verified geodesic or None.

    Gauss-Newton runs on the fan's coarse grid to :data:`COARSE_TOLERANCE`, then on the fine
    grid to :data:`NEWTON_TOLERANCE`; the result is verified on a grid twice as fine. A
    geodesic already longer than ``best`` [m] on the coarse grid is dropped there.
    """
    scale = 1.0 + float(np.linalg.norm(xf))
    coarse = _gauss_newton(surface, x0, xf, e1, e2, guess.theta, guess.length,
                           guess.curvature, FAN_STEP_ANGLE, COARSE_TOLERANCE * scale)
    if coarse is None:
        return None
    theta, length, steps = coarse
    if length > best * (1.0 + COARSE_MARGIN):
        return None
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
    """Shortest geodesic from x0 to xf on ``surface`` found numerically.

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
    for factor in FAN_LENGTHS:
        best = math.inf
        for guess in _candidates(surface, x0, xf, e1, e2, factor * chord)[:MAX_CANDIDATES]:
            if guess.length - guess.distance > best * (1.0 + PRUNE_FRACTION):
                break
            result = _refine(surface, x0, xf, e1, e2, guess, best)
            if result is not None:
                found.append(result)
                best = min(best, result[1])
        if found:
            break
    if not found:
        raise PlanningError(f'no geodesic found on the {surface.kind} from {x0.tolist()} to '
                            f'{xf.tolist()} (searched up to {FAN_LENGTHS[-1]:g} chords)')
    shortest = min(length for _, length, _ in found)
    tied = [f for f in found if f[1] <= shortest * (1.0 + TIE_TOLERANCE)]
    theta, length, steps = min(tied, key=lambda f: abs(f[0]))
    every = int(math.ceil(steps / (samples - 1)))
    _, _, states = _shoot(surface, x0, _directions(e1, e2, np.array([theta])), length,
                          every * (samples - 1), every)
    path = np.array([s[0] for s in states])
    points, tangents = path[:, :3], path[:, 3:]
    points[-1] = xf
    return Geodesic(length, tangents[0].copy(), tangents[-1].copy(), points, tangents,
                    _METHOD.format(rays=FAN_RAYS))
