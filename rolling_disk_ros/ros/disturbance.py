"""
Pushing the simulated robot: a scenario's push published on ``disturbance`` at its times.

The dynamic simulator applies the last force received on ``disturbance`` from its arrival on
(:mod:`rolling_disk_ros.ros.plant`). :class:`PushPublisher` publishes each force of
:func:`rolling_disk_ros.scenarios.push_events` once the caller's clock (the latest odometry's
stamp, which lockstep holds with the simulator) reaches its time, stamped with that clock, so
a bag records when each was sent.
"""

from typing import Iterable, List, Sequence, Tuple

from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rolling_disk_ros.ros import qos
from rolling_disk_ros.ros.plant_conversions import wrench_from_force

#: The simulator's disturbance topic (relative).
TOPIC = 'disturbance'


class PushPublisher:
    """Publishes timed forces on ``disturbance`` as a clock passes their times."""

    def __init__(self, node: Node, frame_id: str = 'odom') -> None:
        self._publisher = node.create_publisher(WrenchStamped, TOPIC, qos.STREAM)
        self._frame_id = frame_id
        self._events: List[Tuple[int, Sequence[float]]] = []

    def arm(self, events: Iterable[Tuple[int, Sequence[float]]]) -> None:
        """Replace the forces to publish: (time [ns], force [N], shape (3,)) in time order."""
        self._events = sorted(events, key=lambda event: event[0])

    @property
    def done(self) -> bool:
        """Whether every armed force went out."""
        return not self._events

    def update(self, now_ns: int) -> bool:
        """Publish every force due at ``now_ns`` (stamped ``now_ns``); return :attr:`done`."""
        while self._events and self._events[0][0] <= now_ns:
            _, force = self._events.pop(0)
            self._publisher.publish(wrench_from_force(force, now_ns, self._frame_id))
        return self.done
