"""
What RViz and Foxglove see, over real DDS.

/tf, the markers, the odometry conventions, and the shipped RViz config against the topics
and QoS the nodes really offer.

Without a ROS 2 install, tf2_msgs is the stand-in built by test/tf2_msgs_stub.py (fixture
``tf2_msgs_prefix``); its type hash is checked against rosbags' ROS 2 Jazzy type store, an
independent source. Expected values are computed here: the disk centre x + r n and axle
n x gamma from the odometry, the surface's phi and projection (the surface rebuilt from the
config file), the velocity in odom from successive odometry positions.
"""

import math
import os

from graph_probe import NS, Probe, quaternion_x_axis, quaternion_z_axis, refusal_line, \
    stamp_ns
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from rolling_disk_ros.bags.surface_json import surface_from_parameters
from rolling_disk_ros.config_files import read_parameters
import yaml

pytestmark = pytest.mark.ros

CONFIG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'config')
RVIZ_CONFIG = os.path.join(CONFIG, 'rolling_disk.rviz')
#: Vertices of the surface marker lie on the surface to this [m] (and |phi| below it, for
#: the unit-scaled phi of the sphere used here).
ON_SURFACE = 1e-9
#: Marker and TF numbers are copies of odometry doubles: equal to round-off.
EXACT = 1e-12
#: Finite-difference velocity against the twist (odometry 10 ms apart, u1 = 2 rad/s^2).
VELOCITY_TOLERANCE = 2e-2
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def vector(v):
    """Return a geometry_msgs Point or Vector3 as an array."""
    return np.array([v.x, v.y, v.z])


def follow(probe, kind, topic, qos=RELIABLE):
    """Subscribe the probe's node to ``topic``; return the list the messages go to."""
    received = []
    probe.node.create_subscription(kind, topic, received.append, qos)
    return received


def test_tf_matches_odometry_with_prefixed_frames(start_executable, tf_env,
                                                  tf2_msgs_prefix):
    from nav_msgs.msg import Odometry
    from rosbags.typesys import get_typestore, Stores
    from tf2_msgs.msg import TFMessage
    pose_var = [1e-6, 2e-6, 3e-6, 4e-6, 5e-6, 6e-6]
    twist_var = [1e-4, 0.0, 0.0, 0.0, 0.0, 2e-4]
    probe = Probe(namespace='robot1', topics=())
    try:
        tfs = follow(probe, TFMessage, '/tf')
        odoms = follow(probe, Odometry, 'odom')
        simulator = start_executable(
            'simulator', '--ros-args', '-r', '__ns:=/robot1',
            '-p', 'odom_frame_id:=robot1/odom', '-p', 'base_frame_id:=robot1/base_link',
            '-p', f'pose_covariance_diagonal:={pose_var}',
            '-p', f'twist_covariance_diagonal:={twist_var}', '-p', 'cmd_timeout:=0.0',
            env=tf_env)
        probe.watch(simulator)
        probe.spin_until(lambda: odoms, 'odometry')
        probe.wait_subscribers(probe.cmd_pub, 'the simulator on cmd_accel')
        probe.send_command(2.0, 0.5, frame='robot1/base_link')
        probe.spin_until(lambda: len(odoms) > 10 and odoms[-1].twist.twist.linear.x > 0.1,
                         'the disk moving')
        count = len(odoms)
        probe.spin_until(lambda: len(odoms) > count + 20 and len(tfs) > 20, '/tf')
        # The type on the wire is ROS 2 Jazzy's tf2_msgs/msg/TFMessage.
        infos = probe.node.get_publishers_info_by_topic('/tf')
        assert [i.topic_type for i in infos] == ['tf2_msgs/msg/TFMessage']
        expected_hash = get_typestore(Stores.ROS2_JAZZY).hash_rihs01('tf2_msgs/msg/TFMessage')
        assert str(infos[0].topic_type_hash) == expected_hash
    finally:
        probe.close()
    by_stamp = {stamp_ns(o.header.stamp): o for o in odoms}
    matched = 0
    for msg in tfs:
        assert len(msg.transforms) == 1
        t = msg.transforms[0]
        assert (t.header.frame_id, t.child_frame_id) == ('robot1/odom', 'robot1/base_link')
        odom = by_stamp.get(stamp_ns(t.header.stamp))
        if odom is None:
            continue
        matched += 1
        pose = odom.pose.pose
        assert np.allclose(vector(t.transform.translation), vector(pose.position), 0, EXACT)
        q_tf, q_odom = t.transform.rotation, pose.orientation
        assert np.allclose([q_tf.x, q_tf.y, q_tf.z, q_tf.w],
                           [q_odom.x, q_odom.y, q_odom.z, q_odom.w], 0, EXACT)
    assert matched >= 20, f'only {matched} transforms at odometry stamps'
    # Covariances: the diagonals given, zero elsewhere.
    last = odoms[-1]
    assert np.array_equal(np.asarray(last.pose.covariance).reshape(6, 6), np.diag(pose_var))
    assert np.array_equal(np.asarray(last.twist.covariance).reshape(6, 6), np.diag(twist_var))
    # The twist is in child_frame_id: rotated into odom, its linear part is the velocity of
    # the odometry positions (central difference), and it has no lateral or normal part.
    assert (last.header.frame_id, last.child_frame_id) == ('robot1/odom', 'robot1/base_link')
    a, b, c = odoms[-3:]
    dt = (stamp_ns(c.header.stamp) - stamp_ns(a.header.stamp)) / NS
    velocity = (vector(c.pose.pose.position) - vector(a.pose.pose.position)) / dt
    q = b.pose.pose.orientation
    x_axis, z_axis = quaternion_x_axis(q), quaternion_z_axis(q)
    rotation = np.column_stack((x_axis, np.cross(z_axis, x_axis), z_axis))
    linear = vector(b.twist.twist.linear)
    assert linear[1] == 0.0 and linear[2] == 0.0
    assert np.linalg.norm(rotation @ linear - velocity) < VELOCITY_TOLERANCE * \
        np.linalg.norm(velocity), (rotation @ linear, velocity)


def test_covariance_parameters_refused(ros_env):
    line = refusal_line(ros_env, 'simulator',
                        ['pose_covariance_diagonal:=[1e-9, 1e-9, -1e-9, 1e-9, 1e-9, 1e-9]'])
    assert 'pose_covariance_diagonal' in line and '-1e-09' in line and '[0, 1e+06]' in line
    line = refusal_line(ros_env, 'simulator', ['twist_covariance_diagonal:=[1e-9, 1e-9]'])
    assert 'twist_covariance_diagonal' in line and 'six' in line
    line = refusal_line(ros_env, 'simulator', ['marker_mesh_half_width:=1.0',
                                               'marker_mesh_cell:=0.004'])
    assert 'marker_mesh_cell: 0.004' in line and '= 0.005 m' in line


def test_tf_and_markers_can_be_turned_off(start_executable, tf_env):
    probe = Probe(topics=('odom',))
    try:
        simulator = start_executable('simulator', '--ros-args', '-p', 'publish_tf:=false',
                                     '-p', 'marker_rate:=0.0', env=tf_env)
        probe.watch(simulator)
        probe.wait_odom(count=20)
        topics = dict(probe.node.get_topic_names_and_types())
        assert '/odom' in topics
        assert not probe.node.get_publishers_info_by_topic('/tf')
        assert not probe.node.get_publishers_info_by_topic('/markers')
    finally:
        probe.close()
    # Turned off on purpose: no warning about tf2_msgs.
    assert 'tf2_msgs' not in simulator.stderr(), simulator.stderr()


def _marker(arrays, namespace):
    """Return the newest marker of ``namespace`` in the received arrays, or None."""
    for array in reversed(arrays):
        for marker in array.markers:
            if marker.ns == namespace:
                return marker
    return None


def _rviz_topics():
    """Return [(display class, topic, durability, reliability)] and the tools' topics."""
    with open(RVIZ_CONFIG) as f:
        config = yaml.safe_load(f)
    manager = config['Visualization Manager']
    displays = []

    def walk(items):
        for item in items:
            if item.get('Class') == 'rviz_common/Group':
                walk(item.get('Displays', []))
            elif isinstance(item.get('Topic'), dict):
                displays.append((item['Class'], item['Topic']['Value'],
                                 item['Topic'].get('Durability Policy', 'Volatile'),
                                 item['Topic'].get('Reliability Policy', 'Reliable')))
            elif 'Topic' in item:
                displays.append((item['Class'], item['Topic'], 'Volatile', 'Reliable'))

    walk(manager['Displays'])
    tools = [tool['Topic']['Value'] for tool in manager['Tools']
             if isinstance(tool.get('Topic'), dict)]
    return manager, displays, tools


def test_markers_and_rviz_config(start_executable, ros_env, tf2_msgs_prefix):
    from rclpy.qos import qos_check_compatible, QoSCompatibility
    from visualization_msgs.msg import Marker, MarkerArray
    from nav_msgs.msg import Odometry, Path
    config = os.path.join(CONFIG, 'sphere.yaml')
    params = read_parameters(config)
    sphere = surface_from_parameters(params)
    radius = float(params['disk_radius'])
    goal_position = np.array(params['example.goal_position'])
    goal_heading = np.array(params['example.goal_heading'])
    probe = Probe(topics=('goal_result',))
    try:
        markers = follow(probe, MarkerArray, 'markers', LATCHED)
        odoms = follow(probe, Odometry, 'odom')
        paths = follow(probe, Path, 'plan', LATCHED)
        # Without tf2_msgs (no stub in this environment) the simulator says so once, runs on.
        simulator = start_executable('simulator', '--ros-args', '--params-file', config,
                                     '-p', 'marker_rate:=20.0', env=ros_env)
        planner = start_executable('planner', '--ros-args', '--params-file', config)
        probe.watch(simulator, planner)
        probe.spin_until(lambda: _marker(markers, 'surface') and _marker(markers, 'disk'),
                         'the surface and disk markers')
        stamp = probe.send_goal(goal_position, goal_heading, normal=goal_position)
        probe.spin_until(lambda: _marker(markers, 'path') and paths, 'the plan markers')
        result = probe.result(stamp, statuses=('SUCCEEDED', 'ABORTED'), timeout=120.0)
        assert result['status'] == 'SUCCEEDED', result
        count = len(markers)
        probe.spin_until(lambda: len(markers) > count + 2, 'disk markers at rest')
        # The RViz config names topics the nodes publish, with QoS RViz can match.
        manager, displays, tools = _rviz_topics()
        ours = probe.node.get_name()
        published, subscribed = {}, set()
        for name, _ in probe.node.get_topic_names_and_types():
            publishers = [i for i in probe.node.get_publishers_info_by_topic(name)
                          if i.node_name != ours]
            if publishers:
                published[name] = publishers
            if any(i.node_name != ours
                   for i in probe.node.get_subscriptions_info_by_topic(name)):
                subscribed.add(name)
    finally:
        probe.close()
    if tf2_msgs_prefix is not None:
        warnings = [line for line in simulator.stderr().splitlines()
                    if 'tf2_msgs cannot be imported' in line]
        assert len(warnings) == 1, simulator.stderr()

    # The surface: a triangle list whose every vertex is on the sphere (phi and projection).
    surface = _marker(markers, 'surface')
    assert surface.type == Marker.TRIANGLE_LIST and surface.header.frame_id == 'odom'
    vertices = np.array([vector(p) for p in surface.points])
    assert len(vertices) >= 300 and len(vertices) % 3 == 0
    assert np.abs(sphere.phi(vertices)).max() < ON_SURFACE
    assert max(np.linalg.norm(sphere.project(v) - v) for v in vertices) < ON_SURFACE
    # Around the start (0, 0, 2): marker_mesh_half_width 3 m takes in the upper three quarters.
    assert vertices[:, 2].max() > 1.9 and vertices[:, 2].min() < -0.9

    # The disk: a cylinder at x + r n of the odometry with its stamp, axis along n x gamma.
    # (The newest one whose odometry has arrived: the two topics are delivered independently.)
    by_stamp = {stamp_ns(o.header.stamp): o for o in odoms}
    disks = [m for a in markers for m in a.markers
             if m.ns == 'disk' and stamp_ns(m.header.stamp) in by_stamp]
    assert len(disks) >= 3
    disk = disks[-1]
    odom = by_stamp[stamp_ns(disk.header.stamp)]
    x = vector(odom.pose.pose.position)
    q = odom.pose.pose.orientation
    gamma, n = quaternion_x_axis(q), quaternion_z_axis(q)
    assert disk.type == Marker.CYLINDER
    assert np.allclose(vector(disk.pose.position), x + radius * n, 0, 1e-9)
    assert np.allclose(quaternion_z_axis(disk.pose.orientation), np.cross(n, gamma), 0, 1e-9)
    assert math.isclose(disk.scale.x, 2 * radius) and math.isclose(disk.scale.y, 2 * radius)
    # The run ended at the goal: the last disk marker is there.
    assert np.linalg.norm(x - goal_position) < 1e-3
    heading = next(m for a in markers for m in a.markers
                   if m.ns == 'heading' and m.header.stamp == disk.header.stamp)
    assert heading.type == Marker.ARROW
    start, end = (vector(p) for p in heading.points)
    assert np.allclose(start, x + radius * n, 0, 1e-9)
    assert np.allclose((end - start) / np.linalg.norm(end - start), gamma, 0, 1e-9)

    # The plan: the path's contact points as a line strip, the goal as an arrow along its
    # heading, at disk-centre height above the goal.
    path = _marker(markers, 'path')
    assert path.type == Marker.LINE_STRIP
    assert [vector(p).tolist() for p in path.points] == \
        [vector(p.pose.position).tolist() for p in paths[-1].poses]
    goal = _marker(markers, 'goal')
    start, end = (vector(p) for p in goal.points)
    assert goal.type == Marker.ARROW
    n_goal = goal_position / np.linalg.norm(goal_position)
    assert np.allclose(start, goal_position + radius * n_goal, 0, 1e-9)
    assert np.allclose((end - start) / np.linalg.norm(end - start), goal_heading, 0, 1e-9)

    # RViz: fixed frame odom; every display's topic is published with compatible QoS
    # (/tf only where tf2_msgs is installed), every tool's topic is one the nodes subscribe.
    assert manager['Global Options']['Fixed Frame'] == 'odom'
    assert {topic for _, topic, _, _ in displays} >= {'/markers', '/odom', '/plan'}
    policies = {'Volatile': DurabilityPolicy.VOLATILE,
                'Transient Local': DurabilityPolicy.TRANSIENT_LOCAL,
                'Reliable': ReliabilityPolicy.RELIABLE,
                'Best Effort': ReliabilityPolicy.BEST_EFFORT}
    for kind, topic, durability, reliability in displays:
        if topic == '/tf' and tf2_msgs_prefix is not None:
            continue  # the simulator above ran without tf2_msgs: checked in the test above
        assert topic in published, f'{kind} shows {topic}, which no node publishes'
        wanted = QoSProfile(depth=10, durability=policies[durability],
                            reliability=policies[reliability],
                            liveliness=LivelinessPolicy.AUTOMATIC)
        for info in published[topic]:
            compatibility, reason = qos_check_compatible(info.qos_profile, wanted)
            assert compatibility == QoSCompatibility.OK, (kind, topic, reason)
    assert tools and set(tools) <= subscribed, (tools, subscribed)


def test_bag_records_tf_and_markers(tmp_path, start_executable, tf_env, tf2_msgs_prefix):
    from rosbags.highlevel import AnyReader
    config = os.path.join(CONFIG, 'sphere.yaml')
    params = read_parameters(config)
    sphere = surface_from_parameters(params)
    radius = float(params['disk_radius'])
    simulator = start_executable('simulator', '--ros-args', '--params-file', config,
                                 '-p', 'publish_rate:=20.0', env=tf_env)
    bag = tmp_path / 'run'
    recorder = start_executable('rolling-disk', 'record', '-o', str(bag), env=tf_env)
    probe = Probe(topics=('odom',))
    try:
        probe.watch(simulator, recorder)
        probe.wait_odom(what='odometry')
        probe.wait_subscribers(probe.cmd_pub, 'the simulator on cmd_accel')
        probe.send_command(1.0, 0.5)
        # Recording for a while: the recorder subscribes as the topics appear.
        probe.spin_for(6.0)
    finally:
        probe.close()
    assert recorder.stop(timeout=30.0) == 0, recorder.describe()

    # Read back through rosbags' own CDR deserialisation and ROS 2 Jazzy type definitions.
    with AnyReader([bag]) as reader:
        def messages(topic):
            connections = [c for c in reader.connections if c.topic == topic]
            assert connections, (topic, [c.topic for c in reader.connections])
            return [reader.deserialize(raw, c.msgtype)
                    for c, _, raw in reader.messages(connections)]
        odoms = {stamp_ns(m.header.stamp): m for m in messages('/odom')}
        tfs = messages('/tf')
        markers = messages('/markers')
    matched = 0
    for msg in tfs:
        t = msg.transforms[0]
        assert (t.header.frame_id, t.child_frame_id) == ('odom', 'base_link')
        odom = odoms.get(stamp_ns(t.header.stamp))
        if odom is not None:
            matched += 1
            assert np.allclose(vector(t.transform.translation),
                               vector(odom.pose.pose.position), 0, EXACT)
    assert matched >= 20, f'{matched} of {len(tfs)} transforms at recorded odometry stamps'
    assert odoms and any(abs(o.twist.twist.linear.x) > 0.05 for o in odoms.values())
    surfaces = [m for a in markers for m in a.markers if m.ns == 'surface']
    assert len(surfaces) == 1, 'the latched surface marker, once'
    vertices = np.array([vector(p) for p in surfaces[0].points])
    assert max(np.linalg.norm(sphere.project(v) - v) for v in vertices) < ON_SURFACE
    disks = [m for a in markers for m in a.markers
             if m.ns == 'disk' and stamp_ns(m.header.stamp) in odoms]
    assert disks
    for disk in disks:
        odom = odoms[stamp_ns(disk.header.stamp)]
        n = quaternion_z_axis(odom.pose.pose.orientation)
        assert np.allclose(vector(disk.pose.position),
                           vector(odom.pose.pose.position) + radius * n, 0, 1e-9)
