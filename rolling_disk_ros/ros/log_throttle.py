"""
Throttled logging that costs next to nothing when it drops a line.

rclpy's own throttling (``throttle_duration_sec``) identifies the call site on every call by
inspecting the caller's frames and reading their source files, before it decides to drop the
line: milliseconds per call (16 ms measured on a loaded machine). In a subscription callback
that refuses a flood of bad messages that cost is the node's whole intake. :class:`LogThrottle`
decides first, with one clock read, and calls the logger only for the lines that are shown.
"""

import time
from typing import Dict

#: Default interval [s] between two lines of the same kind (steady clock, as rclpy's default).
LOG_PERIOD = 1.0


class LogThrottle:
    """At most one line per ``period`` seconds (steady clock) for each key."""

    def __init__(self, period: float = LOG_PERIOD) -> None:
        self._period = period
        self._next: Dict[str, float] = {}

    def due(self, key: str) -> bool:
        """Return whether a line of kind ``key`` may be logged now (and count it as logged)."""
        now = time.monotonic()
        if now < self._next.get(key, now):
            return False
        self._next[key] = now + self._period
        return True
