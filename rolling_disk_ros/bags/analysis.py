"""
Metrics of a recorded run: errors against the goal, invariants, torques, adhesion, topics.

:func:`load_run` reads one robot's topics from a bag (one pass, any storage) into arrays;
:func:`compute_metrics` turns them into a JSON-ready dict. Messages arrive as ``rosbags``
objects, not rclpy ones, so the field access here mirrors, for reading only, the conventions
of :mod:`rolling_disk_ros.ros.conversions`: odometry pose = contact point and body frame
(x = gamma, y = sigma, z = n), twist in ``base_link`` with linear.x = r w_r and angular.z = w_s;
``cmd_accel`` accel.angular.y = u1, accel.angular.z = u2, stamped with the time each applies.

Times: a message with a non-zero header stamp is placed at its stamp, others at their receive
time mapped onto the stamp clock by a line fitted to the odometry's (receive, stamp) pairs
(slope 1 in real time, the real-time factor when the nodes ran on sim time).
Time zero is the first command's stamp (the start of the maneuver), else the first odometry.
"""

from dataclasses import dataclass, field
import math
from typing import Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from rolling_disk_ros.bags.contact import contact_data, contact_sample, ContactData
from rolling_disk_ros.bags.reader import Bag, BagError
from rolling_disk_ros.bags.surface_json import (CUSTOM_DATA_KEY, surface_from_json,
                                                SURFACE_TOPIC)
from rolling_disk_ros.core.dynamics import invariant_residuals
from rolling_disk_ros.core.errors import InvalidParameterError
from rolling_disk_ros.core.frames import matrix_from_quaternion
from rolling_disk_ros.core.surfaces import Surface
from rolling_disk_ros.core.units import NS_PER_S

#: Relative topic names read, keyed by what they hold.
TOPICS = {
    'odom': 'odom', 'joint_states': 'joint_states', 'cmd_accel': 'cmd_accel',
    'goal_pose': 'goal_pose', 'plan': 'plan', 'torques': 'effort_controller/commands',
    'surface': SURFACE_TOPIC,
}
#: Key of the disk radius [m] in a bag's custom_data (written by ``rolling-disk record``).
DISK_RADIUS_KEY = 'rolling_disk_ros.disk_radius'
#: Default names of the torque entries of effort_controller/commands, in order.
DEFAULT_JOINTS = ('roll_joint', 'steer_joint')
#: Words in a topic or diagnostic key marking a magnet quantity or the adhesion margin.
MAGNET_WORD = 'magnet'
MARGIN_WORD = 'margin'
#: Units of the scalar magnet and margin series, by the last part of their topic or key.
UNITS = {'current': 'A', 'force': 'N', 'margin': '1'}


@dataclass
class Series:
    """Samples of a quantity: times [s from the run's start] and values, shape (k,) or (k, m)."""

    times: np.ndarray
    values: np.ndarray
    unit: str = ''

    def __len__(self) -> int:
        """Return the number of samples."""
        return len(self.times)


@dataclass
class RunData:
    """
    One robot's recorded run, as arrays.

    Attributes
    ----------
    positions, headings, sigmas, normals : ndarray, shape (k, 3)
        Odometry contact points [m] and body axes x, y, z at ``odom_times`` [s].
    speeds, steering_rates : ndarray, shape (k,)
        r w_r [m/s] and w_s [rad/s] from the odometry twist.
    rolling_rate, steering_rate : Series or None
        w_r, w_s [rad/s] from joint_states (roll and steer joint velocities).
    inputs : Series or None
        (u1, u2) [rad/s^2], shape (k, 2), each from its stamp.
    goal : tuple of ndarray or None
        Position [m] and unit heading of the last goal pose.
    plan_points : ndarray, shape (k, 3)
        Contact path of the last plan [m] (may be empty).
    torques : Series or None
        Joint torques [N m] in ``torque_names`` order.
    magnet : dict of str to Series
        Magnet quantities by topic or diagnostic key (force [N], current [A], ...).
    margins : dict of str to Series
        Adhesion margins by topic or diagnostic key.
    surface : Surface or None
        Where the run took place (from the bag or the caller).
    topics : dict
        Per-topic statistics: type, count, rate [Hz], largest gap [s] (receive times).
    contact : ContactData or None
        The dynamic simulator's contact mode, forces and slip speed over time.

    """

    namespace: str
    odom_times: np.ndarray
    positions: np.ndarray
    headings: np.ndarray
    sigmas: np.ndarray
    normals: np.ndarray
    speeds: np.ndarray
    steering_rates: np.ndarray
    rolling_rate: Optional[Series] = None
    steering_rate: Optional[Series] = None
    inputs: Optional[Series] = None
    goal: Optional[Tuple[np.ndarray, np.ndarray]] = None
    plan_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    torques: Optional[Series] = None
    torque_names: Tuple[str, ...] = DEFAULT_JOINTS
    magnet: Dict[str, Series] = field(default_factory=dict)
    margins: Dict[str, Series] = field(default_factory=dict)
    surface: Optional[Surface] = None
    surface_source: str = ''
    disk_radius: Optional[float] = None
    topics: Dict[str, dict] = field(default_factory=dict)
    contact: Optional[ContactData] = None


def _vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _stamp_ns(header) -> Optional[int]:
    """Header stamp [ns]; None for a zero stamp (unstamped, or 'on arrival' for commands)."""
    stamp = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return stamp or None


def _stream_stamps(items: List[Tuple[Optional[int], int, object]]
                   ) -> List[Tuple[Optional[int], int, object]]:
    """Stamps of a stream (odom, joint_states): a zero stamp is sim time 0 if others are set."""
    if any(s is not None for s, _, _ in items):
        return [(0 if s is None else s, r, m) for s, r, m in items]
    return items


def find_namespace(bag: Bag, namespace: Optional[str] = None) -> str:
    """
    Return the robot's namespace in the bag: the prefix of its single ``.../odom`` topic.

    Raises
    ------
    BagError
        If the bag has no odometry, or several robots and no ``namespace`` was given.

    """
    if namespace is not None:
        namespace = '/' + namespace.strip('/')
        return '' if namespace == '/' else namespace
    odoms = sorted(name for name, info in bag.topics.items()
                   if name.rsplit('/', 1)[-1] == 'odom' and info.msgtype.endswith('/Odometry'))
    if not odoms:
        raise BagError(f'{bag.path}: no nav_msgs/Odometry topic named .../odom in the bag')
    if len(odoms) > 1:
        raise BagError(f'{bag.path}: several robots ({", ".join(odoms)}); choose --namespace')
    return odoms[0][:-len('/odom')]


def _topic_statistics(receive_ns: Dict[str, List[int]], bag: Bag) -> Dict[str, dict]:
    stats = {}
    for name, info in sorted(bag.topics.items()):
        stamps = np.sort(np.asarray(receive_ns.get(name, []), dtype=np.int64))
        entry = {'type': info.msgtype, 'count': int(len(stamps)), 'rate_hz': None,
                 'largest_gap_s': None}
        if len(stamps) >= 2:
            span = (stamps[-1] - stamps[0]) / NS_PER_S
            entry['rate_hz'] = (len(stamps) - 1) / span if span > 0.0 else None
            entry['largest_gap_s'] = float(np.max(np.diff(stamps))) / NS_PER_S
        stats[name] = entry
    return stats


def _diagnostic_values(message) -> List[Tuple[str, float]]:
    values = []
    for status in message.status:
        for item in status.values:
            if MARGIN_WORD in item.key.lower():
                try:
                    number = float(item.value.split()[0])
                except (ValueError, IndexError):
                    continue
                if math.isfinite(number):
                    values.append((f'{status.name}: {item.key}', number))
    return values


def _scalar(message) -> Optional[Tuple[Optional[int], float]]:
    """(stamp [ns] or None, value) of a std_msgs/Float* or of a magnet WrenchStamped (F = -f.z)."""
    wrench = getattr(message, 'wrench', None)
    if wrench is not None:
        return _stamp_ns(message.header), -float(wrench.force.z)
    data = getattr(message, 'data', None)
    if isinstance(data, (float, int)) and not isinstance(data, bool):
        return None, float(data)
    return None


def _unit(label: str) -> str:
    last = label.lower().replace(':', '/').rsplit('/', 1)[-1].strip()
    return next((unit for word, unit in UNITS.items() if word in last), '')


def _resolve_surface(bag: Bag, from_topic: Optional[str],
                     given: Optional[Surface]) -> Tuple[Optional[Surface], str]:
    if given is not None:
        return given, 'command line'
    candidates = ((from_topic, f'topic {SURFACE_TOPIC}'),
                  (bag.custom_data.get(CUSTOM_DATA_KEY), 'bag metadata'))
    for text, source in candidates:
        if text:
            try:
                return surface_from_json(text), source
            except InvalidParameterError as exc:
                raise BagError(f'{bag.path}: bad surface description in {source}: {exc}') from None
    return None, ''


def load_run(bag: Bag, surface: Optional[Surface] = None, namespace: Optional[str] = None,
             progress: Optional[Callable[[int, int], None]] = None) -> RunData:
    """
    Read one robot's run from an open bag.

    Parameters
    ----------
    bag : Bag
        An open bag (:func:`rolling_disk_ros.bags.reader.open_bag`).
    surface : Surface, optional
        Overrides the surface recorded in the bag.
    namespace : str, optional
        The robot's namespace; found from the odometry topic if omitted.
    progress : callable, optional
        ``progress(done, total)`` while reading.

    Raises
    ------
    BagError
        Unreadable bag, no odometry, several robots, or an invalid recorded surface.

    """
    ns = find_namespace(bag, namespace)
    names = {key: f'{ns}/{rel}' for key, rel in TOPICS.items()}
    by_name = {name: key for key, name in names.items()}
    extra = {name for name, info in bag.topics.items()
             if name.startswith(ns + '/') and (MAGNET_WORD in name or MARGIN_WORD in name)
             and (info.msgtype.startswith('std_msgs/msg/Float')
                  or info.msgtype == 'geometry_msgs/msg/WrenchStamped')}
    diagnostics = {name for name, info in bag.topics.items()
                   if info.msgtype == 'diagnostic_msgs/msg/DiagnosticArray'}
    receive: Dict[str, List[int]] = {}
    odom: List[Tuple[Optional[int], int, object]] = []
    joints: List[Tuple[Optional[int], int, object]] = []
    commands: List[Tuple[Optional[int], int, object]] = []
    torques: List[Tuple[int, List[float]]] = []
    scalars: Dict[str, List[Tuple[Optional[int], int, float]]] = {}
    contacts: List[Tuple[Optional[int], int, Tuple[int, Dict[str, float]]]] = []
    goal = None
    plan = None
    surface_text = None
    decoded = set(by_name) | extra | diagnostics
    for connection, stamp, data in bag.raw_messages(progress=progress):
        topic = connection.topic
        receive.setdefault(topic, []).append(stamp)
        if topic not in decoded or not bag.can_decode(connection.msgtype):
            continue
        message = bag.decode(data, connection.msgtype, topic)
        key = by_name.get(topic)
        if key == 'odom':
            odom.append((_stamp_ns(message.header), stamp, message))
        elif key == 'joint_states':
            joints.append((_stamp_ns(message.header), stamp, message))
        elif key == 'cmd_accel':
            commands.append((_stamp_ns(message.header), stamp, message))
        elif key == 'goal_pose':
            goal = message
        elif key == 'plan':
            plan = message
        elif key == 'torques':
            torques.append((stamp, list(message.data)))
        elif key == 'surface':
            surface_text = message.data
        elif topic in diagnostics:
            for label, value in _diagnostic_values(message):
                scalars.setdefault(label, []).append((_stamp_ns(message.header), stamp, value))
            sample = contact_sample(message)
            if sample is not None:
                contacts.append((_stamp_ns(message.header), stamp, sample))
        elif topic in extra:
            sample = _scalar(message)
            if sample is not None:
                scalars.setdefault(topic, []).append((sample[0], stamp, sample[1]))
    if not odom:
        raise BagError(f'{bag.path}: no messages on {names["odom"]}')
    odom = _stream_stamps(odom)
    joints = _stream_stamps(joints)
    to_stamp_clock = _receive_to_stamp_clock(odom)

    def to_clock(stamp_ns: Optional[int], receive_ns: int) -> float:
        return stamp_ns if stamp_ns is not None else to_stamp_clock(receive_ns)

    odom.sort(key=lambda item: (to_clock(item[0], item[1]), item[1]))

    commands.sort(key=lambda item: to_clock(item[0], item[1]))
    origin = (to_clock(*commands[0][:2]) if commands else to_clock(*odom[0][:2]))

    def seconds(stamp_ns: Optional[int], receive_ns: int) -> float:
        return (to_clock(stamp_ns, receive_ns) - origin) / NS_PER_S

    frames = np.array([matrix_from_quaternion(np.array(
        [m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
         m.pose.pose.orientation.w])) for _, _, m in odom])
    run = RunData(
        namespace=ns or '/',
        odom_times=np.array([seconds(s, r) for s, r, _ in odom]),
        positions=np.array([_vector(m.pose.pose.position) for _, _, m in odom]),
        headings=frames[:, :, 0], sigmas=frames[:, :, 1], normals=frames[:, :, 2],
        speeds=np.array([m.twist.twist.linear.x for _, _, m in odom], dtype=float),
        steering_rates=np.array([m.twist.twist.angular.z for _, _, m in odom], dtype=float))
    _add_joint_rates(run, joints, seconds)
    if commands:
        run.inputs = Series(np.array([seconds(s, r) for s, r, _ in commands]),
                            np.array([[m.accel.angular.y, m.accel.angular.z]
                                      for _, _, m in commands], dtype=float), 'rad/s^2')
    if goal is not None:
        q = goal.pose.orientation
        run.goal = (_vector(goal.pose.position),
                    matrix_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[:, 0])
    if plan is not None and plan.poses:
        run.plan_points = np.array([_vector(p.pose.position) for p in plan.poses])
    if torques:
        torques.sort(key=lambda item: item[0])
        width = max(len(values) for _, values in torques)
        run.torques = Series(
            np.array([seconds(None, r) for r, _ in torques]),
            np.array([values + [math.nan] * (width - len(values)) for _, values in torques]),
            'N m')
        run.torque_names = tuple(DEFAULT_JOINTS[i] if i < len(DEFAULT_JOINTS) else f'joint {i}'
                                 for i in range(width))
    for label, samples in sorted(scalars.items()):
        samples.sort(key=lambda item: to_clock(item[0], item[1]))
        series = Series(np.array([seconds(s, r) for s, r, _ in samples]),
                        np.array([v for _, _, v in samples]), _unit(label))
        (run.margins if MARGIN_WORD in label.lower() else run.magnet)[label] = series
    run.contact = contact_data([seconds(s, r) for s, r, _ in contacts],
                               [sample for _, _, sample in contacts])
    run.surface, run.surface_source = _resolve_surface(bag, surface_text, surface)
    radius = bag.custom_data.get(DISK_RADIUS_KEY)
    run.disk_radius = float(radius) if radius else None
    run.topics = _topic_statistics(receive, bag)
    return run


def _receive_to_stamp_clock(odom: Sequence[Tuple[Optional[int], int, object]]
                            ) -> Callable[[int], float]:
    """
    Map receive times onto the stamp clock: a line fitted to the odometry's (receive, stamp).

    The slope is 1 when recorder and nodes share a clock, the real-time factor when the nodes
    run on sim time and the recorder on the system clock; fewer than two distinct stamps give
    the identity shifted by the median offset.
    """
    pairs = np.array([(r, s) for s, r, _ in odom if s is not None],
                     dtype=np.int64).reshape(-1, 2)
    if len(pairs) >= 2 and np.ptp(pairs[:, 0]) > 0 and np.ptp(pairs[:, 1]) > 0:
        receive0, stamp0 = pairs[0]
        slope, intercept = np.polyfit((pairs[:, 0] - receive0) / NS_PER_S,
                                      (pairs[:, 1] - stamp0) / NS_PER_S, 1)
        return lambda receive_ns: stamp0 + NS_PER_S * (
            intercept + slope * (receive_ns - receive0) / NS_PER_S)
    offset = float(np.median(pairs[:, 0] - pairs[:, 1])) if len(pairs) else 0.0
    return lambda receive_ns: receive_ns - offset


def _add_joint_rates(run: RunData, joints: Sequence[Tuple[Optional[int], int, object]],
                     seconds: Callable[[Optional[int], int], float]) -> None:
    """Take w_r and w_s from joint_states: joints named ``*roll*`` and ``*steer*``."""
    if not joints:
        return
    names = [n.lower() for n in joints[-1][2].name]
    roll = next((i for i, n in enumerate(names) if 'roll' in n), None)
    steer = next((i for i, n in enumerate(names) if 'steer' in n), None)
    usable = [(s, r, m) for s, r, m in joints if len(m.velocity) == len(names)]
    if not usable:
        return
    times = np.array([seconds(s, r) for s, r, _ in usable])
    velocity = np.array([list(m.velocity) for _, _, m in usable], dtype=float)
    order = np.argsort(times, kind='stable')
    if roll is not None:
        run.rolling_rate = Series(times[order], velocity[order, roll], 'rad/s')
    if steer is not None:
        run.steering_rate = Series(times[order], velocity[order, steer], 'rad/s')


def _angle_between(a: np.ndarray, b: np.ndarray) -> float:
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))


def _finite_or_none(value: float) -> Optional[float]:
    return float(value) if value is not None and math.isfinite(value) else None


def compute_metrics(run: RunData) -> Dict[str, object]:
    """
    Metrics of a run as plain JSON values (None where the bag lacks the data).

    Keys: ``namespace``, ``surface`` (+ ``surface_source``), ``duration_s``, ``goal``,
    ``final`` (time, position, heading, speed, steering rate of the last odometry),
    ``position_error_m`` and ``heading_error_rad`` / ``_deg`` (last odometry against the last
    goal pose: distance, and angle between the headings), ``residuals`` (largest distance from
    the surface [m], | |gamma| - 1 |, |gamma . n(x)|, and the angle between the body z axis
    and n(x) [rad], over every recorded pose), ``peak_torques`` [N m] by joint,
    ``peak_magnet`` by quantity, ``min_adhesion_margin``, ``topics`` (count, rate [Hz],
    largest gap [s] per topic), ``contact_events`` (time [s], mode of every change of the
    dynamic simulator's contact mode; None without one) and ``slip_events`` (how many start a
    slip).
    """
    final_heading = run.headings[-1]
    metrics: Dict[str, object] = {
        'namespace': run.namespace,
        'surface': run.surface.describe() if run.surface is not None else None,
        'surface_source': run.surface_source or None,
        'duration_s': float(run.odom_times[-1] - min(run.odom_times[0], 0.0)),
        'odometry_samples': int(len(run.odom_times)),
        'final': {
            'time_s': float(run.odom_times[-1]),
            'position': run.positions[-1].tolist(),
            'heading': final_heading.tolist(),
            'speed_m_s': float(run.speeds[-1]),
            'steering_rate_rad_s': float(run.steering_rates[-1]),
        },
        'goal': None, 'position_error_m': None, 'heading_error_rad': None,
        'heading_error_deg': None, 'residuals': None,
    }
    if run.goal is not None:
        goal_position, goal_heading = run.goal
        heading_error = _angle_between(final_heading, goal_heading)
        metrics.update({
            'goal': {'position': goal_position.tolist(), 'heading': goal_heading.tolist()},
            'position_error_m': float(np.linalg.norm(run.positions[-1] - goal_position)),
            'heading_error_rad': heading_error,
            'heading_error_deg': math.degrees(heading_error),
        })
    if run.surface is not None:
        distance, norm, tangency = invariant_residuals(run.surface, run.positions, run.headings)
        normals = run.surface.normal(run.positions)
        cosines = np.clip(np.einsum('ij,ij->i', run.normals, normals), -1.0, 1.0)
        metrics['residuals'] = {
            'max_distance_m': float(np.max(distance)),
            'max_heading_norm': float(np.max(norm)),
            'max_heading_normal': float(np.max(tangency)),
            'max_frame_normal_angle_rad': float(np.max(np.arccos(cosines))),
        }
    metrics['peak_torques'] = {} if run.torques is None else {
        name: _finite_or_none(np.nanmax(np.abs(run.torques.values[:, i])))
        for i, name in enumerate(run.torque_names)}
    metrics['peak_magnet'] = {label: float(np.max(np.abs(series.values)))
                              for label, series in run.magnet.items()}
    margins = [float(np.min(series.values)) for series in run.margins.values()]
    metrics['min_adhesion_margin'] = min(margins) if margins else None
    metrics['topics'] = run.topics
    events = None if run.contact is None else run.contact.events()
    metrics['contact_events'] = events
    metrics['slip_events'] = None if events is None else \
        sum(1 for event in events if event['mode'] == 'slip')
    return metrics
