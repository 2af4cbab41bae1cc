"""
The command bridge's queue of timed commands: which (u1, u2) is in force when.

Each command (stamp [ns], u1, u2) is in force from its stamp until the next one. The
replacement rule is the simulator's (:mod:`rolling_disk_ros.core.schedule`): a command stamped
t replaces every queued command stamped t or later, and one stamped before ``now`` applies from
``now``. Unlike :class:`~rolling_disk_ros.core.schedule.CommandSchedule`, the queue integrates
nothing (the bridge takes its state from odometry) and keeps the commands already in force
until :meth:`CommandQueue.forget` drops them, so that the magnet can cover every command in
force since the state's stamp.
"""

from __future__ import annotations

import bisect
import math
from typing import List, Tuple

from rolling_disk_ros.core.schedule import Command


class CommandQueue:
    """Timed commands (stamp [ns], u1, u2), each in force from its stamp until the next one."""

    def __init__(self) -> None:
        self._commands: List[Command] = []

    def push(self, stamp_ns: int, u1: float, u2: float, now_ns: int) -> None:
        """Queue (u1, u2) [rad/s^2] from max(stamp, now) [ns], replacing those from then on."""
        effective = max(int(stamp_ns), int(now_ns))
        del self._commands[bisect.bisect_left(self._commands, (effective,)):]
        self._commands.append((effective, float(u1), float(u2)))

    def clear(self) -> None:
        """Forget every command: nothing is in force."""
        self._commands.clear()

    def in_force(self, t_ns: int) -> Tuple[float, float]:
        """(u1, u2) in force at ``t_ns``; zero before the first command."""
        i = bisect.bisect_right(self._commands, (t_ns, math.inf, math.inf)) - 1
        return (0.0, 0.0) if i < 0 else self._commands[i][1:]

    def between(self, start_ns: int, end_ns: int) -> List[Tuple[float, float]]:
        """Every (u1, u2) in force at some time of [start_ns, end_ns], the first first."""
        first = bisect.bisect_right(self._commands, (start_ns, math.inf, math.inf))
        last = bisect.bisect_right(self._commands, (end_ns, math.inf, math.inf))
        return [self.in_force(start_ns)] + [c[1:] for c in self._commands[first:last]]

    def forget(self, before_ns: int) -> None:
        """Drop the commands that stopped being in force before ``before_ns``."""
        i = bisect.bisect_right(self._commands, (before_ns, math.inf, math.inf)) - 1
        if i > 0:
            del self._commands[:i]
