"""
Smooth surfaces M = {x in R^3 : phi(x) = 0}: the base class, the registered kinds, the arc type.

The kinds register themselves on import (plane, sphere, cylinder, cone, ellipsoid, hyperboloid,
torus, implicit); :func:`make_surface` builds any of them by name. Geodesics between two points
are the :mod:`rolling_disk_ros.core.geodesics` package's job: a surface offers only its closed
form (:meth:`Surface.closed_form_geodesic`), where it has one.
"""

from rolling_disk_ros.core.surfaces.elementary import Plane, Sphere  # noqa: I100
from rolling_disk_ros.core.surfaces.registry import (  # noqa: I100
    make_surface, register_surface, SIDE_PARAMETER, surface_kinds, surface_parameters)
from rolling_disk_ros.core.surfaces.surface import (  # noqa: I100
    INSIDE, InsideSurface, LENGTH_RANGE, length_spec, OUTSIDE, PARALLEL_TOLERANCE, ParameterSpec,
    POSITION_RANGE, position_spec, safe_unit, SIDES, Surface, unit)
# The other kinds register with make_surface when imported.
from rolling_disk_ros.core.surfaces import implicit, quadrics, torus  # noqa: F401, I100

__all__ = [
    'INSIDE', 'InsideSurface', 'LENGTH_RANGE', 'length_spec', 'make_surface', 'OUTSIDE',
    'PARALLEL_TOLERANCE', 'ParameterSpec', 'Plane', 'POSITION_RANGE', 'position_spec',
    'register_surface', 'safe_unit', 'SIDE_PARAMETER', 'SIDES', 'Sphere', 'Surface',
    'surface_kinds', 'surface_parameters', 'unit',
]
