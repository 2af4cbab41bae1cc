"""
The pose of a disk at rest, averaged over the odometry messages since it came to rest.

A final correction is planned from where the disk rests, and the goal is checked there. With
noisy odometry (standard deviations s_x and s_h of position and heading) one message is off by
about s_x and s_h, so a correction planned from it moves the robot by that error instead of
towards the goal; the mean of k messages at rest is off by s / sqrt(k). The planner's feedback
mode averages every message since the rates last exceeded the rest tolerance.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

from rolling_disk_ros.core.model.dynamics import DiskState


class RestAverage:
    """Running mean of the contact point and heading over consecutive messages at rest."""

    def __init__(self) -> None:
        self._count = 0
        self._position = np.zeros(3)
        self._heading = np.zeros(3)

    @property
    def count(self) -> int:
        """Return how many messages the mean is over."""
        return self._count

    def reset(self) -> None:
        """Forget the messages so far (the disk moved)."""
        self._count = 0
        self._position = np.zeros(3)
        self._heading = np.zeros(3)

    def add(self, state: DiskState) -> None:
        """Take one message at rest."""
        self._count += 1
        self._position = self._position + (state.position - self._position) / self._count
        self._heading = self._heading + (state.heading - self._heading) / self._count

    def mean(self) -> Optional[DiskState]:
        """
        Return the mean pose at rest (zero rates), or None without messages.

        The heading is the normalised mean of the unit headings (the planner projects the pose
        onto the surface and the heading onto its tangent plane, as for any odometry).
        """
        norm = float(np.linalg.norm(self._heading))
        if self._count == 0 or norm == 0.0:
            return None
        return DiskState(self._position.copy(), self._heading / norm, 0.0, 0.0)
