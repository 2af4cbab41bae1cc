"""
The paper's path: the section of M by the plane through x0 and xf that contains n(x0).

The section curve C = M cap P, P the plane through x0 with normal m = unit(n0 x (xf - x0)),
has the unit tangent t = unit(grad phi x m). It is traced from x0 towards xf by classical RK4
in arc length, each step projected back onto both phi = 0 and P (a minimum-norm Newton step on
the two constraints), until it reaches xf; a curve that does not pass through xf within
MAX_LENGTH_FACTOR chords (xf on another branch of C) is a PlanningError.

C is generally not a geodesic: to follow it the disk must steer while rolling, at
w_s = kappa_g v with the geodesic curvature kappa_g = (dt/ds) . (n x t) (reference notes,
sections 0.2 and 2.4). The plan's inputs are piecewise constant, so :func:`roll_segments`
splits the rolling phase into short segments over which w_s changes linearly between its exact
values at their ends (u2 constant on each): an approximation whose error falls as the square
of the segment length (see docs/surfaces.md for the measured accuracy). On a plane and on a
sphere C is a geodesic (kappa_g = 0); the planner then uses the closed forms instead.
"""

from __future__ import annotations

import math
from typing import List, Tuple

import numpy as np
from rolling_disk_ros.core.base.errors import PlanningError
from rolling_disk_ros.core.base.profiles import Segment
from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic

#: Largest turn of the tangent plane |N| h in one tracing step [rad], and the step bound as
#: a fraction of the chord.
TRACE_STEP_ANGLE = 0.01
TRACE_STEP_FRACTION = 1e-3
#: The curve is followed for at most this many chords before giving up.
MAX_LENGTH_FACTOR = 20.0
#: The traced curve must end within this distance of xf [m].
END_TOLERANCE = 1e-10
#: Newton steps of the projection onto phi = 0 and the plane after each tracing step.
PROJECTION_ITERATIONS = 3
#: |n0 x (xf - x0)| below this fraction of |xf - x0|: xf lies along the normal.
PARALLEL_TOLERANCE = 1e-9
#: Segments per half of the rolling phase in :func:`roll_segments`.
ROLL_SUBSEGMENTS = 2000


def _project(surface: Surface, x: np.ndarray, x0: np.ndarray, m: np.ndarray) -> np.ndarray:
    """Minimum-norm Newton steps onto phi = 0 and m . (x - x0) = 0."""
    for _ in range(PROJECTION_ITERATIONS):
        g = surface.gradient(x)
        jacobian = np.vstack((g, m))
        residual = np.array([float(surface.phi(x)), float(m @ (x - x0))])
        x = x - jacobian.T @ np.linalg.solve(jacobian @ jacobian.T, residual)
    return x


def _tangent(surface: Surface, x: np.ndarray, m: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """Return the unit tangent of C at x, oriented like ``previous``."""
    u = np.cross(surface.gradient(x), m)
    t = u / np.linalg.norm(u)
    return t if float(t @ previous) >= 0.0 else -t


def geodesic_curvature(surface: Surface, x: np.ndarray, t: np.ndarray, m: np.ndarray) -> float:
    """
    Return kappa_g = (dt/ds) . (n x t) of C at x along its unit tangent t [1/m].

    With u = grad phi x m, t = +-u / |u| and du/ds = (H t) x m.
    """
    g = surface.gradient(x)
    u = np.cross(g, m)
    du = np.cross(surface.hessian(x) @ t, m)
    dt = math.copysign(1.0, float(t @ u)) * (du - t * float(t @ du)) / np.linalg.norm(u)
    return float(dt @ np.cross(g / np.linalg.norm(g), t))


def _trace(surface: Surface, x0: np.ndarray, xf: np.ndarray, m: np.ndarray, t: np.ndarray,
           chord: float) -> Tuple[List[np.ndarray], List[np.ndarray], List[float]]:
    """
    Follow the section from x0 along the unit tangent t until xf.

    Returns the points, tangents and arc lengths of the steps; PlanningError if the curve
    closes, passes xf, or runs MAX_LENGTH_FACTOR chords without reaching it.
    """
    x = x0.copy()
    s = 0.0
    h_max = TRACE_STEP_FRACTION * chord
    points, tangents, lengths = [x], [t], [0.0]
    closest = math.inf
    while s < MAX_LENGTH_FACTOR * chord:
        kappa = float(np.linalg.norm(surface.shape_operator(x)))
        h = min(h_max, TRACE_STEP_ANGLE / kappa) if kappa > 0.0 else h_max
        ahead = float((xf - x) @ t)
        if float(np.linalg.norm(xf - x)) < 2.0 * h and 0.0 <= ahead <= h:
            h = ahead
        k1 = t
        k2 = _tangent(surface, x + 0.5 * h * k1, m, t)
        k3 = _tangent(surface, x + 0.5 * h * k2, m, t)
        k4 = _tangent(surface, x + h * k3, m, t)
        x = _project(surface, x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4), x0, m)
        t = _tangent(surface, x, m, t)
        s += h
        points.append(x)
        tangents.append(t)
        lengths.append(s)
        miss = float(np.linalg.norm(xf - x))
        if miss <= END_TOLERANCE:
            return points, tangents, lengths
        if miss > closest and closest < 2.0 * h_max and float((xf - x) @ t) < 0.0:
            raise PlanningError(f'the plane section from {x0.tolist()} passes '
                                f'{closest:.3g} m from the goal {xf.tolist()}')
        closest = min(closest, miss)
        if s > 4.0 * h_max and float(np.linalg.norm(x - x0)) < 2.0 * h and \
                float(t @ tangents[0]) > 0.0:
            raise PlanningError(f'the plane section through {x0.tolist()} is a closed curve '
                                f'of length {s:.6g} m that misses the goal {xf.tolist()}')
    raise PlanningError(f'the plane section from {x0.tolist()} does not reach '
                        f'{xf.tolist()} within {MAX_LENGTH_FACTOR:g} chords either way')


def plane_section(surface: Surface, x0: np.ndarray, xf: np.ndarray,
                  samples: int = 65) -> Tuple[Geodesic, np.ndarray, np.ndarray]:
    """
    Trace the plane section from x0 to xf.

    Parameters
    ----------
    surface : Surface
        The surface M.
    x0, xf : ndarray, shape (3,)
        End points on M [m], distinct.
    samples : int
        Points of the returned path.

    Returns
    -------
    (path, lengths, curvatures)
        ``path`` a :class:`Geodesic` record of the curve (method 'plane section'; it is a
        geodesic only where kappa_g = 0); ``lengths`` (shape (k,)) arc lengths of the traced
        points from 0 to the length [m] and ``curvatures`` (shape (k,)) kappa_g there [1/m].

    Raises
    ------
    PlanningError
        xf along the normal at x0, or the section through x0 not reaching xf.

    """
    d = xf - x0
    chord = float(np.linalg.norm(d))
    n0 = surface.normal(x0)
    cross = np.cross(n0, d)
    if not float(np.linalg.norm(cross)) > PARALLEL_TOLERANCE * chord:
        raise PlanningError(f'the goal {xf.tolist()} lies along the normal at the start: the '
                            'plane section is undefined')
    m = cross / np.linalg.norm(cross)
    toward = _tangent(surface, x0, m, d)
    try:
        points, tangents, lengths = _trace(surface, x0, xf, m, toward, chord)
    except PlanningError as error:
        # An open section may reach xf only the other way round.
        try:
            points, tangents, lengths = _trace(surface, x0, xf, m, -toward, chord)
        except PlanningError:
            raise error from None
    s = lengths[-1]
    points_a, tangents_a, lengths_a = np.array(points), np.array(tangents), np.array(lengths)
    curvatures = np.array([geodesic_curvature(surface, p, q, m)
                           for p, q in zip(points_a, tangents_a)])
    grid = np.linspace(0.0, s, samples)
    sampled = np.array([_project(surface, np.array([np.interp(g, lengths_a, points_a[:, i])
                                                    for i in range(3)]), x0, m)
                        for g in grid])
    sampled[0], sampled[-1] = x0, xf
    sampled_t = np.array([_tangent(surface, p, m, tangents_a[min(np.searchsorted(lengths_a, g),
                                                                 len(lengths_a) - 1)])
                          for p, g in zip(sampled, grid)])
    path = Geodesic(s, tangents_a[0].copy(), tangents_a[-1].copy(), sampled, sampled_t,
                    'plane section')
    return path, lengths_a, curvatures


def roll_segments(start: float, phase_time: float, radius: float, length: float,
                  lengths: np.ndarray, curvatures: np.ndarray,
                  subsegments: int = ROLL_SUBSEGMENTS) -> List[Segment]:
    """
    Return the rolling phase along the plane section, steering at w_s = kappa_g v.

    The rolling rate is the bang-bang profile (9) over ``phase_time`` for the rolling angle
    ``length`` / ``radius``; each half is split into ``subsegments`` equal segments with u1 =
    the bang-bang acceleration and u2 constant, so that w_s is piecewise linear through
    kappa_g(s(t)) v(t) at the segment ends (kappa_g a cubic spline in arc length). w_s
    is 0 at both ends of the phase, so the phase ends at rest.
    """
    angle = length / radius
    accel = 4.0 * angle / phase_time ** 2
    half = 0.5 * phase_time
    count = 2 * subsegments
    tau = np.linspace(0.0, phase_time, count + 1)
    w_r = np.where(tau <= half, accel * tau, accel * (phase_time - tau))
    rolled = np.where(tau <= half, 0.5 * accel * tau ** 2,
                      angle - 0.5 * accel * (phase_time - tau) ** 2)
    from scipy.interpolate import CubicSpline  # scipy.interpolate is slow to import
    w_s = CubicSpline(lengths, curvatures)(np.clip(radius * rolled, 0.0, lengths[-1])) \
        * radius * w_r
    w_s[0] = w_s[-1] = 0.0
    dt = phase_time / count
    segments = []
    for k in range(count):
        u1 = accel if k < subsegments else -accel
        segments.append(Segment(start + k * dt, dt, u1, (w_s[k + 1] - w_s[k]) / dt))
    return segments
