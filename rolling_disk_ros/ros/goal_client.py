"""
The one goal client of the package, and the goal-result format it shares with the planner.

A goal is a ``geometry_msgs/PoseStamped`` on ``goal_pose``; its header stamp identifies it.
The planner reports on ``goal_result`` (std_msgs/String, JSON: ``goal_id``, ``goal_stamp``
``{sec, nanosec}``, ``status`` one of :data:`STATUS_NAMES`, ``reason`` and more, see
docs/planner.md) and on ``goal_status`` (action_msgs/GoalStatusArray). The planner builds
those with :data:`STATUS_NAMES` and :func:`stamp_key` from here, and ``rolling-disk goal`` and
``rolling-disk demo`` follow goals with :class:`GoalClient`.

Orphaned goals: the planner offers ``goal_status`` with automatic liveliness and a lease of
:data:`~rolling_disk_ros.ros.qos.PLANNER_LEASE`. When the planner process dies (even by
SIGKILL) the middleware reports the publisher not alive about one lease later, and the client
says the goal is orphaned (:attr:`GoalClient.planner_gone`) instead of waiting forever.
"""

import json
from typing import Dict, List, Optional, Sequence

from action_msgs.msg import GoalStatus, GoalStatusArray
from geometry_msgs.msg import PoseStamped
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.conversions import goal_pose
from std_msgs.msg import String

#: Names of the goal statuses in goal_result (action_msgs/GoalStatus codes).
STATUS_NAMES = {GoalStatus.STATUS_EXECUTING: 'EXECUTING',
                GoalStatus.STATUS_SUCCEEDED: 'SUCCEEDED',
                GoalStatus.STATUS_CANCELED: 'CANCELED',
                GoalStatus.STATUS_ABORTED: 'ABORTED'}
#: The statuses that end a goal.
TERMINAL = ('SUCCEEDED', 'ABORTED', 'CANCELED')
#: How long the planner must stay not alive after its lease was missed before it counts as gone
#: [s] (a lease missed on a starved machine comes back with the next assertion).
ORPHAN_CONFIRM = 1.0
#: How long a final status on goal_status waits for its goal_result (which carries the reason
#: and the errors) before it is taken alone [s].
RESULT_GRACE = 1.0


def stamp_key(stamp_ns: int) -> Dict[str, int]:
    """Return a goal stamp [ns] as goal_result's ``goal_stamp``: ``{sec, nanosec}``."""
    sec, nanosec = divmod(int(stamp_ns), NS_PER_S)
    return {'sec': sec, 'nanosec': nanosec}


class GoalClient:
    """
    Sends goals on ``goal_pose`` of ``node`` and follows the latest on goal_result/goal_status.

    Spin ``node`` for the callbacks. Topic names are relative to the node's namespace.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self.publisher = node.create_publisher(PoseStamped, 'goal_pose', qos.STREAM)
        node.create_subscription(String, 'goal_result', self._on_result, qos.RESULTS)
        self._status_sub = node.create_subscription(
            GoalStatusArray, 'goal_status', self._on_status, qos.GOAL_STATUS_WATCH,
            event_callbacks=SubscriptionEventCallbacks(liveliness=self._on_liveliness))
        self._stamp: Optional[Dict[str, int]] = None
        self._results: Dict[str, dict] = {}
        self._progress: List[dict] = []
        self._terminal_status: Optional[dict] = None
        self._terminal_wall = 0.0
        self._planner_seen = False
        self._planner_alive = 0
        self._liveliness_lost = False
        self._lost_wall = 0.0
        self.plan_start_ns: Optional[int] = None

    @property
    def topic(self) -> str:
        """Return the resolved goal topic."""
        return self.publisher.topic_name

    def send(self, position: Sequence[float], heading: Sequence[float],
             frame: str = 'odom') -> int:
        """
        Publish a goal stamped with the wall-clock time, which identifies it; return the stamp.

        Raises
        ------
        ValueError
            A zero or non-finite heading (:func:`goal_pose`).

        """
        stamp_ns = Clock(clock_type=ClockType.SYSTEM_TIME).now().nanoseconds
        msg = goal_pose(position, heading, frame, stamp_ns)
        self._stamp = stamp_key(stamp_ns)
        self._results = {}
        self._progress = []
        self._terminal_status = None
        self.plan_start_ns = None
        self.publisher.publish(msg)
        return stamp_ns

    def take_progress(self) -> List[dict]:
        """Return the goal's non-final results (EXECUTING) received since the last call."""
        progress, self._progress = self._progress, []
        return progress

    @property
    def outcome(self) -> Optional[dict]:
        """
        Return the goal's final result (goal_result JSON), or None while it is not over.

        A final status seen only on goal_status counts after :data:`RESULT_GRACE`, as
        ``{goal_id, status, reason: ''}``.
        """
        for name in TERMINAL:
            if name in self._results:
                return self._results[name]
        status = self._terminal_status
        if status is not None and self._wall() - self._terminal_wall >= RESULT_GRACE:
            return status
        return None

    @property
    def planner_gone(self) -> bool:
        """
        Whether the planner that was there has gone.

        Gone: its goal_status publisher is no longer alive (its liveliness lease missed, or the
        publisher destroyed) and none other is, for :data:`ORPHAN_CONFIRM` s.
        """
        publishers = self._node.count_publishers(self._status_sub.topic_name)
        if self._planner_alive > 0 or (publishers > 0 and not self._liveliness_lost):
            self._planner_seen = True
            return False
        return self._planner_seen and (publishers == 0 or
                                       self._wall() - self._lost_wall >= ORPHAN_CONFIRM)

    def _on_liveliness(self, event) -> None:
        self._planner_alive = int(event.alive_count)
        if self._planner_alive == 0 and not self._liveliness_lost:
            self._lost_wall = self._wall()
        self._liveliness_lost = self._planner_alive == 0

    def _on_result(self, msg: String) -> None:
        try:
            result = json.loads(msg.data)
        except ValueError:
            return
        if self._stamp is None or not isinstance(result, dict) or \
                result.get('goal_stamp') != self._stamp:
            return
        status = result.get('status')
        if status in TERMINAL:
            self._results[status] = result
        else:
            if 'plan_start' in result:
                self.plan_start_ns = round(float(result['plan_start']) * NS_PER_S)
            self._progress.append(result)

    def _on_status(self, msg: GoalStatusArray) -> None:
        if self._stamp is None or self._terminal_status is not None:
            return
        for entry in msg.status_list:
            stamp = {'sec': entry.goal_info.stamp.sec, 'nanosec': entry.goal_info.stamp.nanosec}
            name = STATUS_NAMES.get(entry.status)
            if stamp == self._stamp and name in TERMINAL:
                self._terminal_status = {'goal_id': bytes(entry.goal_info.goal_id.uuid).hex(),
                                         'status': name, 'reason': ''}
                self._terminal_wall = self._wall()

    @staticmethod
    def _wall() -> float:
        return Clock(clock_type=ClockType.STEADY_TIME).now().nanoseconds / NS_PER_S
