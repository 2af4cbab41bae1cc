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
from typing import Callable, Dict, List, Optional, Sequence, Set, Tuple

import numpy as np

from rolling_disk_ros.bags.contact import contact_data, contact_sample, ContactData
from rolling_disk_ros.bags.reader import Bag, BagError
from rolling_disk_ros.bags.surface_json import (CUSTOM_DATA_KEY, surface_from_json,
                                                SURFACE_TOPIC)
from rolling_disk_ros.core.base.errors import InvalidParameterError
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.model.dynamics import invariant_residuals
from rolling_disk_ros.core.model.frames import matrix_from_quaternion
from rolling_disk_ros.core.surfaces import Surface

#: Relative topic names read, keyed by what they hold.
TOPICS = {
    'odom': 'odom', 'joint_states': 'joint_states', 'cmd_accel': 'cmd_accel',
    'goal_pose': 'goal_pose', 'plan': 'plan', 'torques': 'effort_controller/commands',
    'surface': SURFACE_TOPIC, 'tracking_error': 'tracking_error', 'ground_truth': 'ground_truth',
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


#: A stamped sample as read: (header stamp [ns] or None, receive time [ns], message or value).
Sample = Tuple[Optional[int], int, object]
#: Seconds from the run's start of a sample, from its (stamp or None, receive time) [ns].
Seconds = Callable[[Optional[int], int], float]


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
    tracking_errors : Series or None
        The planner's ``tracking_error`` (feedback mode): along, cross [m], heading [rad].
    true_final : (position, heading) or None
        The last ``ground_truth`` pose (the simulator's true state under odometry noise).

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
    tracking_errors: Optional[Series] = None
    true_final: Optional[Tuple[np.ndarray, np.ndarray]] = None


def _vector(v) -> np.ndarray:
    return np.array([v.x, v.y, v.z], dtype=float)


def _stamp_ns(header) -> Optional[int]:
    """Header stamp [ns]; None for a zero stamp (unstamped, or 'on arrival' for commands)."""
    stamp = int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)
    return stamp or None


def _stream_stamps(items: List[Sample]) -> List[Sample]:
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


@dataclass
class _Collected:
    """What one pass over the bag gathers, before the times are known."""

    receive: Dict[str, List[int]] = field(default_factory=dict)
    odom: List[Sample] = field(default_factory=list)
    joints: List[Sample] = field(default_factory=list)
    commands: List[Sample] = field(default_factory=list)
    torques: List[Tuple[int, List[float]]] = field(default_factory=list)
    scalars: Dict[str, List[Sample]] = field(default_factory=dict)
    contacts: List[Tuple[Optional[int], int, Tuple[int, Dict[str, float]]]] = \
        field(default_factory=list)
    goal: object = None
    plan: object = None
    surface_text: Optional[str] = None
    tracking: List[Sample] = field(default_factory=list)
    truth: object = None


def _scalar_topics(bag: Bag, ns: str) -> Set[str]:
    """Return the robot's magnet and margin topics: std_msgs/Float* or WrenchStamped."""
    return {name for name, info in bag.topics.items()
            if name.startswith(ns + '/') and (MAGNET_WORD in name or MARGIN_WORD in name)
            and (info.msgtype.startswith('std_msgs/msg/Float')
                 or info.msgtype == 'geometry_msgs/msg/WrenchStamped')}


def _diagnostic_topics(bag: Bag) -> Set[str]:
    return {name for name, info in bag.topics.items()
            if info.msgtype == 'diagnostic_msgs/msg/DiagnosticArray'}


def _take(data: _Collected, key: Optional[str], topic: str, stamp: int, message,
          diagnostics: Set[str]) -> None:
    """File one decoded message under what it holds (``key``, a TOPICS key, or its topic)."""
    if key in ('odom', 'joint_states', 'cmd_accel'):
        lists = {'odom': data.odom, 'joint_states': data.joints, 'cmd_accel': data.commands}
        lists[key].append((_stamp_ns(message.header), stamp, message))
    elif key == 'goal_pose':
        data.goal = message
    elif key == 'plan':
        data.plan = message
    elif key == 'tracking_error':
        data.tracking.append((_stamp_ns(message.header), stamp, message))
    elif key == 'ground_truth':
        data.truth = message
    elif key == 'torques':
        data.torques.append((stamp, list(message.data)))
    elif key == 'surface':
        data.surface_text = message.data
    elif topic in diagnostics:
        for label, value in _diagnostic_values(message):
            data.scalars.setdefault(label, []).append((_stamp_ns(message.header), stamp, value))
        contact = contact_sample(message)
        if contact is not None:
            data.contacts.append((_stamp_ns(message.header), stamp, contact))
    else:
        sample = _scalar(message)
        if sample is not None:
            data.scalars.setdefault(topic, []).append((sample[0], stamp, sample[1]))


def _collect(bag: Bag, ns: str, progress: Optional[Callable[[int, int], None]]) -> _Collected:
    """Read the bag once: receive times of every topic, the robot's messages decoded."""
    by_name = {f'{ns}/{rel}': key for key, rel in TOPICS.items()}
    diagnostics = _diagnostic_topics(bag)
    decoded = set(by_name) | _scalar_topics(bag, ns) | diagnostics
    data = _Collected()
    for connection, stamp, raw in bag.raw_messages(progress=progress):
        topic = connection.topic
        data.receive.setdefault(topic, []).append(stamp)
        if topic in decoded and bag.can_decode(connection.msgtype):
            message = bag.decode(raw, connection.msgtype, topic)
            _take(data, by_name.get(topic), topic, stamp, message, diagnostics)
    return data


def _time_base(odom: List[Sample], commands: List[Sample]) -> Tuple[Callable, Seconds]:
    """
    Return ``(to_clock, seconds)``: a sample's time on the stamp clock [ns], and in s from t = 0.

    t = 0 is the first command's time, else the first odometry's.
    """
    to_stamp_clock = _receive_to_stamp_clock(odom)

    def to_clock(stamp_ns: Optional[int], receive_ns: int) -> float:
        return stamp_ns if stamp_ns is not None else to_stamp_clock(receive_ns)

    first = min(commands, key=lambda item: to_clock(item[0], item[1])) if commands else odom[0]
    origin = to_clock(first[0], first[1])

    def seconds(stamp_ns: Optional[int], receive_ns: int) -> float:
        return (to_clock(stamp_ns, receive_ns) - origin) / NS_PER_S
    return to_clock, seconds


def _odometry_run(ns: str, odom: List[Sample], seconds: Seconds) -> RunData:
    """Return the run with its odometry arrays (samples in time order)."""
    frames = np.array([matrix_from_quaternion(np.array(
        [m.pose.pose.orientation.x, m.pose.pose.orientation.y, m.pose.pose.orientation.z,
         m.pose.pose.orientation.w])) for _, _, m in odom])
    return RunData(
        namespace=ns or '/',
        odom_times=np.array([seconds(s, r) for s, r, _ in odom]),
        positions=np.array([_vector(m.pose.pose.position) for _, _, m in odom]),
        headings=frames[:, :, 0], sigmas=frames[:, :, 1], normals=frames[:, :, 2],
        speeds=np.array([m.twist.twist.linear.x for _, _, m in odom], dtype=float),
        steering_rates=np.array([m.twist.twist.angular.z for _, _, m in odom], dtype=float))


def _add_inputs(run: RunData, commands: List[Sample], seconds: Seconds) -> None:
    """Add (u1, u2) from cmd_accel, each at its stamp (the commands come sorted by time)."""
    if commands:
        run.inputs = Series(np.array([seconds(s, r) for s, r, _ in commands]),
                            np.array([[m.accel.angular.y, m.accel.angular.z]
                                      for _, _, m in commands], dtype=float), 'rad/s^2')


def _add_goal_and_plan(run: RunData, goal, plan) -> None:
    """Add the last goal pose (position, heading = its x axis) and the last plan's path."""
    if goal is not None:
        q = goal.pose.orientation
        run.goal = (_vector(goal.pose.position),
                    matrix_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[:, 0])
    if plan is not None and plan.poses:
        run.plan_points = np.array([_vector(p.pose.position) for p in plan.poses])


def _add_torques(run: RunData, torques: List[Tuple[int, List[float]]],
                 seconds: Seconds) -> None:
    """Add effort_controller/commands at their receive times, rows NaN-padded to one width."""
    if not torques:
        return
    torques = sorted(torques, key=lambda item: item[0])
    width = max(len(values) for _, values in torques)
    run.torques = Series(
        np.array([seconds(None, r) for r, _ in torques]),
        np.array([values + [math.nan] * (width - len(values)) for _, values in torques]),
        'N m')
    run.torque_names = tuple(DEFAULT_JOINTS[i] if i < len(DEFAULT_JOINTS) else f'joint {i}'
                             for i in range(width))


def _add_scalars(run: RunData, scalars: Dict[str, List[Sample]], to_clock: Callable,
                 seconds: Seconds) -> None:
    """Add the magnet quantities and adhesion margins, by topic or diagnostic key."""
    for label, samples in sorted(scalars.items()):
        samples = sorted(samples, key=lambda item: to_clock(item[0], item[1]))
        series = Series(np.array([seconds(s, r) for s, r, _ in samples]),
                        np.array([v for _, _, v in samples]), _unit(label))
        (run.margins if MARGIN_WORD in label.lower() else run.magnet)[label] = series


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
    data = _collect(bag, ns, progress)
    if not data.odom:
        raise BagError(f'{bag.path}: no messages on {ns}/{TOPICS["odom"]}')
    odom = _stream_stamps(data.odom)
    to_clock, seconds = _time_base(odom, data.commands)
    odom.sort(key=lambda item: (to_clock(item[0], item[1]), item[1]))
    run = _odometry_run(ns, odom, seconds)
    _add_joint_rates(run, _stream_stamps(data.joints), seconds)
    _add_inputs(run, sorted(data.commands, key=lambda item: to_clock(item[0], item[1])),
                seconds)
    _add_goal_and_plan(run, data.goal, data.plan)
    _add_torques(run, data.torques, seconds)
    _add_scalars(run, data.scalars, to_clock, seconds)
    if data.tracking:
        tracking = sorted(data.tracking, key=lambda item: to_clock(item[0], item[1]))
        run.tracking_errors = Series(
            np.array([seconds(s, r) for s, r, _ in tracking]),
            np.array([[m.vector.x, m.vector.y, m.vector.z] for _, _, m in tracking]), 'm, rad')
    if data.truth is not None:
        q = data.truth.pose.pose.orientation
        run.true_final = (_vector(data.truth.pose.pose.position),
                          matrix_from_quaternion(np.array([q.x, q.y, q.z, q.w]))[:, 0])
    run.contact = contact_data([seconds(s, r) for s, r, _ in data.contacts],
                               [contact for _, _, contact in data.contacts])
    run.surface, run.surface_source = _resolve_surface(bag, data.surface_text, surface)
    radius = bag.custom_data.get(DISK_RADIUS_KEY)
    run.disk_radius = float(radius) if radius else None
    run.topics = _topic_statistics(data.receive, bag)
    return run


def _receive_to_stamp_clock(odom: Sequence[Sample]) -> Callable[[int], float]:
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


def _add_joint_rates(run: RunData, joints: Sequence[Sample], seconds: Seconds) -> None:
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
    dynamic simulator's contact mode; None without one), ``slip_events`` (how many start a
    slip), ``tracking_error`` (from a recorded ``tracking_error``: ``max_position_m``,
    ``max_heading_rad``, ``final`` along / cross [m] and heading [rad]; None without one) and
    ``true_position_error_m`` / ``true_heading_error_rad`` (the last ``ground_truth`` against the
    goal; None without both).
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
    metrics['tracking_error'] = None
    if run.tracking_errors is not None:
        values = run.tracking_errors.values
        metrics['tracking_error'] = {
            'samples': int(len(values)),
            'max_position_m': float(np.max(np.hypot(values[:, 0], values[:, 1]))),
            'max_heading_rad': float(np.max(np.abs(values[:, 2]))),
            'final': {'along_m': float(values[-1, 0]), 'cross_m': float(values[-1, 1]),
                      'heading_rad': float(values[-1, 2])}}
    metrics['true_position_error_m'] = metrics['true_heading_error_rad'] = None
    if run.true_final is not None and run.goal is not None:
        metrics['true_position_error_m'] = float(np.linalg.norm(run.true_final[0] - run.goal[0]))
        metrics['true_heading_error_rad'] = _angle_between(run.true_final[1], run.goal[1])
    metrics['slip_events'] = None if events is None else \
        sum(1 for event in events if event['mode'] == 'slip')
    return metrics
