"""
Tracking errors in the tangent plane of the disk's contact point.

The error of the disk (x, gamma) with respect to a reference pose (x_r, gamma_r) is measured in
the body frame (gamma, sigma = n x gamma, n) of the disk, as Kanayama et al. (1990) measure the
posture error of a mobile robot in its own frame:

- along-track error ``along = e . gamma`` and cross-track error ``cross = e . sigma`` [m], with
  ``e = log_x(x_r)`` the tangent vector at x pointing along the geodesic to x_r with the
  geodesic distance as its length (so ``along > 0``: the reference is ahead of the disk,
  ``cross > 0``: it is to the disk's left);
- heading error ``heading`` [rad] in (-pi, pi]: the angle about n(x) from gamma to gamma_r
  carried into the tangent plane at x (positive counter-clockwise about n).

The log map is approximated to third order, from the chord d = x_r - x, its tangent part
v = (I - n n^T) d and the shape operator N(x)::

    log_x(x_r) = v + (v^T N v) N v / 6 + O(|v|^4)

(a geodesic from x with unit tangent t is x + s t - s^2 kappa_n n / 2 - s^3 (kappa_n' n +
kappa_n N t) / 6 + O(s^4) with kappa_n = t^T N t, so the tangent part of the chord falls short
of s t by s^3 kappa_n N t / 6). It is exact on a plane; on a sphere its direction is exact
and its length falls short by the relative error 3 theta^4 / 40 at a central angle theta
(5e-11 for 1 cm on a sphere of radius 2 m).

The reference heading is carried from T_{x_r} M to T_x M by the smallest rotation taking
n(x_r) into n(x). That is the parallel transport along the geodesic on a plane and on a sphere
(where it rotates about the axis of the great circle); on other surfaces it differs from it at
second order in the distance (the holonomy of the small triangle), below 1e-6 rad for a
millimetre on the surfaces of the configs.
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from rolling_disk_ros.core.model.dynamics import cross3
from rolling_disk_ros.core.surfaces import Surface

#: At or below this cosine between the two normals the smallest rotation is ill-conditioned (it
#: divides by 1 + c) and the heading is projected instead.
MIN_NORMAL_COSINE = -0.5


@dataclass(frozen=True)
class TrackingError:
    """
    Errors of the disk with respect to its reference, in the disk's body frame.

    Attributes
    ----------
    along : float
        Along-track error [m], positive when the reference is ahead (along +gamma).
    cross : float
        Cross-track error [m], positive when the reference is to the left (along +sigma).
    heading : float
        Heading error [rad] in (-pi, pi], the reference heading's angle about +n from gamma.

    """

    along: float
    cross: float
    heading: float

    @property
    def position(self) -> float:
        """Geodesic distance to the reference point [m] (to the log map's order)."""
        return math.hypot(self.along, self.cross)


def log_map(surface: Surface, x: np.ndarray, target: np.ndarray) -> np.ndarray:
    """
    Tangent vector at ``x`` towards ``target`` of geodesic length, to third order, shape (3,).

    Parameters
    ----------
    surface : Surface
        The surface M.
    x, target : ndarray, shape (3,)
        Points on M [m].

    Returns
    -------
    ndarray, shape (3,)
        v + (v^T N v) N v / 6 with v the tangent part of ``target - x`` [m]; see the module
        docstring for the order.

    """
    n, shape = surface.normal_and_shape_operator(x)
    d = np.asarray(target, dtype=float) - x
    v = d - float(d @ n) * n
    shape_v = shape @ v
    return v + (float(v @ shape_v) / 6.0) * shape_v


def transport_heading(heading: np.ndarray, normal_from: np.ndarray,
                      normal_to: np.ndarray) -> np.ndarray:
    """
    Carry a unit tangent at the normal ``normal_from`` into the tangent plane of ``normal_to``.

    Uses the smallest rotation taking ``normal_from`` into ``normal_to`` (Rodrigues' formula
    with k = n_from x n_to, c = n_from . n_to), then removes any round-off normal part and
    normalises. Normals more than 120 degrees apart (a pose a third of a sphere away, never
    met while tracking) fall back to the orthogonal projection, which cannot vanish there (a
    tangent of one plane lies along the other normal only if the normals are orthogonal).

    Returns
    -------
    ndarray, shape (3,)
        The unit tangent at ``normal_to``.

    """
    k = cross3(normal_from, normal_to)
    c = float(normal_from @ normal_to)
    if c > MIN_NORMAL_COSINE:
        heading = heading + cross3(k, heading) + cross3(k, cross3(k, heading)) / (1.0 + c)
    tangent = heading - float(heading @ normal_to) * normal_to
    return tangent / math.sqrt(float(tangent @ tangent))


def tracking_error(surface: Surface, position: np.ndarray, heading: np.ndarray,
                   reference_position: np.ndarray,
                   reference_heading: np.ndarray) -> TrackingError:
    """
    Along-track, cross-track and heading errors of a pose with respect to a reference pose.

    Parameters
    ----------
    surface : Surface
        The surface M.
    position, heading : ndarray, shape (3,)
        The disk's contact point x on M [m] and unit heading gamma tangent at x.
    reference_position, reference_heading : ndarray, shape (3,)
        The reference pose (x_r on M, gamma_r tangent at x_r).

    Returns
    -------
    TrackingError
        In the disk's body frame (gamma, n x gamma, n); see the module docstring.

    """
    x = np.asarray(position, dtype=float)
    gamma = np.asarray(heading, dtype=float)
    n = surface.normal(x)
    sigma = cross3(n, gamma)
    e = log_map(surface, x, reference_position)
    carried = transport_heading(np.asarray(reference_heading, dtype=float),
                                surface.normal(np.asarray(reference_position, dtype=float)), n)
    angle = math.atan2(float(n @ cross3(gamma, carried)), float(gamma @ carried))
    return TrackingError(float(e @ gamma), float(e @ sigma), angle)
