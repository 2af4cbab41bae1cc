"""
The one module converting ROS messages to core types and back.

Conventions (documented in docs/simulator.md and docs/planner.md):

- Poses live in the ``odom`` frame; a pose's orientation is the body frame
  (x = heading gamma, y = n x gamma, z = surface normal n), so the goal heading is the
  pose's x axis.
- ``nav_msgs/Odometry`` carries the contact point and that orientation, and the body twist in
  ``base_link``: angular (-r w_r sigma^T N gamma, r w_r gamma^T N gamma, w_s), linear
  (r w_r, 0, 0). Hence w_r = twist.linear.x / r and w_s = twist.angular.z.
- ``geometry_msgs/AccelStamped`` commands: ``accel.angular.y`` = u1 (rolling acceleration about
  the axle, +y), ``accel.angular.z`` = u2 (steering acceleration about the normal), both in
  rad/s^2, frame ``base_link``, ``header.stamp`` = the time the command takes effect
  (0 = on arrival).
- Times are integer nanoseconds (:func:`time_to_ns`, :func:`ns_to_time`).
- Incoming commands are checked once here (:func:`checked_command`: finite, within
  ``max_acceleration``, stamped no further ahead than ``command_horizon``); outgoing states
  too (:func:`odometry_from_state`, :func:`joint_state_from_state` refuse non-finite or absurd
  numbers with ValueError, so a node logs instead of publishing them).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple, Union

from action_msgs.msg import GoalStatus, GoalStatusArray
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import AccelStamped, Pose, PoseStamped
from nav_msgs.msg import Odometry, Path
import numpy as np
from rolling_disk_ros.core.base.limits import check_command, MAX_COORDINATE, MAX_RATE, MotionLimits
from rolling_disk_ros.core.control.schedule import NS_PER_S
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.model.frames import pose_quaternion
from rolling_disk_ros.core.model.kinematics import body_twist
from rolling_disk_ros.core.planning.maneuver import Plan
from rolling_disk_ros.core.robot.contact_dynamics import DynamicState
from rolling_disk_ros.core.surfaces import Surface
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

#: Virtual joint names of ``plan_trajectory``: the wheel's rolling angle and the steering angle.
PLAN_JOINTS = ('roll', 'steer')


def time_to_ns(stamp: Time) -> int:
    """Return a ``builtin_interfaces/Time`` (or Duration) as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def valid_stamp_ns(stamp: Time) -> int:
    """
    Return a received ``builtin_interfaces/Time`` as integer nanoseconds, if it is valid.

    Raises
    ------
    ValueError
        ``nanosec`` not below 1e9: no valid time (the uint32 field can hold up to 4.29e9, and
        stamping an output with such a time would overflow its int32 seconds).

    """
    if not 0 <= int(stamp.nanosec) < NS_PER_S:
        raise ValueError(f'stamp nanosec = {int(stamp.nanosec)} is not below 1e9 (sec '
                         f'{int(stamp.sec)}): not a valid time')
    return time_to_ns(stamp)


def ns_to_time(ns: int) -> Time:
    """Integer nanoseconds (>= 0) as a ``builtin_interfaces/Time``."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def set_time(stamp: Time, ns: int) -> None:
    """Set a ``builtin_interfaces/Time`` to integer nanoseconds (>= 0), in place."""
    stamp.sec, stamp.nanosec = divmod(int(ns), NS_PER_S)


def ns_to_duration(ns: int) -> Duration:
    """Integer nanoseconds (>= 0) as a ``builtin_interfaces/Duration``."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return Duration(sec=sec, nanosec=nanosec)


def _vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _heading_of(x: float, y: float, z: float, w: float) -> np.ndarray:
    """
    Return the x axis of quaternion (x, y, z, w), normalised first, shape (3,).

    The first column of :func:`~rolling_disk_ros.core.model.frames.matrix_from_quaternion`, in
    plain floats (every odometry message passes here).

    Raises
    ------
    ValueError
        If the quaternion is zero or its norm not finite.

    """
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError(f'quaternion {[x, y, z, w]} is zero or not finite')
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return np.array((1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w),
                     2.0 * (x * z - y * w)))


def pose_to_core(pose: Pose) -> Tuple[np.ndarray, np.ndarray]:
    """
    Position [m] and heading (the orientation's x axis, unit) of a ``geometry_msgs/Pose``.

    Raises
    ------
    ValueError
        Non-finite numbers or a zero quaternion.

    """
    p, q = pose.position, pose.orientation
    position = (p.x, p.y, p.z)
    quaternion = (q.x, q.y, q.z, q.w)
    if not all(map(math.isfinite, position + quaternion)):
        raise ValueError(f'pose has non-finite numbers: position {list(position)}, '
                         f'orientation {list(quaternion)}')
    return np.array(position), _heading_of(*quaternion)


def pose_from_core(position: np.ndarray, heading: np.ndarray, normal: np.ndarray) -> Pose:
    """Return a ``geometry_msgs/Pose`` at ``position``, orientation (gamma, n x gamma, n)."""
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = (float(c) for c in position)
    q = pose_quaternion(np.asarray(heading, dtype=float), np.asarray(normal, dtype=float))
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = \
        (float(c) for c in q)
    return pose


def state_from_odometry(msg: Odometry, radius: float) -> DiskState:
    """
    Return the disk state in a ``nav_msgs/Odometry`` (joint angles are not in it: zero).

    Parameters
    ----------
    msg : nav_msgs/Odometry
        Pose of ``base_link`` in ``odom``; twist in ``base_link``.
    radius : float
        Disk radius r [m], to turn the forward speed into w_r.

    Raises
    ------
    ValueError
        Non-finite numbers, a zero quaternion, rates beyond MAX_RATE, or a coordinate beyond
        MAX_COORDINATE (a PlanningError).

    """
    position, heading = pose_to_core(msg.pose.pose)
    if not all(abs(c) <= MAX_COORDINATE for c in position.tolist()):
        raise ValueError(f'odometry position {position.tolist()} is outside the working range '
                         f'(+-{MAX_COORDINATE:g} m)')
    twist = msg.twist.twist
    speed = twist.linear.x
    steering_rate = twist.angular.z
    if not (math.isfinite(speed) and math.isfinite(steering_rate)):
        raise ValueError(f'odometry twist is not finite: linear.x {speed}, '
                         f'angular.z {steering_rate}')
    if not max(abs(speed / radius), abs(steering_rate)) <= MAX_RATE:
        raise ValueError(f'odometry rates w_r = {speed / radius:.6g}, w_s = '
                         f'{steering_rate:.6g} rad/s are beyond {MAX_RATE:g} rad/s')
    return DiskState(position, heading, speed / radius, steering_rate)


def _check_state(state: DiskState) -> None:
    """
    Refuse to publish a state with a non-finite or absurd number.

    Raises
    ------
    ValueError
        A coordinate beyond MAX_COORDINATE, a rate beyond MAX_RATE, anything non-finite.

    """
    # abs(nan) <= bound is false: the bounds refuse NaN too.
    if not (all(abs(c) <= MAX_COORDINATE for c in state.position.tolist())
            and all(math.isfinite(c) for c in state.heading.tolist())
            and abs(state.rolling_rate) <= MAX_RATE and abs(state.steering_rate) <= MAX_RATE
            and math.isfinite(state.roll_angle) and math.isfinite(state.steer_angle)):
        raise ValueError(f'state not published: position {state.position.tolist()}, heading '
                         f'{state.heading.tolist()}, rates {state.rolling_rate!r}, '
                         f'{state.steering_rate!r} rad/s, angles {state.roll_angle!r}, '
                         f'{state.steer_angle!r} rad (allowed: finite, coordinates within '
                         f'+-{MAX_COORDINATE:g} m, rates within {MAX_RATE:g} rad/s)')


def odometry_from_state(surface: Surface, radius: float, state: DiskState, stamp_ns: int,
                        frame_id: str, child_frame_id: str,
                        pose_covariance: Optional[np.ndarray] = None,
                        twist_covariance: Optional[np.ndarray] = None) -> Odometry:
    """
    Return a ``nav_msgs/Odometry`` of the state: contact-point pose, true body twist.

    ``pose_covariance`` and ``twist_covariance`` (row-major 6 x 6, shape (36,), float64, see
    :func:`diagonal_covariance`; zero if None) are in ``frame_id`` and ``child_frame_id``
    respectively, like the pose and the twist themselves (REP 105).

    Raises
    ------
    ValueError
        A non-finite or absurd number in the state or in its twist (nothing to publish).

    """
    _check_state(state)
    msg = Odometry()
    if pose_covariance is not None:
        msg.pose.covariance = pose_covariance
    if twist_covariance is not None:
        msg.twist.covariance = twist_covariance
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose = pose_from_core(state.position, state.heading,
                                   surface.normal(state.position))
    angular, linear = body_twist(surface, radius, state)
    twist = msg.twist.twist
    twist.angular.x, twist.angular.y, twist.angular.z = (float(c) for c in angular)
    twist.linear.x, twist.linear.y, twist.linear.z = (float(c) for c in linear)
    if not np.all(np.isfinite(np.concatenate((angular, linear)))):
        raise ValueError(f'odometry not published: body twist {angular.tolist()}, '
                         f'{linear.tolist()} is not finite')
    return msg


def diagonal_covariance(variances: Sequence[float]) -> np.ndarray:
    """
    Return the row-major 6 x 6 covariance with this diagonal, shape (36,).

    ``variances``: x, y, z [m^2, or m^2/s^2 for a twist], rotations about x, y, z [rad^2, or
    rad^2/s^2].
    """
    return np.diag(np.asarray(variances, dtype=float)).reshape(36)


def joint_state_from_state(state: DiskState, stamp_ns: int,
                           names: Sequence[str]) -> JointState:
    """
    Return a ``sensor_msgs/JointState``: (roll, steer) angles [rad] and rates [rad/s].

    Raises
    ------
    ValueError
        A non-finite or absurd number in the state (nothing to publish).

    """
    _check_state(state)
    return joint_state(state, stamp_ns, names)


def joint_state(state: Union[DiskState, DynamicState], stamp_ns: int,
                names: Sequence[str]) -> JointState:
    """
    Return a ``sensor_msgs/JointState`` of any state with the wheel's and steering's angles.

    (roll_angle, steer_angle) [rad] and (rolling_rate, steering_rate) [rad/s], unchecked (the
    kinematic state: :func:`joint_state_from_state`).
    """
    msg = JointState()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.name = list(names)
    msg.position = [float(state.roll_angle), float(state.steer_angle)]
    msg.velocity = [float(state.rolling_rate), float(state.steering_rate)]
    return msg


def accel_command(u1: float, u2: float, stamp_ns: int, frame_id: str) -> AccelStamped:
    """Return a timed ``geometry_msgs/AccelStamped`` (u1 in angular.y, u2 in angular.z)."""
    msg = AccelStamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.accel.angular.y = float(u1)
    msg.accel.angular.z = float(u2)
    return msg


def checked_command(msg: AccelStamped, now_ns: int, limits: MotionLimits,
                    horizon_ns: int) -> Tuple[int, float, float]:
    """
    (stamp [ns], u1, u2 [rad/s^2]) of a command a node may carry out.

    Parameters
    ----------
    msg : geometry_msgs/AccelStamped
        The command (its frame is the caller's to check).
    now_ns : int
        The node's time [ns].
    limits : MotionLimits
        ``max_acceleration`` bounds |u1| and |u2|.
    horizon_ns : int
        Largest time [ns] the stamp may lie ahead of ``now_ns`` (``command_horizon``).

    Raises
    ------
    ValueError
        A non-finite u1 or u2, one beyond ``max_acceleration``, an invalid stamp or one beyond
        the horizon; the message names the value and the limit.

    """
    u1, u2 = check_command(msg.accel.angular.y, msg.accel.angular.z, limits)
    stamp_ns = valid_stamp_ns(msg.header.stamp)
    if stamp_ns - now_ns > horizon_ns:
        raise ValueError(f'stamped {(stamp_ns - now_ns) / NS_PER_S:.6g} s ahead of now, more '
                         f'than command_horizon = {horizon_ns / NS_PER_S:g} s')
    return stamp_ns, u1, u2


def path_from_samples(surface: Surface, points: np.ndarray, headings: np.ndarray,
                      times: np.ndarray, start_ns: int, frame_id: str) -> Path:
    """Return a ``nav_msgs/Path`` of poses (k, 3) and headings (k, 3), stamped start + times."""
    msg = Path()
    msg.header.stamp = ns_to_time(start_ns)
    msg.header.frame_id = frame_id
    for t, x, gamma in zip(times, points, headings):
        pose = PoseStamped()
        pose.header.stamp = ns_to_time(start_ns + round(float(t) * NS_PER_S))
        pose.header.frame_id = frame_id
        pose.pose = pose_from_core(x, gamma, surface.normal(x))
        msg.poses.append(pose)
    return msg


def joint_trajectory_from_plan(plan: Plan, start_ns: int, frame_id: str) -> JointTrajectory:
    """
    Return the plan as a ``trajectory_msgs/JointTrajectory`` (virtual joints roll, steer).

    One point per input switch (and one at the end): ``time_from_start`` = the switch time,
    positions = rolling and steering angles moved since the start [rad], velocities = rates
    [rad/s], accelerations = the (u1, u2) [rad/s^2] applied from that point on (zero at the
    end). ``header.stamp`` is the plan's start time.
    """
    msg = JointTrajectory()
    msg.header.stamp = ns_to_time(start_ns)
    msg.header.frame_id = frame_id
    msg.joint_names = list(PLAN_JOINTS)
    angles = [0.0, 0.0]
    rates = [0.0, 0.0]
    t = 0.0
    for segment in plan.segments + (None,):
        start = plan.duration if segment is None else segment.start
        # Coast over any gap, then record the switch.
        gap = start - t
        angles = [angles[i] + rates[i] * gap for i in range(2)]
        point = JointTrajectoryPoint()
        point.time_from_start = ns_to_duration(round(start * NS_PER_S))
        point.positions = list(angles)
        point.velocities = list(rates)
        u = (0.0, 0.0) if segment is None else (segment.u1, segment.u2)
        point.accelerations = [float(u[0]), float(u[1])]
        msg.points.append(point)
        if segment is not None:
            d = segment.duration
            angles = [angles[i] + rates[i] * d + 0.5 * u[i] * d * d for i in range(2)]
            rates = [rates[i] + u[i] * d for i in range(2)]
            t = segment.end
    return msg


def goal_status_array(goals: Sequence[Tuple[bytes, int, int]]) -> GoalStatusArray:
    """Return an ``action_msgs/GoalStatusArray`` of (uuid bytes (16), goal stamp [ns], status)."""
    msg = GoalStatusArray()
    for uuid, goal_stamp_ns, status in goals:
        entry = GoalStatus(status=int(status))
        entry.goal_info.goal_id.uuid = list(uuid)
        entry.goal_info.stamp = ns_to_time(goal_stamp_ns)
        msg.status_list.append(entry)
    return msg


def goal_pose(position: Sequence[float], heading: Sequence[float], frame_id: str,
              stamp_ns: int) -> PoseStamped:
    """
    Return a goal ``geometry_msgs/PoseStamped`` whose orientation's x axis is ``heading``.

    Only the x axis carries meaning for the planner; z is the part of the odom z axis (or, for
    a heading along it, of the y axis) orthogonal to the heading.

    Raises
    ------
    ValueError
        A zero heading, or one whose length is not finite.

    """
    h = np.asarray(heading, dtype=float)
    with np.errstate(over='ignore', invalid='ignore'):
        norm = float(np.linalg.norm(h))
    if not (math.isfinite(norm) and norm > 0.0):
        raise ValueError(f'heading {h.tolist()} must be a finite non-zero vector (of finite '
                         'length)')
    h = h / norm
    reference = np.array([0.0, 0.0, 1.0]) if abs(h[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    z = reference - float(reference @ h) * h
    msg = PoseStamped()
    msg.header.stamp = ns_to_time(stamp_ns)
    msg.header.frame_id = frame_id
    msg.pose = pose_from_core(np.asarray(position, dtype=float), h, z / np.linalg.norm(z))
    return msg


class StateMessages:
    """
    The simulator's ``odom``, ``pose`` and ``joint_states``, built once and updated in place.

    What does not change (frames, covariances, joint names) is set once; the pose and twist
    are recomputed only when the state's pose or rates changed (an idle disk costs a stamp).
    ``pose`` shares its header and pose with ``odom``. The messages are the same objects on
    every call: publish them before the next :meth:`update`.
    """

    def __init__(self, surface: Surface, radius: float, frame_id: str, child_frame_id: str,
                 joint_names: Sequence[str], pose_covariance: np.ndarray,
                 twist_covariance: np.ndarray) -> None:
        self._surface = surface
        self._radius = radius
        self.odom = Odometry()
        self.odom.header.frame_id = frame_id
        self.odom.child_frame_id = child_frame_id
        self.odom.pose.covariance = pose_covariance
        self.odom.twist.covariance = twist_covariance
        self.pose = PoseStamped(header=self.odom.header, pose=self.odom.pose.pose)
        self.joints = JointState(name=list(joint_names))
        self._key: Optional[Tuple[float, ...]] = None

    def update(self, state: DiskState, stamp_ns: int) -> None:
        """
        Put ``state`` at ``stamp_ns`` [ns] into the messages (as :func:`odometry_from_state`).

        Raises
        ------
        ValueError
            A non-finite or absurd number in the state or in its twist (the messages are left
            as they were).

        """
        _check_state(state)
        key = (*state.position.tolist(), *state.heading.tolist(), state.rolling_rate,
               state.steering_rate)
        if key != self._key:
            angular, linear = body_twist(self._surface, self._radius, state)
            velocities = (*angular.tolist(), *linear.tolist())
            if not all(map(math.isfinite, velocities)):
                raise ValueError(f'odometry not published: body twist {list(velocities)} is '
                                 'not finite')
            pose = self.odom.pose.pose
            pose.position.x, pose.position.y, pose.position.z = key[:3]
            q = pose_quaternion(state.heading, self._surface.normal(state.position))
            pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = \
                q.tolist()
            twist = self.odom.twist.twist
            twist.angular.x, twist.angular.y, twist.angular.z = velocities[:3]
            twist.linear.x, twist.linear.y, twist.linear.z = velocities[3:]
            self._key = key
        stamp = ns_to_time(stamp_ns)
        self.odom.header.stamp = stamp
        self.joints.header.stamp = stamp
        self.joints.position = [float(state.roll_angle), float(state.steer_angle)]
        self.joints.velocity = [float(state.rolling_rate), float(state.steering_rate)]
