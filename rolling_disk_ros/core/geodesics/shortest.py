"""
The shortest geodesic between two points of a surface: its closed form, else the solver's.

This is what the planner asks for. The numerical solver (:mod:`.solver`) is imported on the
first surface without a closed form: it imports scipy.integrate (most of a second), which the
plane, sphere, cylinder and cone never need.
"""

from __future__ import annotations

import numpy as np

from rolling_disk_ros.core.surfaces import InsideSurface, Surface
from rolling_disk_ros.core.surfaces.geodesic_arc import Geodesic


def shortest_geodesic(surface: Surface, x0: np.ndarray, xf: np.ndarray, heading: np.ndarray,
                      samples: int = 65) -> Geodesic:
    """
    Shortest geodesic from x0 to xf (both on M); ``heading`` breaks ties.

    Parameters
    ----------
    surface : Surface
        The surface M (either side: geodesics do not depend on it).
    x0, xf : ndarray, shape (3,)
        End points on M [m].
    heading : ndarray, shape (3,)
        Current heading at x0 (tangent); breaks ties and is the tangent of a zero-length arc.
    samples : int
        Number of points of the returned arc, >= 2.

    Raises
    ------
    PlanningError
        No geodesic found and verified (numerical surfaces only).

    """
    while isinstance(surface, InsideSurface):
        surface = surface.outside
    closed = surface.closed_form_geodesic(x0, xf, heading, samples)
    if closed is not None:
        return closed
    from rolling_disk_ros.core.geodesics.solver import numerical_shortest_geodesic
    return numerical_shortest_geodesic(surface, x0, xf, heading, samples)
