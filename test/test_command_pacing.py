"""The simulator's lockstep with the planner's feedback (core/control/command_pacing.py)."""

import math

import pytest
from rolling_disk_ros.core.control.command_pacing import CommandPacing

MS = 1_000_000  # ns
TIMEOUT = 1.0  # s of wall time


def test_no_announcement_no_limit():
    pacing = CommandPacing(TIMEOUT)
    assert pacing.limit(0.0) is None
    pacing.command(100 * MS, 0.0)  # an open-loop schedule, sent whole
    pacing.command(6000 * MS, 0.0)
    assert pacing.limit(5.0) is None and not pacing.waiting


#: The end of a 50 Hz loop, as the planner announces it while the loop runs [ns].
LOOP_END = 8040 * MS


def test_sim_time_is_held_at_the_latest_command_while_more_are_announced():
    pacing = CommandPacing(TIMEOUT)
    for tick in (0, 20, 40):  # one batch of a 50 Hz loop, then its announcement
        pacing.command(tick * MS, 0.0)
    pacing.until(LOOP_END, 0.0)
    assert pacing.waiting and pacing.limit(0.5) == 40 * MS
    pacing.command(60 * MS, 0.6)  # the next batch, before its announcement
    assert pacing.limit(0.6) == 60 * MS
    pacing.until(LOOP_END, 0.6)
    assert pacing.limit(0.7) == 60 * MS


def test_an_announcement_that_overtakes_its_commands_holds_at_the_previous_one():
    pacing = CommandPacing(TIMEOUT)
    pacing.command(40 * MS, 0.0)
    pacing.until(LOOP_END, 0.0)
    pacing.until(LOOP_END, 0.1)  # announced before the commands 60 to 100 ms arrived
    assert pacing.limit(0.1) == 40 * MS
    for tick in (60, 80, 100):
        pacing.command(tick * MS, 0.2)
        assert pacing.limit(0.2) == tick * MS


def test_the_last_command_announced_releases_sim_time():
    pacing = CommandPacing(TIMEOUT)
    pacing.command(100 * MS, 0.0)
    pacing.until(LOOP_END, 0.0)
    # The loop ends: a braking stamped 120 and 150 ms, announced up to its last command.
    pacing.until(150 * MS, 0.0)
    assert pacing.limit(0.0) == 100 * MS  # the braking has not arrived yet
    pacing.command(120 * MS, 0.0)
    assert pacing.limit(0.0) == 120 * MS
    pacing.command(150 * MS, 0.0)
    assert pacing.limit(0.0) is None and not pacing.waiting
    # A zero command stamped earlier than what was announced before (an unknown state):
    # announced as the last one, it releases as well.
    pacing.until(200 * MS, 1.0)
    pacing.command(90 * MS, 1.0)
    pacing.until(90 * MS, 1.0)
    assert pacing.limit(1.0) is None


def test_a_planner_that_stops_holds_sim_time_for_the_timeout_only():
    pacing = CommandPacing(TIMEOUT)
    pacing.command(40 * MS, 10.0)
    pacing.until(LOOP_END, 10.0)
    assert pacing.limit(10.0 + 0.99 * TIMEOUT) == 40 * MS
    assert not pacing.take_timeout()
    assert pacing.limit(10.0 + 1.01 * TIMEOUT) is None
    assert pacing.take_timeout() and not pacing.take_timeout()  # once per wait
    assert pacing.limit(20.0) is None and not pacing.waiting
    # The announcement is forgotten: the commands of an open-loop planner started instead
    # (a schedule sent whole) do not hold sim time.
    pacing.command(60 * MS, 30.0)
    pacing.command(6000 * MS, 30.0)
    assert pacing.limit(35.0) is None
    # A feedback planner is back: held again from its announcement on.
    pacing.command(7000 * MS, 40.0)
    pacing.until(9000 * MS, 40.0)
    assert pacing.limit(40.5) == 7000 * MS


@pytest.mark.parametrize('timeout', [0.0, -1.0, math.nan, math.inf])
def test_bad_timeouts_are_refused(timeout):
    with pytest.raises(ValueError, match='timeout'):
        CommandPacing(timeout)
