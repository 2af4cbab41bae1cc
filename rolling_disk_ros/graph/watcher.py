"""
The demo's own node: watches the graph come up, sends the goal and follows its outcome.

It counts the simulator's odometry and the bridge's torques, reads which publishers the
recorder has matched (the recorder's ``matched`` topic, :mod:`rolling_disk_ros.bags.recorder`),
sends the goal through :class:`rolling_disk_ros.ros.goal_client.GoalClient` and, for a
scenario's push, publishes on ``disturbance``
(:class:`rolling_disk_ros.ros.disturbance.PushPublisher`). It waits for the graph to come up
(:meth:`DemoWatcher.wait_for_graph`), follows the goal to its outcome
(:meth:`DemoWatcher.follow_goal`) and, meanwhile, that every process of the graph still runs
(:func:`rolling_disk_ros.graph.processes.check_running`).
"""

import json
from pathlib import Path
import time
from typing import Dict, Mapping, Optional, Sequence

from nav_msgs.msg import Odometry
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rolling_disk_ros.bags.recorder import MATCHED_TOPIC, NODE_NAME as RECORDER_NODE
from rolling_disk_ros.graph.processes import check_running, GraphError, Process
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.disturbance import PushPublisher, TOPIC as DISTURBANCE_TOPIC
from rolling_disk_ros.ros.goal_client import GoalClient
from rolling_disk_ros.scenarios import push_events
from std_msgs.msg import Float64MultiArray, String

#: The node's name.
NODE_NAME = 'rolling_disk_demo'
#: The name of the command bridge's process: its first torque is awaited.
BRIDGE = 'bridge'
#: Wall seconds to wait for the graph to come up (processes start, discover each other).
STARTUP_TIMEOUT = 120.0
#: Topics whose publishers the recorder must have matched before the goal is sent.
RECORDED_BEFORE_GOAL = ('odom', 'cmd_accel', 'goal_pose', 'goal_status', 'joint_states')
#: The same for the bridge's topics, when it runs.
BRIDGE_TOPICS = ('effort_controller/commands', 'magnet/current', 'magnet/force')
#: Wall seconds to wait for the bridge's first torque once everything else is ready.
BRIDGE_WAIT = 30.0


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

    def wait_for_graph(self, processes: Mapping[str, Process], logs: Path,
                       hints: Mapping[str, str], bridge_wait: float = BRIDGE_WAIT) -> None:
        """
        Spin until the graph can take the goal; raise :class:`GraphError` if it cannot.

        Ready: odometry, planner and recorder matched on goal_pose, the recorder matched on
        every publisher of :data:`RECORDED_BEFORE_GOAL` (and of :data:`BRIDGE_TOPICS` with a
        :data:`BRIDGE` process, of ``disturbance`` with pushes), and the bridge's first torque
        within ``bridge_wait`` s (default :data:`BRIDGE_WAIT`) of the rest being ready; all within
        :data:`STARTUP_TIMEOUT`. ``hints`` (by process name) end the messages about a process.
        """
        deadline = time.monotonic() + STARTUP_TIMEOUT
        bridge_deadline = None
        while True:
            check_running(processes, hints)
            bridge = BRIDGE in processes
            missing = self.missing(RECORDED_BEFORE_GOAL + (BRIDGE_TOPICS if bridge else ())
                                   + ((DISTURBANCE_TOPIC,) if self.pusher else ()))
            if bridge and self.torque_count == 0 and not self.missing(RECORDED_BEFORE_GOAL):
                # Its timers run on /clock: silent means it has no time (or no state) yet.
                bridge_deadline = bridge_deadline or time.monotonic() + bridge_wait
                if time.monotonic() > bridge_deadline:
                    raise GraphError(f'the command bridge published no torque on '
                                     f'{self.resolve_topic_name(BRIDGE_TOPICS[0])} in '
                                     f'{bridge_wait:g} s (log: {processes[BRIDGE].log_path}'
                                     f'{hints.get(BRIDGE, "")})')
                missing = missing or 'no torque from the bridge yet'
            if not missing:
                return
            if time.monotonic() > deadline:
                raise GraphError(f'the graph did not come up in {STARTUP_TIMEOUT:g} s: '
                                 f'{missing} (logs in {logs})')
            self.spin_once(0.05)

    def follow_goal(self, progress, wall_budget: float, push: Optional[Sequence],
                    processes: Mapping[str, Process], hints: Mapping[str, str]) -> dict:
        """
        Spin until the goal sent has its outcome; return it (goal_result JSON).

        Meanwhile ``progress.show(ns since the plan's start)`` (``progress.finish()`` at the
        end) and, with a ``push`` (:func:`rolling_disk_ros.scenarios.push_window`), its forces
        from the first plan's start on. Raises :class:`GraphError` if a process exits
        (``hints`` as for :meth:`wait_for_graph`) or no outcome comes in ``wall_budget`` s.
        """
        deadline = time.monotonic() + wall_budget
        plan_start_ns = None
        while self.outcome is None:
            check_running(processes, hints)
            if time.monotonic() > deadline:
                raise GraphError(f'no outcome on goal_status within {wall_budget:.0f} s')
            self.spin_once(0.05)
            if self.plan_start_ns is not None:
                if push is not None and plan_start_ns is None:
                    # The first plan's start (corrections start later plans without a push).
                    plan_start_ns = self.plan_start_ns
                    self.pusher.arm(push_events(push, plan_start_ns))
                progress.show(self.now_ns() - self.plan_start_ns)
            if self.pusher is not None and self.odom_stamp_ns is not None:
                self.pusher.update(self.odom_stamp_ns)
        progress.finish()
        return self.outcome

    def spin_for(self, seconds: float, wall_timeout: float) -> None:
        """Spin for ``seconds`` of the node's clock [s] (sim time), ``wall_timeout`` s at most."""
        end = self.now_ns() + round(seconds * 1e9)
        wall_deadline = time.monotonic() + wall_timeout
        while self.now_ns() < end and time.monotonic() < wall_deadline:
            self.spin_once(0.05)
