"""
How a recorded run followed its plan: tracking errors over time, from the bag alone.

The reference is rebuilt from what the planner recorded: each ``plan_trajectory``
(trajectory_msgs/JointTrajectory: one point per input switch, ``time_from_start`` and the
(u1, u2) applied from there as ``accelerations``, stamped with the plan's start) and the start
pose of the ``plan`` (nav_msgs/Path) of the same stamp, integrated exactly on the bag's surface
with the simulator's own
:class:`~rolling_disk_ros.core.control.schedule.CommandSchedule` (the nominal, kinematic model).
Each point's input holds until the next point: the planner's phases follow each other without
gaps. A plan is the reference from its start to the next plan's (a final
correction's), after its end its goal at rest, as the feedback's
(:mod:`rolling_disk_ros.core.control.tracking`). The errors are those of the feedback law
(:func:`rolling_disk_ros.core.planning.tracking_errors.tracking_error`: along, cross, heading in
the disk's frame), of ``ground_truth`` where the bag has it (the true state under odometry noise),
else of ``odom``; so a bag of either control mode gives them, ``tracking_error`` or not.

Also read: the last ``goal_pose`` (final errors as ``rolling-disk analyze`` measures them,
on the same source) and the ``disturbance`` forces with their header stamps.
"""

from dataclasses import dataclass
import math
from typing import List, Optional, Tuple

import numpy as np

from rolling_disk_ros.bags.analysis import DISK_RADIUS_KEY, find_namespace
from rolling_disk_ros.bags.reader import Bag, BagError
from rolling_disk_ros.bags.surface_json import CUSTOM_DATA_KEY, surface_from_json
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.schedule import CommandSchedule
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.frames import matrix_from_quaternion
from rolling_disk_ros.core.planning.tracking_errors import tracking_error
from rolling_disk_ros.core.surfaces import Surface

#: Topics read (relative to the robot's namespace).
ODOM, TRUTH, PLAN, TRAJECTORY, GOAL, DISTURBANCE = (
    'odom', 'ground_truth', 'plan', 'plan_trajectory', 'goal_pose', 'disturbance')


@dataclass(frozen=True, eq=False)
class PlanTracking:
    """
    A run against its plans (the goal's, then each correction's).

    Attributes
    ----------
    source : str
        ``'ground_truth'`` or ``'odom'``: whose poses these are.
    times : ndarray, shape (k,)
        Stamps of the poses since the first plan's start [s], from that start on.
    positions, headings : ndarray, shape (k, 3)
        Contact points [m] and unit headings at ``times``.
    reference : ndarray, shape (k, 3)
        The contact point of the plan in force at ``times`` [m].
    errors : ndarray, shape (k, 4)
        (time [s], along [m], cross [m], heading [rad]), the layout of
        :attr:`rolling_disk_ros.core.offline.graph_loop.GraphRun.errors`.
    plan_points : ndarray, shape (j, 3)
        The first plan's path (``plan``) [m].
    plan_start_ns : int
        The first plan's start (its stamp) [ns].
    plan_starts : tuple of float
        The start of each plan (the first, then each correction's) [s since the first's].
    goal_position, goal_heading : ndarray, shape (3,)
        The last goal pose.
    final_position_error : float
        Distance of the last pose from the goal [m].
    final_heading_error : float
        Angle between the last heading and the goal's [rad].
    disturbances : tuple of (float, ndarray)
        Each ``disturbance`` message: stamp since the plan's start [s] and force [N], (3,).

    """

    source: str
    times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    reference: np.ndarray
    errors: np.ndarray
    plan_points: np.ndarray
    plan_start_ns: int
    plan_starts: Tuple[float, ...]
    goal_position: np.ndarray
    goal_heading: np.ndarray
    final_position_error: float
    final_heading_error: float
    disturbances: Tuple[Tuple[float, np.ndarray], ...]

    @property
    def peak_position_error(self) -> float:
        """Return the largest position tracking error hypot(along, cross) [m]."""
        return float(np.max(np.hypot(self.errors[:, 1], self.errors[:, 2])))

    @property
    def peak_heading_error(self) -> float:
        """Return the largest |heading tracking error| [rad]."""
        return float(np.max(np.abs(self.errors[:, 3])))


def _stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _pose(pose) -> Tuple[np.ndarray, np.ndarray]:
    """Contact point [m] and heading (the orientation's x axis) of a geometry_msgs/Pose."""
    q = pose.orientation
    return _vector(pose.position), matrix_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[:, 0]


def _angle_between(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


def _surface(bag: Bag, given: Optional[Surface]) -> Surface:
    if given is not None:
        return given
    text = bag.custom_data.get(CUSTOM_DATA_KEY)
    if not text:
        raise BagError(f'{bag.path}: no surface in the bag metadata (record with '
                       '--params-file)')
    return surface_from_json(text)


def _reference(surface: Surface, radius: float, trajectory, start, times_ns: np.ndarray
               ) -> Tuple[np.ndarray, np.ndarray]:
    """Return the plan's contact points and headings at ``times_ns`` (sorted) [ns], (k, 3)."""
    start_ns = _stamp_ns(trajectory.header)
    schedule = CommandSchedule(surface, radius, DiskState(*start), start_ns)
    for point in trajectory.points:
        at_ns = start_ns + int(point.time_from_start.sec) * 1_000_000_000 + \
            int(point.time_from_start.nanosec)
        u = list(point.accelerations) or [0.0, 0.0]
        schedule.push(at_ns, float(u[0]), float(u[1]))
    positions, headings = [], []
    for stamp in times_ns:
        schedule.advance(int(stamp))
        positions.append(schedule.state.position)
        headings.append(schedule.state.heading)
    return np.array(positions).reshape(-1, 3), np.array(headings).reshape(-1, 3)


def plan_tracking(bag: Bag, surface: Optional[Surface] = None,
                  namespace: Optional[str] = None) -> PlanTracking:
    """
    Read a run and measure it against its plans.

    Parameters
    ----------
    bag : Bag
        An open bag with ``odom``, ``plan``, ``plan_trajectory`` and ``goal_pose`` (and
        optionally ``ground_truth``, ``disturbance``), the surface and the disk radius in its
        metadata (``rolling-disk record --params-file``).
    surface : Surface, optional
        Overrides the bag's surface.
    namespace : str, optional
        The robot's namespace; found from the odometry topic if omitted.

    Raises
    ------
    BagError
        A topic or the metadata above is missing, or the bag does not read.

    """
    ns = find_namespace(bag, namespace)
    surface = _surface(bag, surface)
    radius = bag.custom_data.get(DISK_RADIUS_KEY)
    if not radius:
        raise BagError(f'{bag.path}: no disk radius in the bag metadata')
    poses = {ODOM: [], TRUTH: []}
    trajectories, paths, goal, pushes = [], [], None, []
    names = (ODOM, TRUTH, PLAN, TRAJECTORY, GOAL, DISTURBANCE)
    topics = {f'{ns}/{name}': name for name in names}
    for topic, _, msg in bag.messages(topics):
        name = topics[topic]
        if name in poses:
            poses[name].append((_stamp_ns(msg.header), *_pose(msg.pose.pose)))
        elif name == TRAJECTORY:
            trajectories.append(msg)
        elif name == PLAN and msg.poses:
            paths.append(msg)
        elif name == GOAL:
            goal = _pose(msg.pose)
        elif name == DISTURBANCE and _stamp_ns(msg.header):
            pushes.append((_stamp_ns(msg.header), _vector(msg.wrench.force)))
    source = TRUTH if poses[TRUTH] else ODOM
    missing = [what for what, have in ((ns + '/' + ODOM, poses[ODOM]),
                                       (ns + '/' + TRAJECTORY, trajectories),
                                       (ns + '/' + PLAN, paths), (ns + '/' + GOAL, goal))
               if not have]
    if missing:
        raise BagError(f'{bag.path}: no {", ".join(missing)} in the bag')
    starts = {_stamp_ns(p.header): p for p in paths}
    plans = sorted(((_stamp_ns(t.header), t, starts[_stamp_ns(t.header)]) for t in trajectories
                    if _stamp_ns(t.header) in starts), key=lambda plan: plan[0])
    if not plans:
        raise BagError(f'{bag.path}: no plan_trajectory with the stamp of a plan')
    start_ns, path = plans[0][0], plans[0][2]
    samples = sorted((s for s in poses[source] if s[0] >= start_ns), key=lambda s: s[0])
    if not samples:
        raise BagError(f"{bag.path}: no {source} after the plan's start")
    stamps = np.array([s[0] for s in samples], dtype=np.int64)
    positions = np.array([s[1] for s in samples])
    headings = np.array([s[2] for s in samples])
    ref_positions, ref_headings = np.empty_like(positions), np.empty_like(headings)
    ends = [plan[0] for plan in plans[1:]] + [stamps[-1] + 1]
    for (begin, trajectory, plan_path), end in zip(plans, ends):
        during = (stamps >= begin) & (stamps < end)
        ref_positions[during], ref_headings[during] = _reference(
            surface, float(radius), trajectory, _pose(plan_path.poses[0].pose), stamps[during])
    times = (stamps - start_ns) / NS_PER_S
    errors = np.array([(t, e.along, e.cross, e.heading) for t, e in zip(times, (
        tracking_error(surface, x, g, xr, gr) for x, g, xr, gr in
        zip(positions, headings, ref_positions, ref_headings)))])
    last = max(poses[source], key=lambda s: s[0])
    return PlanTracking(
        source=source, times=times, positions=positions, headings=headings,
        reference=ref_positions, errors=errors,
        plan_points=np.array([_vector(p.pose.position) for p in path.poses]),
        plan_start_ns=start_ns,
        plan_starts=tuple((plan[0] - start_ns) / NS_PER_S for plan in plans),
        goal_position=goal[0], goal_heading=goal[1],
        final_position_error=float(np.linalg.norm(last[1] - goal[0])),
        final_heading_error=_angle_between(last[2], goal[1]),
        disturbances=tuple(((s - start_ns) / NS_PER_S, f) for s, f in sorted(
            pushes, key=lambda p: p[0])))


def push_spans(tracking: PlanTracking) -> List[Tuple[float, float]]:
    """Return the (start, end) [s since the plan's start] of each non-zero disturbance."""
    spans = []
    events = tracking.disturbances
    for i, (t, force) in enumerate(events):
        if np.any(force != 0.0):
            end = events[i + 1][0] if i + 1 < len(events) else float(tracking.times[-1])
            spans.append((t, end))
    return spans
