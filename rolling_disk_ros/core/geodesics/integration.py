"""
Geodesics of an implicit surface integrated many at once: the numerical solver's integrator.

At unit speed a geodesic of M = {phi = 0} solves the implicit-surface geodesic equation
(reference notes, section 2.1; Simbody's GeodesicOnImplicitSurface)

    x' = v,    v' = -(v^T H(x) v / |grad phi(x)|^2) grad phi(x),

which is also what the disk's (4)-(5) reduce to when it rolls with w_s = 0. It is integrated
with the 8th-order Dormand-Prince tableau on fixed steps, each step followed by the projection
of x onto M (a Newton step along grad phi) and of v onto the unit tangent vectors. Every
function is vectorised over the rows of a state array of shape (k, 6), one geodesic a row, each
with its own step length: a step costs mostly numpy's overhead, so k rows cost little more
than one (:mod:`rolling_disk_ros.core.geodesics.solver` is built on that).

Like every integration function here they run under ``np.errstate(all='ignore')`` (set by
:func:`rolling_disk_ros.core.geodesics.solver.numerical_shortest_geodesic`): non-finite numbers
are detected, not trapped; a row that meets a degenerate point is NaN from there on.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.integrate import DOP853

if TYPE_CHECKING:  # a type only: surfaces.py imports the solver (on first use)
    from rolling_disk_ros.core.surfaces import Surface

#: Fewest steps of a geodesic on one grid (flat surfaces have N = 0).
MIN_STEPS = 16
#: Gradients smaller than this are degenerate (the unit normal is undefined).
GRADIENT_TOLERANCE = 1e-12
#: Steps of at most this many rows go row by row in floats (the surfaces' scalar
#: gradient_and_quadratic), which beats numpy's per-call overhead on tiny arrays.
SCALAR_ROWS = 6

_STAGES = DOP853.n_stages
_A = DOP853.A[:_STAGES, :_STAGES]
_B = DOP853.B


def rates(surface: Surface, y: np.ndarray) -> np.ndarray:
    """
    Right-hand side (x', v') of the geodesic equation for y of shape (k, 6).

    A degenerate point (|grad phi| below GRADIENT_TOLERANCE) gives NaN in its row.
    """
    x, v = y[:, :3], y[:, 3:]
    g = surface.gradient(x)
    gg = np.einsum('ki,ki->k', g, g)
    gg[~(gg >= GRADIENT_TOLERANCE ** 2)] = np.nan
    return np.concatenate((v, (-surface.hessian_quadratic(x, v) / gg)[:, None] * g), axis=1)


def curvature(surface: Surface, x: np.ndarray) -> np.ndarray:
    """Return |N(x)|_F at points of shape (k, 3), shape (k,) [1/m] (NaN where degenerate)."""
    g = surface.gradient(x)
    h = surface.hessians(x)
    gg = np.einsum('ki,ki->k', g, g)
    gg[~(gg >= GRADIENT_TOLERANCE ** 2)] = np.nan
    n = g / np.sqrt(gg)[:, None]
    tangential = h - n[:, :, None] * np.einsum('ki,kij->kj', n, h)[:, None, :]
    return np.sqrt(np.einsum('kij,kij->k', tangential, tangential) / gg)


def project(surface: Surface, y: np.ndarray) -> np.ndarray:
    """
    Project positions onto M (one Newton step) and velocities onto unit tangents, y (k, 6).

    A step leaves x within about 1e-7 of M at worst, so one Newton step (quadratic) is enough;
    farther points need several. Non-finite results stay NaN in their rows.
    """
    x, v = y[:, :3], y[:, 3:]
    g = surface.gradient(x)
    x = x - (surface.phi(x) / np.einsum('ki,ki->k', g, g))[:, None] * g
    g = surface.gradient(x)
    v = v - (np.einsum('ki,ki->k', v, g) / np.einsum('ki,ki->k', g, g))[:, None] * g
    v = v / np.sqrt(np.einsum('ki,ki->k', v, v))[:, None]
    return np.concatenate((x, v), axis=1)


def step(surface: Surface, y: np.ndarray, h: np.ndarray) -> np.ndarray:
    """One projected DOP853 step of lengths h (shape (k, 1)) from y (shape (k, 6))."""
    if len(y) <= SCALAR_ROWS:
        return np.array([_scalar_step(surface, row, float(length))
                         for row, length in zip(y, h[:, 0])]).reshape(y.shape)
    k = np.empty((_STAGES, y.size))
    k[0] = rates(surface, y).ravel()
    for i in range(1, _STAGES):
        k[i] = rates(surface, y + h * (_A[i, :i] @ k[:i]).reshape(y.shape)).ravel()
    return project(surface, y + h * (_B @ k).reshape(y.shape))


def _scalar_step(surface: Surface, y: np.ndarray, h: float) -> np.ndarray:
    """:func:`step` for one row y (6,) in floats; NaN from a degenerate point on."""
    terms = surface.gradient_and_quadratic
    k = np.empty((_STAGES, 6))
    z = y
    for i in range(_STAGES):
        if i:
            z = y + h * (_A[i, :i] @ k[:i])
        x0, x1, x2, v0, v1, v2 = z.tolist()
        g0, g1, g2, q = terms((x0, x1, x2), (v0, v1, v2))
        gg = g0 * g0 + g1 * g1 + g2 * g2
        c = q / gg if gg >= GRADIENT_TOLERANCE ** 2 else math.nan
        k[i] = (v0, v1, v2, -c * g0, -c * g1, -c * g2)
    x0, x1, x2, v0, v1, v2 = (y + h * (_B @ k)).tolist()
    still = (0.0, 0.0, 0.0)
    g0, g1, g2, _ = terms((x0, x1, x2), still)
    offset = float(surface.phi(np.array((x0, x1, x2)))) / (g0 * g0 + g1 * g1 + g2 * g2)
    x0, x1, x2 = x0 - offset * g0, x1 - offset * g1, x2 - offset * g2
    g0, g1, g2, _ = terms((x0, x1, x2), still)
    along = (v0 * g0 + v1 * g1 + v2 * g2) / (g0 * g0 + g1 * g1 + g2 * g2)
    v0, v1, v2 = v0 - along * g0, v1 - along * g1, v2 - along * g2
    norm = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    return np.array((x0, x1, x2, v0 / norm, v1 / norm, v2 / norm))


def directions(e1: np.ndarray, e2: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Return the unit tangents cos(theta) e1 + sin(theta) e2, shape (k, 3)."""
    return np.cos(theta)[:, None] * e1 + np.sin(theta)[:, None] * e2


def integrate(surface: Surface, y: np.ndarray, lengths: np.ndarray, steps: int) -> np.ndarray:
    """
    Integrate the geodesics from states y (k, 6), row i over ``lengths[i]`` [m], in equal steps.

    Returns the states after every step, shape (steps + 1, k, 6), starting with y.
    """
    h = (np.asarray(lengths, dtype=float) / steps)[:, None]
    states = np.empty((steps + 1,) + y.shape)
    states[0] = y
    for i in range(steps):
        y = step(surface, y, h)
        states[i + 1] = y
    return states


def shoot(surface: Surface, x0: np.ndarray, tangents: np.ndarray, lengths: np.ndarray,
          steps: int) -> np.ndarray:
    """Integrate geodesics leaving x0 along unit ``tangents`` (k, 3): see :func:`integrate`."""
    y = np.concatenate((np.tile(x0, (len(tangents), 1)), tangents), axis=1)
    return integrate(surface, y, lengths, steps)


def steps_for(length: float, kappa: float, step_angle: float) -> int:
    """Return the steps turning the tangent plane by at most ``step_angle`` over ``length``."""
    return max(MIN_STEPS, int(math.ceil(length * kappa / step_angle)))


def path_curvature(surface: Surface, states: np.ndarray) -> np.ndarray:
    """Largest |N| along each ray of ``states`` (m + 1, k, 6), shape (k,) [1/m]."""
    points = states[:, :, :3]
    kappa = curvature(surface, points.reshape(-1, 3)).reshape(points.shape[:2])
    with np.errstate(invalid='ignore'):
        return np.where(np.all(np.isfinite(kappa), axis=0), np.max(kappa, axis=0), np.nan)


def resample(surface: Surface, states: np.ndarray, length: float, count: int) -> np.ndarray:
    """
    Resample a geodesic of ``length`` [m] given at equal steps (``states``, (m + 1, 6)).

    Quintic Hermite interpolation of x with its first two derivatives (v and the geodesic
    equation's acceleration) between steps at ``count`` equal steps, each point then projected
    onto M and its tangent onto the unit tangent vectors there; the ends are the states
    themselves. Returns shape (count, 6).
    """
    steps = len(states) - 1
    h = length / steps
    acceleration = rates(surface, states)[:, 3:]
    at = np.linspace(0.0, steps, count)
    i = np.minimum(at.astype(int), steps - 1)
    t = (at - i)[:, None]
    x0, v0, a0 = states[i, :3], h * states[i, 3:], h * h * acceleration[i]
    x1, v1, a1 = states[i + 1, :3], h * states[i + 1, 3:], h * h * acceleration[i + 1]
    t2, t3, t4, t5 = t ** 2, t ** 3, t ** 4, t ** 5
    x = ((1 - 10 * t3 + 15 * t4 - 6 * t5) * x0 + (t - 6 * t3 + 8 * t4 - 3 * t5) * v0
         + 0.5 * (t2 - 3 * t3 + 3 * t4 - t5) * a0 + 0.5 * (t3 - 2 * t4 + t5) * a1
         + (-4 * t3 + 7 * t4 - 3 * t5) * v1 + (10 * t3 - 15 * t4 + 6 * t5) * x1)
    v = ((-30 * t2 + 60 * t3 - 30 * t4) * (x0 - x1) + (1 - 18 * t2 + 32 * t3 - 15 * t4) * v0
         + (t - 4.5 * t2 + 6 * t3 - 2.5 * t4) * a0 + (1.5 * t2 - 4 * t3 + 2.5 * t4) * a1
         + (-12 * t2 + 28 * t3 - 15 * t4) * v1) / h
    out = project(surface, project(surface, np.concatenate((x, v), axis=1)))
    out[0], out[-1] = states[0], states[-1]
    return out
