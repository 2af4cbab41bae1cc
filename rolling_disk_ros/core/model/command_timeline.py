"""
Timed commands: which (u1, u2) is in force when, and the one rule for replacing them.

Each :class:`Command` (stamp [ns], u1, u2) is in force from its stamp until the next one. The
replacement rule, the same for every executor and planner of the package: a command stamped t
replaces every queued command stamped t or later, and one stamped before ``now`` applies from
``now`` (its lateness is returned). Publishing a plan in time order therefore queues all of it,
and one command stamped t cancels whatever was planned from t on (a preemption). Times are
integer nanoseconds, as in ROS stamps.

:class:`CommandTimeline` integrates nothing: the simulator's
:class:`~rolling_disk_ros.core.control.schedule.CommandSchedule` integrates the disk along one,
the command bridge reads the commands in force since its state's stamp from one, and the
planner keeps what it has sent in one.
"""

from __future__ import annotations

import bisect
import math
from typing import Iterable, Iterator, List, NamedTuple, Optional, Tuple


class Command(NamedTuple):
    """(u1, u2) [rad/s^2] in force from ``stamp_ns`` [ns] until the next command."""

    stamp_ns: int
    u1: float
    u2: float


class CommandTimeline:
    """Timed commands in stamp order, each in force from its stamp until the next one."""

    def __init__(self) -> None:
        self._commands: List[Command] = []

    def __len__(self) -> int:
        """Return the number of commands kept."""
        return len(self._commands)

    def __iter__(self) -> Iterator[Command]:
        """Iterate over the commands kept, in stamp order."""
        return iter(self._commands)

    def push(self, stamp_ns: int, u1: float, u2: float, now_ns: Optional[int] = None) -> int:
        """
        Queue (u1, u2) [rad/s^2] from max(stamp, now) [ns], replacing every one from then on.

        Returns
        -------
        int
            How late the command is [ns] (``now_ns - stamp_ns`` if positive, else 0).

        """
        stamp = int(stamp_ns)
        effective = stamp if now_ns is None else max(stamp, int(now_ns))
        del self._commands[bisect.bisect_left(self._commands, (effective,)):]
        self._commands.append(Command(effective, float(u1), float(u2)))
        return effective - stamp

    def replace(self, commands: Iterable[Command]) -> None:
        """
        Queue ``commands`` (in time order): the first replaces every command from its stamp on.

        Each is pushed by the replacement rule (:meth:`push`, without ``now``), so a schedule
        sent whole, or one feedback tick's commands, replace what was queued from their start.
        """
        for stamp_ns, u1, u2 in commands:
            self.push(stamp_ns, u1, u2)

    def clear(self) -> None:
        """Forget every command: nothing is in force."""
        self._commands.clear()

    def _index(self, t_ns: int) -> int:
        """Index of the command in force at ``t_ns``; -1 before the first one."""
        return bisect.bisect_right(self._commands, (t_ns, math.inf, math.inf)) - 1

    def in_force(self, t_ns: int) -> Tuple[float, float]:
        """(u1, u2) in force at ``t_ns``; zero before the first command."""
        i = self._index(t_ns)
        return (0.0, 0.0) if i < 0 else self._commands[i][1:]

    def between(self, start_ns: int, end_ns: int) -> List[Tuple[float, float]]:
        """Every (u1, u2) in force at some time of [start_ns, end_ns], the first first."""
        first = self._index(start_ns) + 1
        last = self._index(end_ns) + 1
        return [self.in_force(start_ns)] + [c[1:] for c in self._commands[first:last]]

    def after(self, t_ns: int) -> Tuple[Command, ...]:
        """Return the commands stamped after ``t_ns``, in stamp order."""
        return tuple(self._commands[self._index(t_ns) + 1:])

    def last(self) -> Optional[Command]:
        """Return the latest command, or None if there is none."""
        return self._commands[-1] if self._commands else None

    def forget(self, before_ns: int) -> None:
        """Drop the commands that stopped being in force before ``before_ns``."""
        i = self._index(before_ns)
        if i > 0:
            del self._commands[:i]
