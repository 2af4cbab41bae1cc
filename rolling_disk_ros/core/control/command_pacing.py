"""
The simulator's lockstep with the planner's feedback: sim time waits for the commands.

In ``control: feedback`` the planner computes each period's command from the latest odometry
and sends it ``control_lead_time`` ahead. Under sim time faster than real time that lead
shrinks in wall time (5 ms at 10 x for 0.05 s): a planner that is a few milliseconds late
sends commands the simulator has already passed, which it applies on arrival, later than the
stamp the planner's prediction assumed; the prediction is then wrong and the loop diverges
(docs/planner.md, "Lead"). So the planner says how far its commands will reach: after each
batch of commands it publishes ``cmd_accel_until``, the time until which more commands follow
(while the loop runs, its end, later than every command of it; when the loop ends, or a braking
replaces it, the stamp of its last command). :class:`CommandPacing` holds the simulator's side:

- while the announced time is later than the stamp of the latest command received, more
  commands are on their way: sim time does not pass that stamp (the commands are published in
  time order on one reliable topic, so every earlier one has arrived);
- once a command stamped at or after the announced time has arrived, nothing more is coming:
  sim time runs freely (the loop has ended, or the open loop's schedule was sent whole);
- a wait longer than ``timeout`` of wall time (a planner that died) forgets the announcement:
  sim time goes on until the next one (a later command alone, of an open-loop planner started
  instead, does not hold it).

The order of the two topics does not matter: an announcement that overtakes its commands only
holds sim time at the previous command a little longer.
"""

from __future__ import annotations

import math
from typing import Optional


class CommandPacing:
    """
    How far sim time may go while the planner's commands are on their way.

    Parameters
    ----------
    timeout : float
        Wall time [s] sim time waits for the next command before going on without it, > 0.

    """

    def __init__(self, timeout: float) -> None:
        if not (math.isfinite(timeout) and timeout > 0.0):
            raise ValueError(f'the lockstep timeout must be a finite number > 0 s, got '
                             f'{timeout!r}')
        self._timeout = timeout
        self._until_ns = 0           # the latest announcement (0: none)
        self._latest_ns: Optional[int] = None  # the latest command's stamp
        self._since = 0.0            # wall time [s] of the latest command or announcement
        self._timed_out = False      # a wait ended by the timeout, not yet taken

    def command(self, stamp_ns: int, wall: float) -> None:
        """Take a command stamped ``stamp_ns`` [ns] received at ``wall`` [s]."""
        self._latest_ns = int(stamp_ns)
        self._since = wall

    def until(self, stamp_ns: int, wall: float) -> None:
        """Take an announcement: more commands follow until ``stamp_ns`` [ns]."""
        self._until_ns = int(stamp_ns)
        self._since = wall

    @property
    def waiting(self) -> bool:
        """Whether commands announced have not all arrived (sim time is held)."""
        return self._latest_ns is not None and self._until_ns > self._latest_ns

    def limit(self, wall: float) -> Optional[int]:
        """
        Return the latest sim time [ns] the clock may reach now (None: no limit).

        Held at the latest command's stamp while more are announced, at most ``timeout`` of
        wall time after the latest news; then the announcement is forgotten (see
        :meth:`take_timeout`) and sim time goes on.
        """
        if not self.waiting:
            return None
        if wall - self._since > self._timeout:
            self._until_ns = 0
            self._timed_out = True
            return None
        return self._latest_ns

    def take_timeout(self) -> bool:
        """Return whether a wait ended by the timeout since the last call (once per wait)."""
        timed_out, self._timed_out = self._timed_out, False
        return timed_out
