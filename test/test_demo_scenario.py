"""
``rolling-disk demo --scenario NAME``: a closed-loop scenario's world through the live graph.

The live run is ``push_back`` in feedback (the cheapest scenario that shows a push: no
correction needed). The bag is read back with rosbags' AnyReader, not the package's reader,
and checked against the plan it recorded: the push on ``disturbance`` lasts 1 s, centred on the
middle of the rolling phase (the points of ``plan_trajectory`` with u1 != 0), is 3 N against
the heading the odometry had then, was sent when the simulator got there (its receive time
beside that of the odometry of the same stamp), and shows in the planner's ``tracking_error``;
the final error the demo prints is that of the bag's last odometry against its goal pose.
Bad scenario names exit 2 with the list.
"""

import json
import math
import re

from cli_runner import wait_for_exit
from conftest import ROS_TEST_ENV  # noqa: F401 - conftest sets the network env first
import numpy as np
import pytest
from rolling_disk_ros.cli.main import main
from rolling_disk_ros.scenarios import SCENARIOS
from rosbags.highlevel import AnyReader

#: Wall-clock limit for the demo [s] (9 s of plan and 5 s of settling at 1 x real time, plus
#: start-up on a busy machine).
DEMO_TIMEOUT = 480.0
#: The push as the scenario says: 3 N for 1 s.
PUSH_FORCE, PUSH_DURATION = 3.0, 1.0
#: The push goes out at the first odometry at or after its time (measured 0 to 3 ms late; the
#: demo's node may lag on a loaded machine) [s].
PUSH_LATENESS = 0.25
#: Largest |cos| shortfall of the push against the heading (the roll is straight) [1].
ANTIPARALLEL = 1e-3
#: The disturbance was received within this of the odometry of its stamp [s, wall clock].
RECEIVE_SKEW = 1.0
#: The push shows: the planner's tracking error exceeds this during it [m] (offline 7 mm).
PUSHED = 1e-3
#: The peak tracking error from the bag against the planner's (measured: 9.64 and 9.64 mm).
SAME_PEAK = 0.2
#: The printed final error has three significant digits.
PRINTED = 1e-2


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def _x_axis(q):
    """First column of the rotation matrix of the unit quaternion (x, y, z, w)."""
    v = np.array([q.x, q.y, q.z, q.w])
    x, y, z, w = v / np.linalg.norm(v)
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)])


def read_bag(bag):
    """Return {topic: [(receive ns, message), ...]} of the topics checked here."""
    topics = ('/odom', '/disturbance', '/plan_trajectory', '/goal_pose', '/tracking_error')
    found = {topic: [] for topic in topics}
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for connection, receive, raw in reader.messages(connections):
            found[connection.topic].append((receive, reader.deserialize(raw,
                                                                        connection.msgtype)))
    return found


@pytest.mark.ros
@pytest.mark.slow
def test_demo_scenario_push_back_in_feedback(tmp_path, start_executable):
    out = tmp_path / 'demo'
    demo = start_executable('rolling-disk', 'demo', '--scenario', 'push_back', '--control',
                            'feedback', '--out', str(out))
    code = wait_for_exit(demo, DEMO_TIMEOUT)
    assert code == 0, f'{demo.describe()}\n{demo.stdout()}'
    bag = read_bag(out / 'bag')

    # The plan's rolling phase, from the recorded schedule.
    trajectory = min((m for _, m in bag['/plan_trajectory']), key=lambda m: _ns(m.header.stamp))
    start_ns = _ns(trajectory.header.stamp)
    rolling = [_ns(p.time_from_start) for p in trajectory.points if p.accelerations[0] != 0.0]
    ends = [_ns(p.time_from_start) for p in trajectory.points]
    roll_start = min(rolling)
    roll_end = ends[ends.index(max(rolling)) + 1]
    push_ns = start_ns + (roll_start + roll_end) // 2 - round(PUSH_DURATION / 2 * 1e9)

    # The push: on, then off, a second apart, on time, 3 N against the heading.
    pushes = [(receive, _ns(m.header.stamp), np.array([m.wrench.force.x, m.wrench.force.y,
                                                       m.wrench.force.z]))
              for receive, m in bag['/disturbance']]
    assert len(pushes) == 2, pushes
    (on_receive, on_ns, on), (_, off_ns, off) = pushes
    assert push_ns <= on_ns <= push_ns + PUSH_LATENESS * 1e9
    assert abs((off_ns - on_ns) / 1e9 - PUSH_DURATION) <= PUSH_LATENESS
    assert np.linalg.norm(on) == pytest.approx(PUSH_FORCE, rel=1e-12)
    assert not np.any(off)
    odom = sorted(((_ns(m.header.stamp), receive, m) for receive, m in bag['/odom']),
                  key=lambda item: item[0])
    stamp, receive, at_push = min(odom, key=lambda item: abs(item[0] - on_ns))
    heading = _x_axis(at_push.pose.pose.orientation)
    assert float(on @ heading) / PUSH_FORCE <= -1.0 + ANTIPARALLEL
    assert abs(on_receive - receive) / 1e9 <= RECEIVE_SKEW
    tracking = [(_ns(m.header.stamp), math.hypot(m.vector.x, m.vector.y))
                for _, m in bag['/tracking_error']]
    assert max(e for t, e in tracking if on_ns <= t <= off_ns + 1e9) > PUSHED
    # The demo's tracking error against the plan, measured from the bag on the odometry, is
    # the planner's own (of the state it predicted for each tick).
    against = json.loads((out / 'metrics.json').read_text())['plan_tracking']
    assert against['source'] == 'odom'
    assert against['peak_position_m'] == pytest.approx(max(e for _, e in tracking),
                                                       rel=SAME_PEAK)

    # The printed final error is the bag's last odometry against its goal.
    last = odom[-1][2]
    goal = bag['/goal_pose'][-1][1].pose
    position = np.array([last.pose.pose.position.x, last.pose.pose.position.y,
                         last.pose.pose.position.z])
    target = np.array([goal.position.x, goal.position.y, goal.position.z])
    a, b = _x_axis(last.pose.pose.orientation), _x_axis(goal.orientation)
    turn = math.degrees(math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b)))
    match = re.search(r'final position error (\S+) mm, heading error (\S+) deg', demo.stdout())
    assert match, demo.stdout()
    assert float(match.group(1)) == pytest.approx(np.linalg.norm(position - target) * 1e3,
                                                  rel=PRINTED)
    assert float(match.group(2)) == pytest.approx(turn, rel=PRINTED, abs=1e-12)
    assert (out / 'metrics.json').is_file() and (out / 'contact.png').is_file()


def test_an_unknown_scenario_exits_2_with_the_list(capsys):
    assert main(['demo', '--scenario', 'no_such_world']) == 2
    captured = capsys.readouterr()
    assert "unknown scenario 'no_such_world'" in captured.err
    for name, scenario in SCENARIOS.items():
        assert f'{name}: {scenario.description}' in captured.err
    assert captured.out == ''


def test_scenario_list_exits_2_with_the_list(capsys):
    assert main(['demo', '--scenario', 'list']) == 2
    out = capsys.readouterr().out
    assert [line.split(':')[0].strip() for line in out.splitlines()[1:]] == list(SCENARIOS)


@pytest.mark.parametrize('extra', [['--example', 'flat'], ['--model', 'kinematic']])
def test_a_scenario_refuses_what_contradicts_it(capsys, extra):
    assert main(['demo', '--scenario', 'push_back', *extra]) == 2
    assert capsys.readouterr().err.count('\n') == 1
