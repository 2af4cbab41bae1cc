"""
The offline tools run where ROS 2 is not installed (README, "Simulate offline").

``rolling-disk simulate`` (with the dynamic model too), ``plan``, ``reach`` and the closed-loop
scenarios need only the ROS-free core and the robot parameters' defaults
(core/robot/parameter_specs.py). Each runs here in a fresh interpreter whose first import hook
refuses rclpy and every ROS message and client package, as on a machine without ROS; the same
hook is checked to refuse them.
"""

import json
import os
import subprocess
import sys
import textwrap

import pytest
from test_core_is_ros_free import FORBIDDEN

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: What the child cannot import: the core's forbidden packages and the other ROS ones the
#: package uses.
BLOCKED = sorted(FORBIDDEN | {'lifecycle_msgs', 'rosbag2_py', 'rosidl_parser', 'tf2_msgs',
                              'visualization_msgs'})
#: Run first in the child: an import hook ahead of every other that refuses BLOCKED.
PRELUDE = textwrap.dedent(f"""\
    import sys
    BLOCKED = set({BLOCKED!r})


    class NoRos:
        def find_spec(self, name, path=None, target=None):
            if name.split('.')[0] in BLOCKED:
                raise ModuleNotFoundError(f'{{name}} is blocked: no ROS here', name=name)
            return None


    sys.meta_path.insert(0, NoRos())
    """)
#: Run last in the child: nothing of ROS was loaded by another way.
POSTLUDE = textwrap.dedent("""\
    loaded = sorted(m for m in sys.modules if m.split('.')[0] in BLOCKED)
    assert not loaded, loaded
    """)


def run_without_ros(code, *args, cwd=None):
    """Run ``code`` after the blocking prelude in a fresh interpreter; return the result."""
    env = dict(os.environ, PYTHONPATH=REPO_ROOT)
    return subprocess.run([sys.executable, '-c', PRELUDE + code + POSTLUDE, *args],
                          cwd=cwd or REPO_ROOT, env=env, capture_output=True, text=True,
                          timeout=300)


def rolling_disk(tmp_path, *args):
    """Run ``rolling-disk ARGS`` without ROS; return its JSON output (asserting success)."""
    code = textwrap.dedent("""\
        from rolling_disk_ros.cli.main import main
        code = main(sys.argv[1:])
        assert code == 0, code
        """)
    result = run_without_ros(code, *args, '--json', cwd=str(tmp_path))
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.mark.parametrize('module', ['rclpy', 'rclpy.node', 'std_msgs.msg', 'rcl_interfaces.msg',
                                    'geometry_msgs.msg', 'ament_index_python.packages'])
def test_the_prelude_blocks_ros(module):
    result = run_without_ros(f'import {module}\n')
    assert result.returncode != 0
    assert f"{module.split('.')[0]} is blocked" in result.stderr


def test_the_prelude_lets_everything_else_through():
    result = run_without_ros('import json, numpy, scipy, yaml\n')
    assert result.returncode == 0, result.stderr


def test_simulate_the_wall_with_the_dynamic_model_without_ros(tmp_path):
    # (A phase time of 1 s instead of the file's 3 s: a third of the CPU time.)
    result = rolling_disk(tmp_path, 'simulate', '--example', 'wall', '--model', 'dynamic',
                          '--phase-time', '1')
    assert result['model'] == 'dynamic' and result['phase_time'] == 1.0
    assert result['final_mode'] in ('stick', 'slip', 'detached')


def test_plan_without_ros(tmp_path):
    result = rolling_disk(tmp_path, 'plan', '1', '1', '0', '--example', 'flat', '--phase-time',
                          'auto')
    assert result['phase_time'] > 0.0 and result['min_margin'] >= 0.0


def test_reach_without_ros(tmp_path):
    result = rolling_disk(tmp_path, 'reach', '--example', 'flat', '--grid', '3', '--out',
                          str(tmp_path / 'map'))
    assert len(result['results']) == 9
    assert (tmp_path / 'map' / 'reach.csv').is_file()


def test_the_scenarios_without_ros():
    code = textwrap.dedent("""\
        from rolling_disk_ros.scenarios import SCENARIOS, world
        w = world(SCENARIOS['wall_heavier'])
        assert w.believed.mass == 2.0 and w.actual.mass == 2.4, (w.believed.mass, w.actual.mass)
        """)
    result = run_without_ros(code)
    assert result.returncode == 0, result.stderr
