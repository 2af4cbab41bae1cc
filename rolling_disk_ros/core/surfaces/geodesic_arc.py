"""
The record of a path on a surface M from x0 to xf: :class:`Geodesic`.

Surfaces return it from their closed forms, the numerical solver
(:mod:`rolling_disk_ros.core.geodesics.solver`) from its shooting, the plane-section planner for
its curve; it lives apart from both surfaces and solver so that each imports it without the other.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Geodesic:
    """
    A geodesic arc from x0 to xf on a surface.

    Attributes
    ----------
    length : float
        Arc length [m].
    start_tangent, end_tangent : ndarray, shape (3,)
        Unit tangents at x0 and xf, in the direction of travel.
    points : ndarray, shape (k, 3)
        Samples of the arc at equal arc-length steps, first x0 and last xf.
    tangents : ndarray, shape (k, 3)
        Unit tangents at ``points``.
    method : str
        How it was found ('closed form' or the numerical method).

    """

    length: float
    start_tangent: np.ndarray
    end_tangent: np.ndarray
    points: np.ndarray
    tangents: np.ndarray
    method: str = 'closed form'
