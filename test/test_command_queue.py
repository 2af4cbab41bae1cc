"""
The command bridge's queue (core.model.command_timeline): in force, replacement rule, forgetting.

The replacement rule is checked against the simulator's own implementation of it
(core.schedule.CommandSchedule) on random sequences of commands and clock advances.
"""

from hypothesis import given, settings, strategies as st
import numpy as np

from rolling_disk_ros.core.control.schedule import CommandSchedule
from rolling_disk_ros.core.model.command_timeline import CommandTimeline
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.surfaces import make_surface

S = 1_000_000_000


def test_nothing_is_in_force_before_the_first_command():
    queue = CommandTimeline()
    assert queue.in_force(0) == (0.0, 0.0)
    queue.push(2 * S, 1.0, -1.0, 0)
    assert queue.in_force(2 * S - 1) == (0.0, 0.0)
    assert queue.in_force(2 * S) == (1.0, -1.0)
    assert queue.in_force(10 ** 12 * S) == (1.0, -1.0)


def test_a_command_replaces_every_later_one_and_late_ones_apply_from_now():
    queue = CommandTimeline()
    for k in range(5):
        queue.push(k * S, float(k), 0.0, 0)
    queue.push(int(2.5 * S), -1.0, 0.0, 0)   # cancels the commands at 3 s and 4 s
    assert [queue.in_force(k * S)[0] for k in range(6)] == [0.0, 1.0, 2.0, -1.0, -1.0, -1.0]
    queue.push(S, 7.0, 0.0, 2 * S)           # late: from now (2 s), replacing 2.5 s on
    assert queue.in_force(int(1.5 * S)) == (1.0, 0.0)
    assert queue.in_force(3 * S) == (7.0, 0.0)


def test_between_lists_every_command_in_force_and_forget_keeps_the_one_in_force():
    queue = CommandTimeline()
    for k in range(1, 5):
        queue.push(k * S, float(k), 0.0, 0)
    # In force at some time of [1.5 s, 3 s]: the one of 1 s, then those of 2 s and 3 s.
    assert queue.between(int(1.5 * S), 3 * S) == [(1.0, 0.0), (2.0, 0.0), (3.0, 0.0)]
    assert queue.between(0, S - 1) == [(0.0, 0.0)]
    queue.forget(int(2.5 * S))
    assert queue.in_force(int(2.5 * S)) == (2.0, 0.0)
    # The 1 s command is gone: before the oldest command kept, nothing is in force.
    assert queue.in_force(int(1.5 * S)) == (0.0, 0.0)
    assert queue.between(2 * S, 4 * S) == [(2.0, 0.0), (3.0, 0.0), (4.0, 0.0)]
    queue.clear()
    assert queue.in_force(4 * S) == (0.0, 0.0)


# One step: push (stamp relative to now [ms], u2) or let time pass [ms].
STEPS = st.lists(st.one_of(
    st.tuples(st.just('push'), st.integers(-500, 2000), st.sampled_from([-1.0, 0.0, 0.5, 1.0])),
    st.tuples(st.just('wait'), st.integers(0, 800), st.just(0.0))), min_size=1, max_size=30)


@settings(max_examples=60, derandomize=True, deadline=None)
@given(STEPS)
def test_the_queue_follows_the_simulators_replacement_rule(steps):
    # Steering in place on a plane (closed form): the schedule's input in force at every
    # moment must be the queue's, whatever the order of stamps, late ones included.
    plane = make_surface('plane', {})
    schedule = CommandSchedule(plane, 0.2, DiskState(np.zeros(3), np.array([1.0, 0.0, 0.0])), 0)
    queue = CommandTimeline()
    now = 0
    for kind, milliseconds, u2 in steps:
        if kind == 'push':
            schedule.push(now + milliseconds * 1_000_000, 0.0, u2)
            queue.push(now + milliseconds * 1_000_000, 0.0, u2, now)
        else:
            now += milliseconds * 1_000_000
            schedule.advance(now)
        assert queue.in_force(now) == schedule.command
    for stamp, u1, u2 in schedule.pending:
        assert queue.in_force(stamp) == (u1, u2)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.lists(st.tuples(st.integers(0, 50), st.floats(-5.0, 5.0)), min_size=1,
                         max_size=6), max_size=12))
def test_replace_is_the_planners_rule_for_a_batch_in_time_order(batches):
    # A batch (a schedule sent whole, or one feedback tick) replaces every command sent from
    # its first stamp on, and all of it is kept: as a list spliced at the first stamp.
    queue, spliced = CommandTimeline(), []
    for batch in batches:
        stamps = sorted({d for d, _ in batch})
        commands = [(s * S // 10, u, -u) for s, (_, u) in zip(stamps, batch)]
        queue.replace(commands)
        spliced = [c for c in spliced if c[0] < commands[0][0]] + commands
        assert [tuple(c) for c in queue] == spliced
