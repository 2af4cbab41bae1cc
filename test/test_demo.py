"""
``rolling-disk demo --example sphere --fast`` end to end: exit code, bag, figures, metrics.

The bag is read back with rosbags' AnyReader (not the package's reader), the goal is taken from
the paper (section III), and the final errors are recomputed here from the last
odometry message: position distance, and the angle between the pose's x axis (from the
quaternion, by the standard formula written out here) and the goal heading.
"""

import json
import math
from pathlib import Path

from cli_runner import wait_for_exit
from conftest import ROS_TEST_ENV  # noqa: F401 - conftest sets the network env first
import numpy as np
import pytest
from rolling_disk_ros.cli.main import main
from rosbags.highlevel import AnyReader
import yaml

#: The paper's sphere example goal (section V-C).
GOAL_POSITION = np.array([math.sqrt(2.0), -math.sqrt(2.0), 0.0])
GOAL_HEADING = np.array([1.0, 1.0, 0.0]) / math.sqrt(2.0)
#: The demo succeeds when its last odometry lies within 1 mm of the goal.
POSITION_TOLERANCE = 1e-3
#: 0.1 degree, as the planner's acceptance.
HEADING_TOLERANCE = math.radians(0.1)
#: Wall-clock limit for the whole demo [s] (start-up on a busy machine dominates).
DEMO_TIMEOUT = 360.0
CONFIG = Path(__file__).parent.parent / 'config'


def _x_axis(q):
    """First column of the rotation matrix of the unit quaternion (x, y, z, w)."""
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)])


@pytest.mark.ros
@pytest.mark.slow
def test_demo_sphere_fast(tmp_path, start_executable, capsys):
    out = tmp_path / 'demo'
    code, _, demo = _run_demo(start_executable, '--example', 'sphere', '--out', str(out))
    assert code == 0, f'{demo.describe()}\n{demo.stdout()}'
    assert 'SUCCEEDED' in demo.stdout()

    bag = out / 'bag'
    metadata = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert metadata['version'] == 9 and metadata['storage_identifier'] == 'mcap'
    assert all(name.endswith('.mcap') for name in metadata['relative_file_paths'])
    with AnyReader([bag]) as reader:
        odom = [c for c in reader.connections if c.topic == '/odom']
        last = max((reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(odom)),
                   key=lambda m: (m.header.stamp.sec, m.header.stamp.nanosec))
        efforts = [c for c in reader.connections if c.topic == '/effort_controller/commands']
        torques = np.array([reader.deserialize(raw, c.msgtype).data
                            for c, _, raw in reader.messages(efforts)])
    p, q = last.pose.pose.position, last.pose.pose.orientation
    position = np.array([p.x, p.y, p.z])
    heading = _x_axis(np.array([q.x, q.y, q.z, q.w]))
    position_error = float(np.linalg.norm(position - GOAL_POSITION))
    heading_error = math.atan2(float(np.linalg.norm(np.cross(heading, GOAL_HEADING))),
                               float(heading @ GOAL_HEADING))
    assert position_error < POSITION_TOLERANCE
    assert heading_error < HEADING_TOLERANCE
    # The bridge ran: its torque and adhesion figures are there too.
    assert {p.name for p in out.glob('*.png')} == {
        'position.png', 'frame.png', 'inputs_rates.png', 'path3d.png', 'torques.png',
        'adhesion.png'}

    capsys.readouterr()
    assert main(['analyze', str(bag), '--json', '--out', str(tmp_path / 'again')]) == 0
    metrics = json.loads(capsys.readouterr().out)
    assert metrics['position_error_m'] == pytest.approx(position_error, rel=1e-9, abs=1e-15)
    assert metrics['heading_error_rad'] == pytest.approx(heading_error, rel=1e-6, abs=1e-12)
    assert metrics['surface'] == {'kind': 'sphere', 'radius': 2.0, 'center': [0.0, 0.0, 0.0]}
    assert metrics['surface_source'] == 'topic surface_description'
    assert metrics['residuals']['max_distance_m'] < 1e-9
    # The bridge's torques: the analysis's peaks are the bag's, and the wheel did work.
    assert torques.shape[1] == 2 and np.max(np.abs(torques[:, 0])) > 0.0
    assert list(metrics['peak_torques'].values()) == pytest.approx(
        np.max(np.abs(torques), axis=0).tolist(), rel=1e-12)
    assert json.loads((out / 'metrics.json').read_text())['position_error_m'] == \
        pytest.approx(position_error, rel=1e-9, abs=1e-15)
    assert Path(metrics['bag']) == bag


def _config_with_bridge_parameters(tmp_path, **parameters):
    """config/sphere.yaml plus a /**/command_bridge section with these parameters."""
    document = yaml.safe_load((CONFIG / 'sphere.yaml').read_text())
    document['/**/command_bridge'] = {'ros__parameters': parameters}
    path = tmp_path / 'sphere_bridge.yaml'
    path.write_text(yaml.safe_dump(document))
    return path


def _run_demo(start_executable, *args):
    """Run ``rolling-disk demo --fast ARGS``; return its code, its stderr reasons, the process."""
    demo = start_executable('rolling-disk', 'demo', '--fast', *args)
    code = wait_for_exit(demo, DEMO_TIMEOUT)
    reasons = [line for line in demo.stderr().splitlines() if line.startswith('rolling-disk')]
    return code, reasons, demo


@pytest.mark.ros
@pytest.mark.parametrize('case', ['exits', 'silent'])
def test_demo_fails_without_a_working_bridge(tmp_path, start_executable, case):
    """A bridge refusing its parameters, or publishing its torques elsewhere: exit 1, one line."""
    parameters = {'exits': {'publish_rate': 0.0}, 'silent': {'controller_name': 'elsewhere'}}
    config = _config_with_bridge_parameters(tmp_path, **parameters[case])
    # A silent bridge is given 5 s instead of the default 30 (--bridge-wait).
    code, reasons, demo = _run_demo(start_executable, '--example', str(config),
                                    '--bridge-wait', '5', '--out', str(tmp_path / 'demo'))
    assert code == 1, f'{demo.describe()}\n{demo.stdout()}'
    assert len(reasons) == 1, demo.describe()
    assert 'Traceback' not in demo.stderr() and '--no-bridge' in reasons[0]
    expected = {'exits': 'bridge exited with code', 'silent':
                'published no torque on /effort_controller/commands in 5 s'}[case]
    assert expected in reasons[0], reasons
    assert 'SUCCEEDED' not in demo.stdout()


@pytest.mark.ros
@pytest.mark.slow
def test_demo_runs_without_the_bridge_when_told(tmp_path, start_executable):
    out = tmp_path / 'demo'
    code, reasons, demo = _run_demo(start_executable, '--example', 'sphere', '--no-bridge',
                                    '--out', str(out))
    assert code == 0, f'{demo.describe()}\n{demo.stdout()}'
    assert reasons == [] and 'bridge not started (--no-bridge)' in demo.stdout()
    with AnyReader([out / 'bag']) as reader:
        # The demo's own node subscribes to the torques: the topic exists, with no message.
        bridge_messages = sum(c.msgcount for c in reader.connections
                              if c.topic in ('/effort_controller/commands', '/magnet/force'))
        odom = [c for c in reader.connections if c.topic == '/odom']
        last = max((reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages(odom)),
                   key=lambda m: (m.header.stamp.sec, m.header.stamp.nanosec))
    assert bridge_messages == 0
    p = last.pose.pose.position
    assert np.linalg.norm(np.array([p.x, p.y, p.z]) - GOAL_POSITION) < POSITION_TOLERANCE
