"""
Check the safety set-up and the helpers the tests share.

The helpers: conftest.py's process fixture, and the modules beside it (graph_probe, cli_runner,
bag_builders, geometry_helpers, robots) where they compute something.
"""

import dataclasses
import math
import os
import sys
import textwrap
import time

from bag_builders import odometry, pose, topic_writer, yaw_quaternion
from cli_runner import wait_for_exit
import conftest
from geometry_helpers import signed_angle, tangent_unit, unit
from graph_probe import quaternion_x_axis, spin_until
import numpy as np
import pytest
from robots import bridge_robot, NO_RESISTANCES, strong_robot


def test_ros_traffic_stays_on_localhost(ros_env):
    for env in (os.environ, ros_env):
        assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'
        assert 0 <= int(env['ROS_DOMAIN_ID']) <= 101
        assert 'ROS_LOCALHOST_ONLY' not in env
        assert 'ROS_STATIC_PEERS' not in env
    assert ros_env['PYTHONUNBUFFERED'] == '1'
    assert not conftest.RCLPY_IMPORTED_BEFORE_CONFTEST, 'rclpy was imported before conftest.py'


def test_executables_match_setup_py():
    with open(os.path.join(conftest.REPO_ROOT, 'setup.py')) as f:
        setup_py = f.read()
    for name, module in conftest.EXECUTABLES.items():
        assert "'%s = %s:main'" % (name, module) in setup_py


def test_start_executable_stops_with_sigint_then_sigkill(start_executable, ros_env, tmp_path):
    (tmp_path / 'polite.py').write_text(textwrap.dedent("""\
        import sys, time
        def main():
            print('up', file=sys.stderr)
            try:
                time.sleep(60)
            except KeyboardInterrupt:
                return 3
        """))
    (tmp_path / 'stubborn.py').write_text(textwrap.dedent("""\
        import signal, sys, time
        def main():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            print('up', file=sys.stderr)
            time.sleep(60)
        """))
    ros_env['PYTHONPATH'] = str(tmp_path) + os.pathsep + ros_env['PYTHONPATH']
    procs = [start_executable(name, env=ros_env) for name in ('polite', 'stubborn')]
    for proc in procs:
        _wait_for(lambda: 'up' in proc.stderr(), proc)
        assert proc.poll() is None, proc.describe()
    assert procs[0].stop() == 3, procs[0].describe()
    assert procs[1].stop(timeout=0.5) == -9, procs[1].describe()
    assert procs[0].argv[0] == sys.executable


def _wait_for(condition, proc, timeout=20.0):
    deadline = time.monotonic() + timeout
    while not condition():
        assert time.monotonic() < deadline and proc.poll() is None, proc.describe()
        time.sleep(0.05)


def test_signed_angle_is_the_rotation_about_the_normal():
    # b is a turned by theta about n (Rodrigues' formula); a carries a component along n.
    rng = np.random.default_rng(7)
    for theta in (-3.0, -math.pi / 2, -1e-3, 0.0, 0.4, math.pi / 2, 3.0):
        n = unit(rng.normal(size=3))
        e1 = tangent_unit(rng.normal(size=3), n)
        assert abs(e1 @ n) < 1e-15 and np.linalg.norm(e1) == pytest.approx(1.0, abs=1e-15)
        b = math.cos(theta) * e1 + math.sin(theta) * np.cross(n, e1)
        a = 2.5 * e1 + 0.7 * n
        assert signed_angle(a, b, n) == pytest.approx(theta, abs=1e-12)
        assert signed_angle(a, b, -n) == pytest.approx(-theta, abs=1e-12)


def test_bag_messages_carry_the_numbers_given(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    stamp = 1_700_000_000_123_456_789
    yaw = 2.0
    with Writer(tmp_path / 'bag', version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        put = topic_writer(writer, {'odom': 'nav_msgs/msg/Odometry'}, '/robot')
        put('odom', stamp + 5, odometry(stamp, pose((1.0, -2.0, 0.5), yaw_quaternion(yaw)),
                                        linear=(0.1, 0.0, 0.0), angular=(0.0, 0.0, -0.3)))
    with AnyReader([tmp_path / 'bag']) as reader:
        [(connection, receive, raw)] = list(reader.messages())
        message = reader.deserialize(raw, connection.msgtype)
    assert connection.topic == '/robot/odom' and receive == stamp + 5
    written = message.header.stamp
    assert (written.sec, written.nanosec) == (1_700_000_000, 123_456_789)
    assert message.header.frame_id == 'odom' and message.child_frame_id == 'base_link'
    position = message.pose.pose.position
    assert (position.x, position.y, position.z) == (1.0, -2.0, 0.5)
    np.testing.assert_allclose(quaternion_x_axis(message.pose.pose.orientation),
                               [math.cos(yaw), math.sin(yaw), 0.0], atol=1e-15)
    twist = message.twist.twist
    assert (twist.linear.x, twist.angular.z) == (0.1, -0.3)


def test_bridge_robot_has_the_bridges_declared_defaults():
    from rolling_disk_ros.core.robot.parameter_specs import robot_defaults, robot_parameters
    declared = robot_parameters(robot_defaults(), 0.2)
    ours = bridge_robot(mass=declared.mass)
    for field in dataclasses.fields(declared):
        mine, theirs = getattr(ours, field.name), getattr(declared, field.name)
        if field.name == 'magnet':
            assert (mine.gain, mine.saturation_force) == (theirs.gain, theirs.saturation_force)
        else:
            np.testing.assert_array_equal(mine, theirs, err_msg=field.name)
    assert all(getattr(strong_robot(), name) > getattr(declared, name)
               for name in ('max_wheel_torque', 'max_steer_torque', 'max_magnet_force'))
    assert strong_robot().rolling_resistance_arm == strong_robot().contact_patch_radius == 0.0
    assert bridge_robot(**NO_RESISTANCES).rolling_resistance_arm == 0.0


class _Executor:
    """Counts spins; the condition of the tests below reads the count."""

    def __init__(self):
        self.spins = 0

    def spin_once(self, timeout_sec):
        self.spins += 1


class _Process:
    name = 'stand-in'

    def __init__(self, code=None):
        self.code = code

    def poll(self):
        return self.code

    def describe(self):
        return f'stand-in (exit code {self.code})'


def test_spin_until_spins_until_the_condition_and_fails_on_an_exit_or_the_deadline():
    executor = _Executor()
    spin_until(executor, [_Process()], lambda: executor.spins >= 3, 'three spins')
    assert executor.spins == 3
    with pytest.raises(AssertionError, match=r'stand-in exited\nstand-in \(exit code 1\)'):
        spin_until(_Executor(), [_Process(1)], lambda: False, 'nothing')
    with pytest.raises(AssertionError, match='timed out waiting for nothing'):
        spin_until(_Executor(), [_Process()], lambda: False, 'nothing', timeout=0.05)


def test_wait_for_exit_returns_the_code_or_fails_at_the_deadline(start_executable, ros_env,
                                                                 tmp_path):
    (tmp_path / 'quick.py').write_text('def main():\n    return 5\n')
    (tmp_path / 'slow.py').write_text('import time\ndef main():\n    time.sleep(60)\n')
    ros_env['PYTHONPATH'] = str(tmp_path) + os.pathsep + ros_env['PYTHONPATH']
    assert wait_for_exit(start_executable('quick', env=ros_env), 20.0) == 5
    slow = start_executable('slow', env=ros_env)
    with pytest.raises(pytest.fail.Exception, match='slow did not finish in 0.2 s'):
        wait_for_exit(slow, 0.2)
    assert slow.poll() is None
