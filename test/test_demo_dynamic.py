"""
``rolling-disk demo --example flat --model dynamic --fast``: the bridge's torques drive the disk.

The bag is read back with rosbags' AnyReader: the simulator's ``simulator: contact`` statuses
must all say ``stick`` with the traction within the friction limit (checked here from their
values), and the demo's contact figure and metrics must say the same. The goal is reached: the
bridge at 200 Hz with command_lead half its period leaves the paper's fast flat maneuver 0.25 mm
off (offline: ``rolling-disk simulate --example flat --model dynamic --control-rate 200
--bridge-lead 0.0025``), within the demo's 1 mm, so the demo exits 0.

On the wall with a magnet 30 % weaker than the bridge believes (``--plant-param``), the robot
slips at once: the bag's contact statuses, the metrics and the contact figure show it, and the
demo exits 1.
"""

import json

from cli_runner import wait_for_exit
from conftest import ROS_TEST_ENV  # noqa: F401 - conftest sets the network env first
import pytest
from rosbags.highlevel import AnyReader

#: The wall example's robot [kg] and gravity [m/s^2] (config/wall.yaml).
M_WALL, G = 2.0, 9.81
#: Wall-clock limit for the whole demo [s].
DEMO_TIMEOUT = 360.0


def contact_statuses(bag):
    """Return the simulator's contact statuses in the bag."""
    statuses = []
    with AnyReader([bag]) as reader:
        diagnostics = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(diagnostics):
            message = reader.deserialize(raw, connection.msgtype)
            statuses += [s for s in message.status if s.name == 'simulator: contact']
    return statuses


def run_demo(start_executable, out, *args):
    """Run ``rolling-disk demo ARGS --model dynamic --fast``; return the process and its code."""
    demo = start_executable('rolling-disk', 'demo', *args, '--model', 'dynamic', '--fast',
                            '--out', str(out))
    return demo, wait_for_exit(demo, DEMO_TIMEOUT)


@pytest.mark.ros
@pytest.mark.slow
def test_demo_flat_dynamic(tmp_path, start_executable):
    out = tmp_path / 'demo'
    demo, code = run_demo(start_executable, out, '--example', 'flat')
    assert code == 0, f'{demo.describe()}\n{demo.stdout()}'
    assert 'contact: 0 slip events' in demo.stdout(), demo.stdout()
    statuses = contact_statuses(out / 'bag')
    assert len(statuses) > 100
    for status in statuses:
        values = {kv.key: float(kv.value) for kv in status.values}
        assert status.message == 'stick'
        assert values['traction'] <= values['friction_limit'] + 1e-9, values
        assert values['slip_speed'] == 0.0
    assert max(float(kv.value) for s in statuses for kv in s.values
               if kv.key == 'traction') > 1.0        # the roll did load the contact
    assert (out / 'contact.png').is_file()
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['slip_events'] == 0
    assert [e['mode'] for e in metrics['contact_events']] == ['stick']


@pytest.mark.ros
@pytest.mark.slow
def test_demo_wall_with_a_weak_magnet_slips(tmp_path, start_executable):
    out = tmp_path / 'demo'
    demo, code = run_demo(start_executable, out, '--example', 'wall', '--plant-param',
                          'magnet_gain=14', '--plant-param', 'magnet_saturation_force=70')
    assert code == 1, f'{demo.describe()}\n{demo.stdout()}'
    # The bridge holds with F = SF m |g| / mu = 49 N, so that mu_s F = 24.5 N carries
    # m |g| = 19.6 N; the weak magnet's 0.7 F = 34.3 N gives mu_s 0.7 F = 17.2 N < m |g|.
    statuses = contact_statuses(out / 'bag')
    slipping = [s for s in statuses if s.message.startswith('slip')]
    assert slipping, {s.message for s in statuses}
    for status in slipping:
        values = {kv.key: float(kv.value) for kv in status.values}
        assert values['friction_limit'] < M_WALL * G, values
    metrics = json.loads((out / 'metrics.json').read_text())
    assert metrics['slip_events'] >= 1
    assert 'slip' in [e['mode'] for e in metrics['contact_events']]
    assert (out / 'contact.png').is_file()
