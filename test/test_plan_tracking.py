"""
The run against its plan from a bag (bags/plan_tracking.py) and the comparison figure.

The bag is written here with rosbags from closed forms, not with the recorder: on the plane
z = 0 a plan turns in place by B rad (u2 = +-B over 1 s each), then rolls r A rad along the new
heading (u1 = +-A), as ``plan_trajectory`` and ``plan`` describe it. The odometry is the plan's
motion displaced sideways by d(t) and turned by beta(t), so the tracking errors are known: with
e = x_r - x = -d sigma_r and gamma = R(beta) gamma_r, along = -d sin(beta), cross = -d cos(beta),
heading = -beta. A second run records ``ground_truth`` beside a wrong odometry: the errors are
those of the truth. A third has a final correction: a plan that starts at 4.5 s from a pose
1 cm beside the first plan's end and stays there; from then on it is the reference.
"""

import math

from bag_builders import header, odometry, pose, topic_writer, TS, vector3, yaw_quaternion
from matplotlib.patches import Polygon, Rectangle
import numpy as np
import pytest
from rolling_disk_ros.bags.analysis import DISK_RADIUS_KEY
from rolling_disk_ros.bags.figures import comparison_figure
from rolling_disk_ros.bags.plan_tracking import plan_tracking, push_spans
from rolling_disk_ros.bags.reader import BagError, open_bag
from rolling_disk_ros.bags.surface_json import CUSTOM_DATA_KEY, surface_to_json
from rolling_disk_ros.core.surfaces import Plane
from rosbags.rosbag2 import StoragePlugin, Writer

T = TS.types
START_NS = 1_700_000_000_000_000_000
RADIUS = 0.05
#: The plan: turn B [rad] in place over 2 s, then roll A [rad/s^2] over 2 s (r A = 0.5 m).
B, A = 0.7, 10.0
PERIOD = 0.01
#: Odometry from before the plan to after it [s since the plan's start].
FIRST, LAST = -0.5, 5.0
#: The push: 3 N from 2.5 s to 3.5 s.
PUSH = (2.5, 3.5, (-3.0, 0.0, 0.0))
#: The correction: its start [s] and its pose's offset from the first plan's end [m].
CORRECTION, SHIFT = 4.5, np.array([0.0, 0.01, 0.0])
#: The tracking errors are exact on the plane up to the integrator's round-off [m, rad].
EXACT = 1e-9


def angle(t):
    """Heading angle of the plan [rad] at t [s since its start]."""
    t = np.clip(t, 0.0, 2.0)
    return np.where(t < 1.0, B * t ** 2 / 2.0, B - B * (2.0 - t) ** 2 / 2.0)


def arc(t):
    """Distance rolled [m] at t."""
    tau = np.clip(t - 2.0, 0.0, 2.0)
    return RADIUS * np.where(tau < 1.0, A * tau ** 2 / 2.0, A - A * (2.0 - tau) ** 2 / 2.0)


def reference(t):
    """Plan's contact points (k, 3), headings (k, 3) and left normals (k, 3) at t (k,)."""
    psi = angle(t)
    gamma = np.column_stack((np.cos(psi), np.sin(psi), np.zeros_like(psi)))
    sigma = np.column_stack((-np.sin(psi), np.cos(psi), np.zeros_like(psi)))
    final = np.array([math.cos(B), math.sin(B), 0.0])
    return arc(t)[:, None] * final, gamma, sigma


def offset(t):
    """Sideways displacement d [m] and turn beta [rad] of the measured pose at t."""
    t = np.maximum(t, 0.0)
    return 2e-3 * np.sin(t) + 1e-3 * t, 0.01 * t


def _pose(x, gamma):
    return pose(x, yaw_quaternion(math.atan2(gamma[1], gamma[0])))


def _trajectory(start_ns=START_NS, switches=((0, (0.0, B)), (1, (0.0, -B)), (2, (A, 0.0)),
                                             (3, (-A, 0.0)), (4, (0.0, 0.0)))):
    points = []
    for t, u in switches:
        points.append(T['trajectory_msgs/msg/JointTrajectoryPoint'](
            positions=np.zeros(2), velocities=np.zeros(2), accelerations=np.array(u),
            effort=np.zeros(0),
            time_from_start=T['builtin_interfaces/msg/Duration'](sec=t, nanosec=0)))
    return T['trajectory_msgs/msg/JointTrajectory'](
        header=header(start_ns, 'base_link'), joint_names=['roll', 'steer'], points=points)


def reference_in_force(t, correction):
    """Return the reference of the run at t: the plan's, then the correction's pose at rest."""
    x_r, gamma_r, sigma_r = reference(t)
    if correction:
        x_r = np.where((t >= CORRECTION)[:, None], reference(np.array([LAST]))[0] + SHIFT, x_r)
    return x_r, gamma_r, sigma_r


def measured(times):
    """Return the displaced and turned poses at ``times`` [s]: positions, headings (k, 3)."""
    x_r, gamma_r, sigma_r = reference(times)
    d, beta = offset(times)
    gamma = np.cos(beta)[:, None] * gamma_r + np.sin(beta)[:, None] * sigma_r
    return x_r + d[:, None] * sigma_r, gamma


def write_bag(path, truth=False, plan=True, correction=False):
    """Write the run; with ``truth`` the odometry is off by 5 mm and ground_truth is exact."""
    times = np.arange(round((LAST - FIRST) / PERIOD) + 1) * PERIOD + FIRST
    positions, headings = measured(times)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        writer.set_custom_data(CUSTOM_DATA_KEY, surface_to_json(Plane()))
        writer.set_custom_data(DISK_RADIUS_KEY, repr(RADIUS))
        kinds = {'odom': 'nav_msgs/msg/Odometry', 'goal_pose': 'geometry_msgs/msg/PoseStamped',
                 'plan': 'nav_msgs/msg/Path',
                 'plan_trajectory': 'trajectory_msgs/msg/JointTrajectory',
                 'disturbance': 'geometry_msgs/msg/WrenchStamped',
                 'ground_truth': 'nav_msgs/msg/Odometry'}
        put = topic_writer(writer, kinds)
        goal = reference(np.array([LAST]))
        put('goal_pose', START_NS - 10**9, T['geometry_msgs/msg/PoseStamped'](
            header=header(START_NS - 10**9), pose=_pose(goal[0][0], goal[1][0])))
        if plan:
            plan_times = np.linspace(0.0, 4.0, 41)
            x_r, gamma_r, _ = reference(plan_times)
            put('plan_trajectory', START_NS, _trajectory())
            put('plan', START_NS, T['nav_msgs/msg/Path'](header=header(START_NS), poses=[
                T['geometry_msgs/msg/PoseStamped'](
                    header=header(START_NS + round(t * 1e9)), pose=_pose(x, g))
                for t, x, g in zip(plan_times, x_r, gamma_r)]))
        if correction:
            ns = START_NS + round(CORRECTION * 1e9)
            end = reference(np.array([LAST]))
            put('plan_trajectory', ns, _trajectory(ns, ((0, (0.0, 0.0)),)))
            put('plan', ns, T['nav_msgs/msg/Path'](header=header(ns), poses=[
                T['geometry_msgs/msg/PoseStamped'](header=header(ns),
                                                   pose=_pose(end[0][0] + SHIFT, end[1][0]))]))
        for start, end, force in (PUSH,):
            for at, f in ((start, force), (end, (0.0, 0.0, 0.0))):
                ns = START_NS + round(at * 1e9)
                put('disturbance', ns, T['geometry_msgs/msg/WrenchStamped'](
                    header=header(ns), wrench=T['geometry_msgs/msg/Wrench'](
                        force=vector3(*f), torque=vector3())))
        for t, x, gamma in zip(times, positions, headings):
            ns = START_NS + round(t * 1e9)
            if truth:
                put('ground_truth', ns, odometry(ns, _pose(x, gamma)))
                put('odom', ns, odometry(ns, _pose(x + np.array([5e-3, 0.0, 0.0]), gamma)))
            else:
                put('odom', ns, odometry(ns, _pose(x, gamma)))


def read(path):
    with open_bag(path) as bag:
        return plan_tracking(bag)


@pytest.mark.parametrize('truth, correction', [(False, False), (True, False), (False, True)])
def test_errors_against_the_plan_are_the_closed_forms(tmp_path, truth, correction):
    write_bag(tmp_path / 'run', truth=truth, correction=correction)
    run = read(tmp_path / 'run')
    assert run.source == ('ground_truth' if truth else 'odom')
    assert run.plan_starts == ((0.0, CORRECTION) if correction else (0.0,))
    # From the plan's start on, every 10 ms.
    assert run.times[0] == 0.0
    np.testing.assert_allclose(np.diff(run.times), PERIOD, atol=1e-9)
    x_r, _, _ = reference_in_force(run.times, correction)
    np.testing.assert_allclose(run.reference, x_r, rtol=0.0, atol=EXACT)
    x, gamma = measured(run.times)
    sigma = np.column_stack((-gamma[:, 1], gamma[:, 0], np.zeros(len(gamma))))
    e = x_r - x                                   # the plane's log map: the chord
    _, beta = offset(run.times)
    np.testing.assert_allclose(run.errors[:, 0], run.times)
    np.testing.assert_allclose(run.errors[:, 1], np.einsum('ij,ij->i', e, gamma), rtol=0.0,
                               atol=EXACT)
    np.testing.assert_allclose(run.errors[:, 2], np.einsum('ij,ij->i', e, sigma), rtol=0.0,
                               atol=EXACT)
    np.testing.assert_allclose(run.errors[:, 3], -beta, rtol=0.0, atol=EXACT)
    if not correction:
        # Displaced sideways by d and turned by beta: the closed forms of the module docstring.
        d = offset(run.times)[0]
        np.testing.assert_allclose(run.errors[:, 1], -d * np.sin(beta), rtol=0.0, atol=EXACT)
        np.testing.assert_allclose(run.errors[:, 2], -d * np.cos(beta), rtol=0.0, atol=EXACT)
        assert math.isclose(run.peak_position_error, float(np.max(np.abs(d))), rel_tol=1e-9)
    # Final errors of the last pose (truth or odometry) against the goal = the plan's end.
    d_end, beta_end = offset(np.array([LAST]))
    assert math.isclose(run.final_position_error, d_end[0], rel_tol=1e-9)
    assert math.isclose(run.final_heading_error, beta_end[0], rel_tol=1e-9)
    assert push_spans(run) == [PUSH[:2]]
    np.testing.assert_array_equal(run.disturbances[0][1], PUSH[2])


def test_a_bag_without_a_plan_says_so(tmp_path):
    write_bag(tmp_path / 'run', plan=False)
    with pytest.raises(BagError, match='plan_trajectory'):
        read(tmp_path / 'run')


def test_the_comparison_figure_draws_the_bags(tmp_path):
    write_bag(tmp_path / 'a')
    write_bag(tmp_path / 'b', truth=True)
    runs = {'open loop': read(tmp_path / 'a'), 'feedback': read(tmp_path / 'b')}
    figure = comparison_figure(runs, 'test')
    ax_path, ax_position, ax_heading = figure.axes
    labels = [f'{name}: final {offset(np.array([LAST]))[0][0] * 1e3:.3g} mm, '
              f'{math.degrees(offset(np.array([LAST]))[1][0]):.3g} deg' for name in runs]
    # Path: the plan dashed, then each run, on x and y (the plane z = 0).
    plan, *paths = ax_path.get_lines()
    assert plan.get_label() == 'plan'
    np.testing.assert_array_equal(plan.get_xdata(), runs['open loop'].plan_points[:, 0])
    np.testing.assert_array_equal(plan.get_ydata(), runs['open loop'].plan_points[:, 1])
    assert [line.get_label() for line in paths] == labels
    for line, run in zip(paths, runs.values()):
        np.testing.assert_array_equal(line.get_xdata(), run.positions[:, 0])
        np.testing.assert_array_equal(line.get_ydata(), run.positions[:, 1])
    d, beta = offset(runs['feedback'].times)
    for ax, expected in ((ax_position, np.maximum(np.abs(d), 1e-9) * 1e3),
                         (ax_heading, np.maximum(np.degrees(beta), 1e-9))):
        lines = ax.get_lines()
        assert [line.get_label() for line in lines] == labels
        for line in lines:
            np.testing.assert_allclose(line.get_xdata(), runs['feedback'].times)
            np.testing.assert_allclose(line.get_ydata(), expected, rtol=1e-6)
        spans = [p for p in ax.patches if isinstance(p, (Polygon, Rectangle))]
        assert len(spans) == 1
        xs = spans[0].get_xy()[:, 0] if isinstance(spans[0], Polygon) else \
            [spans[0].get_x(), spans[0].get_x() + spans[0].get_width()]
        assert (min(xs), max(xs)) == pytest.approx(PUSH[:2])
        assert 'push' in [t.get_text() for t in ax.get_legend().get_texts()]


def test_the_comparison_figure_marks_the_corrections(tmp_path):
    write_bag(tmp_path / 'a')
    write_bag(tmp_path / 'b', correction=True)
    runs = {'open loop': read(tmp_path / 'a'), 'feedback': read(tmp_path / 'b')}
    figure = comparison_figure(runs, 'test')
    for ax in figure.axes[1:]:
        errors, feedback, marks = ax.get_lines()[:2], ax.get_lines()[1], ax.get_lines()[2:]
        assert len(errors) == 2
        assert [(list(m.get_xdata()), m.get_color()) for m in marks] == [
            ([CORRECTION, CORRECTION], feedback.get_color())]
        assert 'correction starts' in [t.get_text() for t in ax.get_legend().get_texts()]
