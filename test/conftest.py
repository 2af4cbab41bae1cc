"""
Shared test set-up: keep every ROS 2 node on this machine, and start nodes safely.

A ROS 2 node sends DDS discovery traffic out of every network interface by default.
Nothing may leave the machines this suite runs on, and parallel runs (two CI jobs, a
developer's demo) must not see each other's topics. So, at import time, before any test
module can import rclpy (pytest imports conftest.py first; the middleware reads these
variables when a context is created), this module:

- sets ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (Jazzy: discovery stays on loopback);
- sets a ROS_DOMAIN_ID of the suite's own: ROS_DOMAIN_ID_TEST if given, otherwise
  1 + pid % 100, so that concurrent runs rarely share a domain; each pytest-xdist worker
  of a run gets a domain of its own (:func:`_domain_id`);
- removes ROS_LOCALHOST_ONLY (deprecated in Jazzy, and it conflicts with the above) and
  the variables that would point discovery at other hosts (static peers, a discovery
  server, a Fast DDS XML profile).

It also runs BLAS and OpenMP single-threaded (OPENBLAS_NUM_THREADS, OMP_NUM_THREADS,
MKL_NUM_THREADS = 1, unless already set), here and in every node the tests start: the core's
arrays are small, and OpenBLAS' worker threads spin on two busy cores (the polyline
references of test_geodesic.py took 9 times the CPU time with two threads).

Subprocesses inherit os.environ; the ``ros_env`` fixture returns it as a dict.

Every test that starts a ROS node carries the ``ros`` marker, so that
``-m 'not ros and not slow'`` is a selection without nodes: a test without it that starts
a package executable (``start_executable``) or calls ``rclpy.init`` (a graph_probe.Probe)
fails and says so.

Under pytest-xdist (``-n 2 --dist loadgroup``, as .ci/run runs the suite) the tests go to
the workers one by one, except the groups of :data:`XDIST_GROUPS`: the modules whose live
graphs keep a core busy run on one worker, one after the other (two of them at once would
starve each other's sim time on two cores), and a module that builds something once (a
module- or session-scoped fixture) runs on one worker, so the other never waits for it.
"""

import os
import signal
import subprocess
import sys

from hypothesis import settings
import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _domain_id(environ):
    """
    Return this test process's ROS_DOMAIN_ID, 1 to 100 (a text).

    ROS_DOMAIN_ID_TEST if given, otherwise 1 + pid % 100. A pytest-xdist worker (gw0, gw1, ...)
    takes the run's base (ROS_DOMAIN_ID_TEST, otherwise derived from the run's id, the same in
    every worker) plus its own index, so no two workers of one run share a domain.
    """
    worker = environ.get('PYTEST_XDIST_WORKER')
    if worker is None:
        return environ.get('ROS_DOMAIN_ID_TEST', str(1 + os.getpid() % 100))
    if 'ROS_DOMAIN_ID_TEST' in environ:
        base = int(environ['ROS_DOMAIN_ID_TEST']) - 1
    else:
        base = int(environ.get('PYTEST_XDIST_TESTRUNUID', '0'), 16)
    return str(1 + (base + int(worker.lstrip('gw'))) % 100)


ROS_TEST_ENV = {
    'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
    'ROS_DOMAIN_ID': _domain_id(os.environ),
}
_UNSAFE_VARIABLES = (
    'ROS_LOCALHOST_ONLY',
    'ROS_STATIC_PEERS',
    'ROS_DISCOVERY_SERVER',
    'FASTRTPS_DEFAULT_PROFILES_FILE',
    'FASTDDS_DEFAULT_PROFILES_FILE',
)

# Property-based and fuzz tests are reproducible everywhere: a fixed seed and no example
# database, so CI runs exactly the examples a developer ran (tests may lower max_examples).
settings.register_profile('reproducible', derandomize=True, database=None, deadline=None)
settings.load_profile('reproducible')

RCLPY_IMPORTED_BEFORE_CONFTEST = 'rclpy' in sys.modules
# Before numpy: OpenBLAS reads its thread count once, when numpy loads it.
for _name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_name, '1')
os.environ.update(ROS_TEST_ENV)
for _name in _UNSAFE_VARIABLES:
    os.environ.pop(_name, None)

#: Test module -> xdist_group of its tests (see the module docstring).
XDIST_GROUPS = {
    **dict.fromkeys(('test_closed_loop_graph', 'test_demo', 'test_demo_dynamic',
                     'test_demo_scenario', 'test_dynamic_graph', 'test_feedback_graph',
                     'test_graph'), 'busy_graphs'),
    # A colcon build per parameter; the torus plan; the stand-in tf2_msgs build.
    **{name: name for name in ('test_colcon_build', 'test_tracking', 'test_viz')},
}

# Executable name (as in setup.py console_scripts) -> module whose main() it runs.
EXECUTABLES = {
    'rolling-disk': 'rolling_disk_ros.cli.main',
    'simulator': 'rolling_disk_ros.nodes.simulator',
    'planner': 'rolling_disk_ros.nodes.planner',
    'command_bridge': 'rolling_disk_ros.nodes.command_bridge',
}


def pytest_collection_modifyitems(config, items):
    """Put the tests of XDIST_GROUPS' modules in their groups."""
    for item in items:
        module = getattr(item, 'module', None)
        group = XDIST_GROUPS.get(module.__name__ if module else None)
        if group is not None:
            item.add_marker(pytest.mark.xdist_group(group))


@pytest.fixture(autouse=True)
def _nodes_only_in_ros_tests(request):
    """Fail a test without the ``ros`` marker that calls rclpy.init (starts a node here)."""
    if request.node.get_closest_marker('ros') is not None or 'rclpy' not in sys.modules:
        yield
        return
    rclpy = sys.modules['rclpy']
    init = rclpy.init

    def refuse(*args, **kwargs):
        pytest.fail(f'{request.node.nodeid} calls rclpy.init but is not marked ros')

    rclpy.init = refuse
    try:
        yield
    finally:
        rclpy.init = init


@pytest.fixture
def ros_env():
    """Return a fresh copy of the environment for subprocesses that may start nodes."""
    env = dict(os.environ)
    env.update(ROS_TEST_ENV)
    for name in _UNSAFE_VARIABLES:
        env.pop(name, None)
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    # Import the package from this source tree even when it is not installed.
    env['PYTHONPATH'] = os.pathsep.join(
        [REPO_ROOT] + [p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p])
    return env


class PackageProcess:
    """A package executable running as a subprocess, with its output in files."""

    def __init__(self, name, args, env, cwd, log_dir):
        self.name = name
        self._stdout_path = os.path.join(log_dir, '%s.%d.stdout' % (name, id(self)))
        self._stderr_path = os.path.join(log_dir, '%s.%d.stderr' % (name, id(self)))
        # Run main() the way the console script does, without needing an install.
        module = EXECUTABLES.get(name, name)
        code = 'import sys; from %s import main; sys.exit(main())' % module
        self.argv = [sys.executable, '-c', code, *args]
        with open(self._stdout_path, 'wb') as out, open(self._stderr_path, 'wb') as err:
            self.popen = subprocess.Popen(
                self.argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                env=env, cwd=cwd, start_new_session=True)

    def poll(self):
        """Return the exit code, or None while it runs."""
        return self.popen.poll()

    def stdout(self):
        """Return everything it has written to stdout so far."""
        with open(self._stdout_path, errors='replace') as f:
            return f.read()

    def stderr(self):
        """Return everything it has written to stderr so far."""
        with open(self._stderr_path, errors='replace') as f:
            return f.read()

    def describe(self):
        """Return a text for assertion messages: command, exit code and stderr."""
        return '%s (exit code %s)\n--- stderr ---\n%s' % (
            self.name, self.popen.poll(), self.stderr()[-5000:])

    def stop(self, timeout=10.0):
        """Send SIGINT, then SIGKILL to its process group after timeout s; return the code."""
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                pass
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait()
        return self.popen.returncode


@pytest.fixture
def start_executable(request, ros_env, tmp_path):
    """
    Start package executables by name; stop them all (SIGINT, then SIGKILL) at teardown.

    The name is a key of EXECUTABLES or any module with a main(). For example
    ``proc = start_executable('simulator', '--ros-args', '-p', 'rate:=50.0')`` returns a
    PackageProcess; use ``proc.describe()`` in assertion messages. Keyword arguments
    ``env`` and ``cwd`` override the defaults (``ros_env`` and the test's tmp_path). A
    package executable may start only in a test marked ``ros``.
    """
    started = []

    def start(name, *args, env=None, cwd=None):
        package = name in EXECUTABLES or name in EXECUTABLES.values()
        if package and request.node.get_closest_marker('ros') is None:
            pytest.fail(f'{request.node.nodeid} starts {name} but is not marked ros')
        proc = PackageProcess(
            name, args, ros_env if env is None else env,
            str(tmp_path) if cwd is None else cwd, str(tmp_path))
        started.append(proc)
        return proc

    yield start
    for proc in reversed(started):
        proc.stop()
        # Shown by pytest only when the test failed.
        print(proc.describe(), file=sys.stderr)


@pytest.fixture(scope='session')
def tf2_msgs_prefix():
    """
    Make tf2_msgs importable; return the prefix of the stand-in built for the tests, or None.

    A ROS 2 install has tf2_msgs (None then); with the PyPI wheels only, test/tf2_msgs_stub.py
    builds a TFMessage-only tf2_msgs from the interface generators of the 'test' extra (cached
    in build/test_interfaces/). A failed build fails the tests that need TF, with the reason.
    """
    import importlib.util
    if importlib.util.find_spec('tf2_msgs') is not None:
        return None
    import tf2_msgs_stub
    try:
        prefix = tf2_msgs_stub.build()
    except tf2_msgs_stub.BuildError as error:
        pytest.fail(f'cannot build the stand-in tf2_msgs: {error}')
    tf2_msgs_stub.activate(prefix)
    return prefix


@pytest.fixture
def tf_env(ros_env, tf2_msgs_prefix):
    """Return ``ros_env`` for subprocesses that import tf2_msgs (the simulator with TF)."""
    if tf2_msgs_prefix is None:
        return ros_env
    import tf2_msgs_stub
    return tf2_msgs_stub.subprocess_env(tf2_msgs_prefix, ros_env)
