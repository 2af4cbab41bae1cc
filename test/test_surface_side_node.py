"""
``surface.side`` on a node over real topics: the latched description and the body frame.

The simulator runs inside a vertical pipe (cylinder of radius 0.5 m, ``side: inside``): the
body normal (the pose's z axis) must point to the axis, -x at (0.5, 0, 0), and the latched
``surface_description`` must carry the side, so bags and the planner see the same surface.
"""

import json

from graph_probe import Probe, refusal_line
import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

pytestmark = pytest.mark.ros

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def probe():
    """Return a Probe following odom."""
    p = Probe(topics=('odom',))
    yield p
    p.close()


def test_simulator_inside_a_pipe_has_the_inward_normal_and_says_so(start_executable, probe):
    simulator = start_executable(
        'simulator', '--ros-args', '-p', 'surface.kind:=cylinder', '-p', 'surface.radius:=0.5',
        '-p', 'surface.side:=inside', '-p', 'initial_position:=[0.5, 0.0, 0.0]',
        '-p', 'initial_heading:=[0.0, 0.0, 1.0]')
    probe.watch(simulator)
    odom = probe.wait_odom(what='odometry from the simulator')
    np.testing.assert_allclose(odom.normal, [-1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(odom.heading, [0.0, 0.0, 1.0], atol=1e-12)
    received = []
    probe.node.create_subscription(String, 'surface_description',
                                   lambda m: received.append(json.loads(m.data)), LATCHED_QOS)
    probe.spin_until(lambda: received, 'the latched surface_description')
    assert received[-1] == {'kind': 'cylinder', 'radius': 0.5, 'center': [0.0, 0.0, 0.0],
                            'side': 'inside'}


@pytest.mark.parametrize('node', ['simulator', 'planner', 'command_bridge'])
def test_a_bad_side_stops_every_node_naming_surface_side(ros_env, node):
    line = refusal_line(ros_env, node, ['surface.side:=under'])
    assert 'surface.side' in line and 'outside | inside' in line, line
