"""
The feedback tick of the planner (core/control/feedback_schedule.py).

Rate changes, the acceleration observer and its compensation, against closed forms and the
kinematic model.
"""

import numpy as np
import pytest
from rolling_disk_ros.core.base.units import NS_PER_S
from rolling_disk_ros.core.control.feedback_schedule import AccelerationObserver, biased, \
    feedback_commands, OBSERVER_TIME_CONSTANT, rate_change
from rolling_disk_ros.core.control.tracking import Tracker
from rolling_disk_ros.core.model.dynamics import DiskState
from rolling_disk_ros.core.offline.closed_loop import kinematic_plant
from rolling_disk_ros.core.planning.maneuver import plan_maneuver
from rolling_disk_ros.core.surfaces import Plane

PLANE = Plane((0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
RADIUS = 0.05
#: 50 Hz control period [ns].
PERIOD_NS = 20_000_000
#: Round-off of sums of a few products of O(1) numbers.
ROUND_OFF = 1e-12


def test_rate_change_integrates_piecewise_constant_inputs():
    commands = [(0, 1.0, 2.0), (NS_PER_S, -1.0, 0.0), (3 * NS_PER_S, 5.0, 5.0)]
    # From 0.5 s to 1.5 s: half a second of (1, 2), half a second of (-1, 0).
    d1, d2 = rate_change(commands, NS_PER_S // 2, 3 * NS_PER_S // 2)
    assert abs(d1 - 0.0) < ROUND_OFF and abs(d2 - 1.0) < ROUND_OFF
    d1, d2 = rate_change(commands, NS_PER_S // 2, 3 * NS_PER_S // 2, bias=(0.1, -0.2))
    assert abs(d1 - 0.1) < ROUND_OFF and abs(d2 - 0.8) < ROUND_OFF
    # Before the first command the input is zero.
    assert rate_change([(NS_PER_S, 1.0, 1.0)], 0, NS_PER_S // 2) == (0.0, 0.0)
    assert biased([(7, 1.0, 2.0)], (0.5, -1.0)) == [(7, 1.5, 1.0)]


def _rest(x=(0.0, 0.0, 0.0)):
    return DiskState(np.array(x, float), np.array([1.0, 0.0, 0.0]), 0.0, 0.0)


@pytest.mark.parametrize('scale', [1.0, 0.8, 1.3])
def test_observer_finds_the_deficit_of_motors_weaker_or_stronger(scale):
    # The motors deliver scale * u: the deficit is (scale - 1) u. The estimate's error shrinks
    # by (1 - dt / tau) per message (the prediction includes the estimate).
    plant = kinematic_plant(PLANE, RADIUS, scale)
    u = (4.0, -1.5)
    commands = [(0, *u)]
    observer = AccelerationObserver()
    state, t_ns = _rest(), 0
    for _ in range(60):
        observer.update(state, t_ns, commands)
        state = plant(t_ns / NS_PER_S, state, *u, PERIOD_NS / NS_PER_S)
        t_ns += PERIOD_NS
    d1, d2 = observer.update(state, t_ns, commands)
    expected = ((scale - 1.0) * u[0], (scale - 1.0) * u[1])
    factor = 1.0 - PERIOD_NS / NS_PER_S / OBSERVER_TIME_CONSTANT
    bound = max(abs(expected[0]), 1e-9) * abs(factor) ** 60 + 1e-9
    assert abs(d1 - expected[0]) <= bound and abs(d2 - expected[1]) <= bound, (d1, d2)


def test_observer_ignores_a_stale_or_repeated_message():
    observer = AccelerationObserver()
    state = _rest()
    assert observer.update(state, 10, []) == (0.0, 0.0)
    moved = DiskState(state.position, state.heading, 1.0, 0.0)
    assert observer.update(moved, 10, []) == (0.0, 0.0)   # same stamp: not a new message
    assert observer.update(moved, 5, []) == (0.0, 0.0)    # older: ignored
    with pytest.raises(ValueError):
        AccelerationObserver(0.0)


def _track(scale, observe):
    """Track a 0.3 m straight roll at 50 Hz with 0.05 s of lead; return the peak error [m]."""
    plan = plan_maneuver(PLANE, RADIUS, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.3, 0.0, 0.0),
                         (1.0, 0.0, 0.0), 1.0)
    tracker = Tracker(PLANE, RADIUS, plan)
    plant = kinematic_plant(PLANE, RADIUS, scale)
    observer = AccelerationObserver()
    lead = 2 * PERIOD_NS + PERIOD_NS // 2
    state, t_ns, sent, tick_ns = plan.start, 0, [], 0
    end_ns = round((plan.duration + 1.0) * NS_PER_S)
    peak = 0.0
    while t_ns < end_ns:
        bias = observer.update(state, t_ns, sent) if observe else (0.0, 0.0)
        while tick_ns <= t_ns + lead:
            tick = feedback_commands(tracker, PLANE, RADIUS, state, t_ns, sent, 0, tick_ns,
                                     PERIOD_NS, bias)
            sent = [c for c in sent if c[0] < tick.commands[0][0]] + tick.commands
            tick_ns += PERIOD_NS
            peak = max(peak, tick.error.position)
        in_force = [c for c in sent if c[0] <= t_ns][-1]
        state = plant(t_ns / NS_PER_S, state, in_force[1], in_force[2], PERIOD_NS / NS_PER_S)
        t_ns += PERIOD_NS
    return peak


def test_feedback_with_the_observer_removes_the_motors_deficit():
    assert _track(1.0, True) < 1e-9       # nominal: nothing to correct, nothing added
    without, with_observer = _track(0.6, False), _track(0.6, True)
    print(f'motors at 60 %: peak tracking error {without:.3e} m without the observer, '
          f'{with_observer:.3e} m with it')
    assert with_observer < 0.5 * without  # measured: 31 mm against 11 mm
