"""
Geodesics of a surface: :func:`shortest_geodesic` (closed form, else numerical) and its solver.

Modules: :mod:`.shortest` (the entry point), :mod:`.solver` (fan, then shooting, then
verification), :mod:`.fan`, :mod:`.shooting`, :mod:`.integration` (the geodesic equation).
"""

from rolling_disk_ros.core.geodesics.shortest import shortest_geodesic

__all__ = ['shortest_geodesic']
