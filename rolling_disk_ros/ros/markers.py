"""
visualization_msgs/MarkerArray messages for RViz and Foxglove on the ``markers`` topic.

Every marker is in the odom frame with absolute coordinates (no TF needed to show them), never
expires, and has its own namespace (id 0), so each new message replaces the previous one of
its kind:

- ``surface``: the surface as a TRIANGLE_LIST (:mod:`rolling_disk_ros.core.surfaces.display_mesh`,
  every vertex on M), published once, latched;
- ``disk``: a CYLINDER of radius r centred at x + r n, its axis along the axle sigma;
- ``heading``: an ARROW from the disk's centre along gamma;
- ``path``: the planned contact path as a LINE_STRIP (the planner);
- ``goal``: an ARROW along the goal heading, at the height of the disk's centre (the planner).

The simulator publishes the first three (:class:`SimulatorMarkers`), the planner the last two
(:func:`plan_markers`); every writer keeps its last message for late joiners (qos.MARKERS).
"""

from typing import Dict, Optional, Sequence, Tuple

from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from nav_msgs.msg import Path
import numpy as np
from rclpy.node import Node
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.control.schedule import NS_PER_S
from rolling_disk_ros.core.model.dynamics import cross3, DiskState
from rolling_disk_ros.core.model.frames import quaternion_from_matrix
from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.core.surfaces.display_mesh import MAX_CELLS_PER_SIDE, surface_mesh, \
    SurfaceMesh
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.conversions import ns_to_time
from rolling_disk_ros.ros.parameters import NodeParameter
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

#: The topic (relative: one per robot namespace).
MARKERS_TOPIC = 'markers'
#: Disk thickness (the cylinder's height) as a fraction of its radius.
DISK_THICKNESS = 0.3
#: Heading and goal arrows: length, shaft and head diameters, head length, in disk radii.
ARROW_SHAPE = (2.0, 0.15, 0.3, 0.4)
#: Line width of the planned path, in disk radii.
PATH_WIDTH = 0.1
#: Colours (r, g, b, a).
SURFACE_COLOUR = (0.6, 0.6, 0.65, 0.6)
DISK_COLOUR = (0.1, 0.35, 0.9, 0.9)
HEADING_COLOUR = (0.9, 0.15, 0.1, 1.0)
PATH_COLOUR = (0.1, 0.8, 0.2, 1.0)
GOAL_COLOUR = (1.0, 0.7, 0.0, 1.0)

#: The simulator's marker parameters.
MARKER_PARAMETERS = (
    NodeParameter('marker_rate', 10.0,
                  'rate of the disk and heading markers on markers, at odometry times (0: no '
                  'markers at all, not even the surface)', 'Hz', 0.0, 1e3, read_only=True),
    NodeParameter('marker_mesh_half_width', 3.0,
                  'the surface marker shows the surface inside the cube of this half side '
                  'around initial_position', 'm', 1e-3, 1e4, read_only=True),
    NodeParameter('marker_mesh_cell', 0.25,
                  'grid cell of the surface marker (its triangles are about this size; at most '
                  f'{MAX_CELLS_PER_SIDE} cells per side)', 'm', 1e-4, 1e4, read_only=True),
)


def _colour(rgba: Tuple[float, float, float, float]) -> ColorRGBA:
    return ColorRGBA(r=rgba[0], g=rgba[1], b=rgba[2], a=rgba[3])


def _point(p: np.ndarray) -> Point:
    return Point(x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _marker(namespace: str, kind: int, header: Header, colour) -> Marker:
    marker = Marker(header=header, ns=namespace, id=0, type=kind, action=Marker.ADD,
                    lifetime=Duration(), frame_locked=False, color=_colour(colour))
    marker.pose.orientation.w = 1.0
    return marker


def _arrow(namespace: str, header: Header, start: np.ndarray, direction: np.ndarray,
           radius: float, colour) -> Marker:
    """Return an ARROW from ``start`` along the unit ``direction``, sized by the disk radius."""
    length, shaft, head, head_length = (radius * f for f in ARROW_SHAPE)
    marker = _marker(namespace, Marker.ARROW, header, colour)
    marker.points = [_point(start), _point(start + length * direction)]
    marker.scale.x, marker.scale.y, marker.scale.z = shaft, head, head_length
    return marker


def surface_markers(mesh: SurfaceMesh, stamp_ns: int, frame_id: str) -> MarkerArray:
    """Return the mesh as one TRIANGLE_LIST marker (namespace ``surface``)."""
    header = Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)
    marker = _marker('surface', Marker.TRIANGLE_LIST, header, SURFACE_COLOUR)
    marker.scale.x = marker.scale.y = marker.scale.z = 1.0
    marker.points = [_point(p) for p in mesh.triangle_points()]
    return MarkerArray(markers=[marker])


def disk_markers(surface: Surface, radius: float, state: DiskState, stamp_ns: int,
                 frame_id: str) -> MarkerArray:
    """
    Return the disk (CYLINDER) and its heading (ARROW) at the state.

    The cylinder's own z axis is the axle sigma = n x gamma: its orientation has the columns
    (n, gamma, sigma). Its centre is x + r n [m]; diameter 2 r, height DISK_THICKNESS r.
    """
    header = Header(stamp=ns_to_time(stamp_ns), frame_id=frame_id)
    disk = _marker('disk', Marker.CYLINDER, header, DISK_COLOUR)
    disk.scale.x = disk.scale.y = 2.0 * radius
    disk.scale.z = DISK_THICKNESS * radius
    heading = _arrow('heading', header, state.position, state.heading, radius, HEADING_COLOUR)
    markers = MarkerArray(markers=[disk, heading])
    _place_disk(markers, surface, radius, state)
    return markers


def _place_disk(markers: MarkerArray, surface: Surface, radius: float,
                state: DiskState) -> None:
    """Move the :func:`disk_markers` ``markers`` to the state's pose, in place."""
    disk, heading = markers.markers
    x, gamma = state.position, state.heading
    n = surface.normal(x)
    centre = x + radius * n
    disk.pose.position.x, disk.pose.position.y, disk.pose.position.z = centre.tolist()
    q = quaternion_from_matrix(np.column_stack((n, gamma, cross3(n, gamma))))
    disk.pose.orientation.x, disk.pose.orientation.y, disk.pose.orientation.z, \
        disk.pose.orientation.w = q.tolist()
    start, end = heading.points
    start.x, start.y, start.z = centre.tolist()
    end.x, end.y, end.z = (centre + radius * ARROW_SHAPE[0] * gamma).tolist()


def plan_markers(surface: Surface, radius: float, path: Path,
                 goal_position: Sequence[float], goal_heading: Sequence[float]) -> MarkerArray:
    """Return the path's contact points as a LINE_STRIP and the goal pose as an ARROW."""
    header = path.header
    line = _marker('path', Marker.LINE_STRIP, header, PATH_COLOUR)
    line.scale.x = PATH_WIDTH * radius
    line.points = [pose.pose.position for pose in path.poses]
    x = np.asarray(goal_position, dtype=float)
    goal = _arrow('goal', header, x + radius * surface.normal(x),
                  np.asarray(goal_heading, dtype=float), radius, GOAL_COLOUR)
    return MarkerArray(markers=[line, goal])


class SimulatorMarkers:
    """
    The simulator's markers: the surface mesh once (latched), the disk at ``marker_rate``.

    Raises
    ------
    InvalidParameterError
        If the mesh grid would have more than MAX_CELLS_PER_SIDE cells per side.

    """

    def __init__(self, node: Node, surface: Surface, radius: float, center: Sequence[float],
                 stamp_ns: int, frame_id: str, p: Dict[str, object]) -> None:
        self._surface, self._radius, self._frame_id = surface, radius, frame_id
        rate = float(p['marker_rate'])
        self._period_ns = round(NS_PER_S / rate) if rate > 0.0 else 0
        self._next_ns = stamp_ns
        # The last disk markers and the pose they show: a disk at rest only needs new stamps.
        self._disk: Optional[Tuple[Tuple[float, ...], MarkerArray]] = None
        if not self._period_ns:
            return
        half_width, cell = float(p['marker_mesh_half_width']), float(p['marker_mesh_cell'])
        try:
            mesh = surface_mesh(surface, center, half_width, cell)
        except ValueError:
            raise InvalidParameterError(
                'marker_mesh_cell', cell, f'at least 2 marker_mesh_half_width / '
                f'{MAX_CELLS_PER_SIDE} = {2.0 * half_width / MAX_CELLS_PER_SIDE:g} m') from None
        node.create_publisher(MarkerArray, MARKERS_TOPIC, qos.MARKERS,
                              event_callbacks=qos.QUIET_PUBLISHER).publish(
            surface_markers(mesh, stamp_ns, frame_id))
        self._publisher = node.create_publisher(MarkerArray, MARKERS_TOPIC, qos.MARKERS,
                                                event_callbacks=qos.QUIET_PUBLISHER)
        node.get_logger().info(f'surface marker: {len(mesh.triangles)} triangles')

    def publish(self, state: DiskState, stamp_ns: int) -> None:
        """Publish the disk markers when ``stamp_ns`` is due (sim or wall time, ns)."""
        if not self._period_ns or stamp_ns < self._next_ns:
            return
        self._next_ns = stamp_ns + self._period_ns
        pose = (*state.position.tolist(), *state.heading.tolist())
        if self._disk is None:
            self._disk = (pose, disk_markers(self._surface, self._radius, state, stamp_ns,
                                             self._frame_id))
        else:
            if self._disk[0] != pose:
                _place_disk(self._disk[1], self._surface, self._radius, state)
                self._disk = (pose, self._disk[1])
            stamp = ns_to_time(stamp_ns)
            for marker in self._disk[1].markers:
                marker.header.stamp = stamp
        self._publisher.publish(self._disk[1])
