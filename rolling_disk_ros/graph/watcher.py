"""
The demo's own node: watches the graph come up, sends the goal and follows its outcome.

It counts the simulator's odometry and the bridge's torques, reads which publishers the
recorder has matched (the recorder's ``matched`` topic, :mod:`rolling_disk_ros.bags.recorder`),
sends the goal through :class:`rolling_disk_ros.ros.goal_client.GoalClient` and, for a
scenario's push, publishes on ``disturbance``
(:class:`rolling_disk_ros.ros.disturbance.PushPublisher`).
"""

import json
from typing import Dict, Optional

from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rolling_disk_ros.bags.recorder import MATCHED_TOPIC, NODE_NAME as RECORDER_NODE
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.disturbance import PushPublisher
from rolling_disk_ros.ros.goal_client import GoalClient
from std_msgs.msg import Float64MultiArray, String

#: The node's name.
NODE_NAME = 'rolling_disk_demo'


class DemoWatcher(Node):
    """The demo's own node: watches the graph, sends the goal, follows its status."""

    def __init__(self, sim_time: bool, pushes: bool = False) -> None:
        super().__init__(NODE_NAME, parameter_overrides=[
            Parameter('use_sim_time', value=sim_time)])
        self.odom_count = 0
        #: The latest odometry's stamp [ns] (the simulator's time; lockstep holds it).
        self.odom_stamp_ns: Optional[int] = None
        self.pusher = PushPublisher(self) if pushes else None
        self.torque_count = 0
        self._goals = GoalClient(self)
        self.create_subscription(Odometry, 'odom', self._on_odom, qos.STREAM)
        self.create_subscription(Float64MultiArray, 'effort_controller/commands',
                                 self._on_torque, qos.STREAM)
        self._recorder_matched: Dict[str, int] = {}
        self.create_subscription(String, f'/{RECORDER_NODE}/{MATCHED_TOPIC[2:]}',
                                 self._on_matched, qos.LATCHED)

    def _on_matched(self, msg: String) -> None:
        try:
            self._recorder_matched = dict(json.loads(msg.data))
        except (TypeError, ValueError):
            pass

    def _on_odom(self, msg: Odometry) -> None:
        self.odom_count += 1
        self.odom_stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec

    def _on_torque(self, msg: Float64MultiArray) -> None:
        self.torque_count += 1

    @property
    def outcome(self) -> Optional[dict]:
        """Return the goal's final result (goal_result JSON), None while it runs."""
        return self._goals.outcome

    @property
    def plan_start_ns(self) -> Optional[int]:
        """Return the start of the goal's plan [ns], once it executes."""
        return self._goals.plan_start_ns

    def _recorded(self, topic: str) -> bool:
        """Whether the recorder's subscription has matched every publisher of the topic."""
        name = self.resolve_topic_name(topic)
        publishers = self.count_publishers(name)
        return publishers > 0 and self._recorder_matched.get(name, 0) >= publishers

    def missing(self, topics) -> str:
        """Say what the graph still lacks before the goal can go out ('' when ready)."""
        lacking = []
        if self.odom_count == 0:
            lacking.append('no odometry from the simulator')
        if not any(info.node_name == 'planner' for info in
                   self.get_subscriptions_info_by_topic(self._goals.topic)) \
                or self._goals.publisher.get_subscription_count() < 2:
            lacking.append('planner and recorder not both matched on goal_pose')
        unrecorded = [t for t in topics if not self._recorded(t)]
        if unrecorded:
            lacking.append(f'recorder not yet on {", ".join(unrecorded)}')
        return '; '.join(lacking)

    def send_goal(self, position, heading) -> None:
        """Publish the goal, stamped with the wall time that identifies it in the results."""
        self._goals.send(position, heading)

    def now_ns(self) -> int:
        """Return the node's time (sim time with --fast) [ns]."""
        return self.get_clock().now().nanoseconds

    def spin_once(self, timeout: float) -> None:
        """Handle callbacks for up to ``timeout`` s."""
        rclpy.spin_once(self, timeout_sec=timeout)
