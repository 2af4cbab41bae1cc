"""
Rolling and steering at once on the plane and the sphere, to round-off, for any step.

On a totally umbilic surface (every point an umbilic: the plane and the sphere, on either
side) the shape operator is N(x) = kappa (I - n n^T) with a constant kappa (0, or +-1/R), so
the normal curvature along any heading is kappa and the geodesic torsion is zero. The body
frame F = [gamma, sigma, n] (columns) then turns at the body angular velocity
(paper, (5); ``rolling_disk_ros.core.model.kinematics``)::

    F' = F S(omega(t)),   omega(t) = (0, kappa r w_r(t), w_s(t)),

with w_r = w_r0 + u1 t and w_s = w_s0 + u2 t linear over a constant-input segment: a linear
equation with coefficients linear in t, whatever x is. Its rotation Y(t) = F0^T F(t) is a
unit quaternion with q' = q omega / 2 (omega a pure quaternion), whose Taylor series
q_{k+1} = (q_k A + q_{k-1} B) / (k + 1) (A, B the constant and the linear part of omega / 2)
converges for every t; each substep sums it until the terms fall below round-off.

The contact point follows from the frame: on the sphere x - c = n / kappa, so
x(t) = x0 + (n(t) - n0) / kappa; on the plane (kappa = 0) the heading turns about the fixed
normal by theta(t) = w_s0 t + u2 t^2 / 2 and x(t) = x0 + int_0^t v (cos theta gamma0 +
sin theta sigma0) ds, v = r w_r, by Gauss-Legendre quadrature (an entire integrand: with
QUADRATURE_NODES nodes over pieces turning by at most QUADRATURE_ANGLE the error is below
1e-20 of the distance).
"""

from __future__ import annotations

import functools
import math
from typing import Tuple

import numpy as np
from rolling_disk_ros.core.base.errors import IntegrationError

#: Each Taylor substep turns the body frame by at most this [rad] (from the largest
#: |omega| h and sqrt(|omega'|) h); about 17 terms then reach round-off.
TAYLOR_ANGLE = 1.0
#: A Taylor series is summed until two terms in a row are below this (the rotation's
#: quaternion has unit length) ...
TAYLOR_TOLERANCE = 1e-18
#: ... within at most this many terms (never reached after a substep of TAYLOR_ANGLE).
TAYLOR_TERMS = 60
#: Gauss-Legendre nodes per quadrature piece on the plane ...
QUADRATURE_NODES = 8
#: ... each piece turning the heading by at most this [rad] (from the largest |w_s| h and
#: sqrt(|u2|) h).
QUADRATURE_ANGLE = 1.0
#: A segment needing more substeps than this (absurd rates or inputs) is refused.
MAX_SUBSTEPS = 100000


@functools.lru_cache(maxsize=None)
def _gauss_legendre() -> Tuple[Tuple[float, float], ...]:
    """Return the (node on [0, 1], weight) pairs of the QUADRATURE_NODES rule (sum 1)."""
    nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE_NODES)
    return tuple(zip((0.5 * (nodes + 1.0)).tolist(), (0.5 * weights).tolist()))


def _pieces(rate: float, acceleration: float, duration: float, angle: float) -> int:
    """Return how many equal pieces of ``duration`` turn by at most ``angle`` each."""
    turn = max(abs(rate) * duration, math.sqrt(abs(acceleration)) * duration)
    pieces = max(1, math.ceil(turn / angle))
    if not pieces <= MAX_SUBSTEPS:
        raise IntegrationError(
            f'a {duration:g} s segment turning the body frame by {turn:.3g} rad would take more '
            f'than {MAX_SUBSTEPS} substeps: the rates or inputs are out of range')
    return pieces


def _rotation(a1: float, a2: float, b1: float, b2: float) -> Tuple[float, ...]:
    """
    Quaternion (w, x, y, z) of Y(h) for omega h / 2 = (0, a1, a2) + (0, b1, b2) tau / h.

    Sums the Taylor series c_{k+1} = (c_k (0, 0, a1, a2) + c_{k-1} (0, 0, b1, b2)) / (k + 1)
    of the scaled coefficients c_k = q_k h^k from c_0 = 1 (the identity).
    """
    # q (0, 0, p, s) for q = (w, x, y, z): (-(y p + z s), y s - z p, w p - x s, w s + x p).
    pw = px = py = pz = 0.0
    w, x, y, z = 1.0, 0.0, 0.0, 0.0
    tw, tx, ty, tz = w, x, y, z
    small = 0
    for k in range(1, TAYLOR_TERMS + 1):
        scale = 1.0 / k
        pw, px, py, pz, w, x, y, z = (
            w, x, y, z,
            (-(y * a1 + z * a2) - (py * b1 + pz * b2)) * scale,
            ((y * a2 - z * a1) + (py * b2 - pz * b1)) * scale,
            ((w * a1 - x * a2) + (pw * b1 - px * b2)) * scale,
            ((w * a2 + x * a1) + (pw * b2 + px * b1)) * scale)
        tw, tx, ty, tz = tw + w, tx + x, ty + y, tz + z
        small = small + 1 if abs(w) + abs(x) + abs(y) + abs(z) < TAYLOR_TOLERANCE else 0
        if small == 2:
            break
    norm = math.sqrt(tw * tw + tx * tx + ty * ty + tz * tz)
    return tw / norm, tx / norm, ty / norm, tz / norm


def umbilic_segment(kappa: float, radius: float, position: np.ndarray, heading: np.ndarray,
                    normal: np.ndarray, w_r0: float, w_s0: float, u1: float, u2: float,
                    duration: float) -> Tuple[np.ndarray, np.ndarray]:
    """
    Contact point and heading after ``duration`` [s] under constant (u1, u2), (4)-(7).

    Parameters
    ----------
    kappa : float
        The constant normal curvature of the surface [1/m]: 0 (plane), +-1/R (sphere, outside
        or inside).
    radius : float
        Disk radius r [m].
    position, heading, normal : ndarray, shape (3,)
        Contact point x [m], unit heading gamma and unit normal n(x) at the start.
    w_r0, w_s0 : float
        Rolling and steering rates at the start [rad/s].
    u1, u2 : float
        Rolling and steering accelerations [rad/s^2].
    duration : float
        Segment length [s], > 0.

    Returns
    -------
    position, heading : ndarray, shape (3,)
        x [m] and gamma at the end (to be projected onto the invariant set by the caller).

    Raises
    ------
    IntegrationError
        If the segment would need more than MAX_SUBSTEPS pieces.

    """
    g0, g1, g2 = heading.tolist()
    n0, n1, n2 = normal.tolist()
    # sigma = n x gamma, the body y axis.
    s0, s1, s2 = n1 * g2 - n2 * g1, n2 * g0 - n0 * g2, n0 * g1 - n1 * g0
    if kappa == 0.0:
        along, across, turn = _plane(radius, w_r0, w_s0, u1, u2, duration)
        c, s = math.cos(turn), math.sin(turn)
        x0, x1, x2 = position.tolist()
        return (np.array((x0 + along * g0 + across * s0, x1 + along * g1 + across * s1,
                          x2 + along * g2 + across * s2)),
                np.array((c * g0 + s * s0, c * g1 + s * s1, c * g2 + s * s2)))
    # omega(t) = (0, p0 + p1 t, q0 + q1 t); the substeps chain Y = Y_1 Y_2 ... in the body.
    p0, p1, q0, q1 = kappa * radius * w_r0, kappa * radius * u1, w_s0, u2
    peak = max(math.hypot(p0, q0), math.hypot(p0 + p1 * duration, q0 + q1 * duration))
    pieces = _pieces(peak, math.hypot(p1, q1), duration, TAYLOR_ANGLE)
    h = duration / pieces
    w, x, y, z = 1.0, 0.0, 0.0, 0.0
    for i in range(pieces):
        t = i * h
        rw, rx, ry, rz = _rotation(0.5 * h * (p0 + p1 * t), 0.5 * h * (q0 + q1 * t),
                                   0.5 * h * h * p1, 0.5 * h * h * q1)
        w, x, y, z = (w * rw - x * rx - y * ry - z * rz, w * rx + x * rw + y * rz - z * ry,
                      w * ry - x * rz + y * rw + z * rx, w * rz + x * ry - y * rx + z * rw)
    # The first and third columns of the rotation matrix of (w, x, y, z), in (gamma0, sigma0,
    # n0): the heading and the normal at the end.
    a0, a1, a2 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)
    c0, c1, c2 = 2.0 * (x * z + y * w), 2.0 * (y * z - x * w), 1.0 - 2.0 * (x * x + y * y)
    # x - c = n / kappa on the sphere: the point moves with the normal.
    d0, d1, d2 = c0, c1, c2 - 1.0
    x0, x1, x2 = position.tolist()
    return (np.array((x0 + (d0 * g0 + d1 * s0 + d2 * n0) / kappa,
                      x1 + (d0 * g1 + d1 * s1 + d2 * n1) / kappa,
                      x2 + (d0 * g2 + d1 * s2 + d2 * n2) / kappa)),
            np.array((a0 * g0 + a1 * s0 + a2 * n0, a0 * g1 + a1 * s1 + a2 * n1,
                      a0 * g2 + a1 * s2 + a2 * n2)))


def _plane(radius: float, w_r0: float, w_s0: float, u1: float, u2: float,
           duration: float) -> Tuple[float, float, float]:
    """
    On the plane: the displacement along gamma0 and sigma0 [m], and the turn [rad].

    The heading turns by theta(t) = w_s0 t + u2 t^2 / 2 and the point moves by
    int_0^duration v (cos theta, sin theta) ds, by Gauss-Legendre quadrature.
    """
    peak = max(abs(w_s0), abs(w_s0 + u2 * duration))
    pieces = _pieces(peak, u2, duration, QUADRATURE_ANGLE)
    h = duration / pieces
    along = across = 0.0
    # In floats: eight nodes cost less than the numpy calls over them.
    for t0 in (i * h for i in range(pieces)):
        for c, w in _gauss_legendre():
            t = t0 + c * h
            theta = t * (w_s0 + 0.5 * u2 * t)
            weighted = w * (w_r0 + u1 * t)
            along += weighted * math.cos(theta)
            across += weighted * math.sin(theta)
    scale = h * radius
    return along * scale, across * scale, duration * (w_s0 + 0.5 * u2 * duration)
