"""
``rolling-disk demo --example flat --model dynamic --fast``: the bridge's torques drive the disk.

The bag is read back with rosbags' AnyReader: the simulator's ``simulator: contact`` statuses
must all say ``stick`` with the traction within the friction limit (checked here from their
values), and the demo's contact figure and metrics must say the same. The goal itself is not
reached: the bridge's torques are held for its 10 ms period, which leaves the paper's fast
flat maneuver about 0.18 m off (docs/simulator.md), so the demo exits 1.
"""

import json

from conftest import ROS_TEST_ENV  # noqa: F401 - conftest sets the network env first
import pytest
from rosbags.highlevel import AnyReader

#: Wall-clock limit for the whole demo [s].
DEMO_TIMEOUT = 360.0


@pytest.mark.ros
@pytest.mark.slow
def test_demo_flat_dynamic(tmp_path, start_executable):
    out = tmp_path / 'demo'
    demo = start_executable('rolling-disk', 'demo', '--example', 'flat', '--model', 'dynamic',
                            '--fast', '--out', str(out))
    try:
        code = demo.popen.wait(DEMO_TIMEOUT)
    except Exception:  # noqa: B902 - TimeoutExpired: report with the demo's output
        pytest.fail(f'demo did not finish in {DEMO_TIMEOUT} s\n{demo.describe()}\n'
                    f'{demo.stdout()}')
    assert code == 1, f'{demo.describe()}\n{demo.stdout()}'
    assert 'contact: 0 slip events' in demo.stdout(), demo.stdout()
    statuses = []
    with AnyReader([out / 'bag']) as reader:
        diagnostics = [c for c in reader.connections if c.topic == '/diagnostics']
        for connection, _, raw in reader.messages(diagnostics):
            message = reader.deserialize(raw, connection.msgtype)
            statuses += [s for s in message.status if s.name == 'simulator: contact']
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
