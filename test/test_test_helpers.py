"""Check the safety set-up and the process helper that test/conftest.py gives other tests."""

import os
import sys
import textwrap
import time

import conftest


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
