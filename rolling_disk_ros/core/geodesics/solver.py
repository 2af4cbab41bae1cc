"""
Numerical shortest geodesics between two points of any implicit surface.

The geodesic equation is integrated by :mod:`rolling_disk_ros.core.geodesics.integration`
(8th-order Dormand-Prince with projection onto M, fixed steps, vectorised over many geodesics
at once: a step costs mostly numpy's overhead, so the solver keeps the number of sequential
steps small and puts the work in rows). The two-point problem x(0) = x0, x(s) = xf is solved in
three stages:

1. a global first guess (:mod:`rolling_disk_ros.core.geodesics.fan`): an adaptive fan of
   geodesics from x0, whose cells containing xf give candidates (direction angle theta, length
   s) and their states at SEGMENTS equal parts of the way. The fan is lengthened (2, 4, 8, 16
   chords) until a candidate converges.
2. multiple shooting, all candidates at once (:mod:`rolling_disk_ros.core.geodesics.shooting`):
   Gauss-Newton on theta, s and the states joining SEGMENTS arcs, first on the fan's coarse
   steps (:data:`~rolling_disk_ros.core.geodesics.fan.FAN_STEP_ANGLE`; guesses it does not
   bring to :data:`COARSE_TOLERANCE` go to single shooting on (theta, s)), then, for the candidates
   as short as the shortest, on the solving grid: twice the steps of a fine grid
   (:data:`SHOOT_STEP_ANGLE`) sized from the curvature met along the path.
3. verification: each solution is integrated again in one piece from x0 on the fine grid, half
   the solving grid's steps; its end must lie within :data:`VERIFY_TOLERANCE` of xf, otherwise
   the grids are refined and the geodesic solved again, or it is discarded. Its length and end
   tangent are the solving grid's (to about 1e-13 of the length), its points the verification
   run's.

The shortest verified geodesic is returned (ties, within :data:`TIE_TOLERANCE`, go to the start
tangent nearest the current heading), its points sampled from its verification run (cubic Hermite
between steps); if there is none, :class:`PlanningError` is raised; a wrong path is never returned.
Every loop is bounded (fan steps and levels, Gauss-Newton iterations, :data:`FINE_ATTEMPTS`), and
numerical failures inside (overflow, a degenerate point) end in a :class:`PlanningError` with a
one-line reason.
"""

from __future__ import annotations

import math
from typing import List, Sequence, Tuple

import numpy as np
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.geodesics.fan import Candidate, candidates, DUPLICATE_ANGLE, \
    FAN_RAYS, FAN_STEP_ANGLE, PRUNE_FRACTION
from rolling_disk_ros.core.geodesics.integration import directions, GRADIENT_TOLERANCE, \
    path_curvature, resample, shoot, steps_for
from rolling_disk_ros.core.geodesics.shooting import SEGMENTS, Shot, solve, solve_single

from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic

#: Fan lengths tried, in chords |xf - x0|.
FAN_LENGTHS = (2.0, 4.0, 8.0, 16.0)
#: Largest turn |N| h in one step of the fine grid [rad]; the solving grid has twice its steps.
SHOOT_STEP_ANGLE = 0.3
#: Most steps of a grid; geodesics needing more (too curved for their length) are dropped.
MAX_SHOT_STEPS = 8000
#: Candidates refined at most, shortest first.
MAX_CANDIDATES = 16
#: Gauss-Newton on the coarse grid stops when its residual is below this times (1 + |xf|) [m].
COARSE_TOLERANCE = 1e-7
#: Multiple-shooting iterations on the coarse grid before a guess goes to single shooting
#: (good guesses converge in 3 or 4).
COARSE_ITERATIONS = 8
#: Geodesics longer on the coarse grid than this fraction above the best are dropped.
COARSE_MARGIN = 1e-6
#: Gauss-Newton on the solving grid stops when its residual is below this times (1 + |xf|) [m].
NEWTON_TOLERANCE = 1e-12
#: A verified geodesic ends within this times (1 + |xf|) of xf on the fine grid [m].
VERIFY_TOLERANCE = 1e-10
#: Grids tried per candidate (each twice as fine) before it is discarded.
FINE_ATTEMPTS = 3
#: Geodesics whose lengths differ by less than this fraction are tied.
TIE_TOLERANCE = 1e-9
#: Points closer than this [m] are the same point (zero-length geodesic).
COINCIDENT_TOLERANCE = 1e-12

_METHOD = ('shooting (DOP853 with projection, multiple shooting from a fan of {rays} rays)')
#: What numerical failures inside the solver look like; they become PlanningError.
_NUMERICAL_FAILURES = (ArithmeticError, np.linalg.LinAlgError, TypeError, ValueError)


def _refine(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
            guesses: Sequence[Candidate], best: float
            ) -> Tuple[List[Tuple[float, float]], List[Tuple[Shot, np.ndarray]]]:
    """
    Solve from first guesses, all at once: the coarse-converged and the verified geodesics.

    Multiple shooting runs on the fan's coarse steps to :data:`COARSE_TOLERANCE` (single
    shooting for the guesses it does not bring there, from the guess itself); the geodesics
    not longer than the shortest of them (and than ``best`` [m]) by more than COARSE_MARGIN go on
    to the solving grid (twice the fine grid's steps, the fine grid sized from the curvature the
    fan met) to :data:`NEWTON_TOLERANCE`, and are verified in one piece on the fine grid, at most
    FINE_ATTEMPTS times with finer grids each (also when the verification meets more
    curvature). Returns the (theta, length) of every coarse-converged geodesic and the verified
    shots with their verification states (fine steps + 1, 6).
    """
    scale = 1.0 + float(np.linalg.norm(xf))
    guesses = [g for g in guesses if g.length * g.curvature / FAN_STEP_ANGLE < MAX_SHOT_STEPS]
    if not guesses:
        return [], []
    arc_steps = -(-max(steps_for(g.length, g.curvature, FAN_STEP_ANGLE) for g in guesses)
                  // SEGMENTS)
    # Guesses without junctions from the fan, and those multiple shooting does not bring to
    # COARSE_TOLERANCE in COARSE_ITERATIONS, go to single shooting from the guess itself.
    shots = [Shot(g.theta, g.length, g.curvature, g.junctions) for g in guesses]
    multiple = [s for s in shots if s.junctions is not None]
    done = solve(surface, x0, xf, e1, e2, multiple, arc_steps, COARSE_TOLERANCE * scale,
                 COARSE_ITERATIONS)
    coarse = [s for s, ok in zip(multiple, done) if ok]
    poor = [Shot(g.theta, g.length, g.curvature, None) for g, s in zip(guesses, shots)
            if not any(s is c for c in coarse)]
    if poor:
        done = solve_single(surface, x0, xf, e1, e2, poor, SEGMENTS * arc_steps,
                            COARSE_TOLERANCE * scale)
        coarse += [s for s, ok in zip(poor, done) if ok]
    coarse = [s for s in coarse if s.length > 0.0]
    if not coarse:
        return [], []
    converged = [(s.theta, s.length) for s in coarse]
    shortest = min(best, min(s.length for s in coarse))
    fine = [s for s in coarse if s.length <= shortest * (1.0 + COARSE_MARGIN)]
    verified: List[Tuple[Shot, np.ndarray]] = []
    for _ in range(FINE_ATTEMPTS):
        fine = [s for s in fine if math.isfinite(s.curvature)
                and s.length * s.curvature / SHOOT_STEP_ANGLE < MAX_SHOT_STEPS]
        if not fine:
            break
        for shot in fine:
            shot.steps = max(shot.steps * 2, steps_for(shot.length, shot.curvature,
                                                       SHOOT_STEP_ANGLE))
        # The solving grid: 2 * steps in all, a whole number of steps per arc.
        arc_steps = -(-2 * max(s.steps for s in fine) // SEGMENTS)
        steps = arc_steps * SEGMENTS // 2
        done = solve(surface, x0, xf, e1, e2, fine, arc_steps, NEWTON_TOLERANCE * scale)
        fine = [s for s, ok in zip(fine, done) if ok]
        if not fine:
            break
        check = shoot(surface, x0, directions(e1, e2, np.array([s.theta for s in fine])),
                      np.array([s.length for s in fine]), steps)
        errors = np.linalg.norm(check[-1, :, :3] - xf, axis=1)
        kappa = path_curvature(surface, check)
        retry = []
        for i, shot in enumerate(fine):
            shot.steps = steps
            if not (errors[i] <= VERIFY_TOLERANCE * scale and math.isfinite(kappa[i])):
                retry.append(shot)
            elif steps_for(shot.length, float(kappa[i]), SHOOT_STEP_ANGLE) > steps:
                shot.curvature = float(kappa[i])
                retry.append(shot)
            else:
                verified.append((shot, check[:, i]))
        fine = retry
    return converged, verified


def _solve(surface: Surface, x0: np.ndarray, xf: np.ndarray, e1: np.ndarray, e2: np.ndarray,
           chord: float, count: int) -> Geodesic:
    """Fan, shoot and verify (see the module docstring); PlanningError if nothing verifies."""
    verified: List[Tuple[Shot, np.ndarray]] = []
    converged: List[Tuple[float, float]] = []
    for factor in FAN_LENGTHS:
        pending = candidates(surface, x0, xf, e1, e2, factor * chord, SEGMENTS)[:MAX_CANDIDATES]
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
    path = resample(surface, states, shot.length, count)
    points, tangents = path[:, :3].copy(), path[:, 3:].copy()
    points[-1] = xf
    tangents[0] = directions(e1, e2, np.array([shot.theta]))[0]
    tangents[-1] = shot.end[3:]
    method = f'{_METHOD.format(rays=FAN_RAYS)}, shortest of {len(distinct)} geodesics found'
    return Geodesic(shot.length, tangents[0].copy(), tangents[-1].copy(), points, tangents,
                    method)


def numerical_shortest_geodesic(surface: Surface, x0: np.ndarray, xf: np.ndarray,
                                heading: np.ndarray, samples: int = 65) -> Geodesic:
    """
    Shortest geodesic from x0 to xf on ``surface`` found numerically (closed forms ignored).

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
