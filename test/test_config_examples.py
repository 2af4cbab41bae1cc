"""
Every shipped config's example maneuver is feasible for the robot the config sets.

The demo (and ``rolling-disk simulate --example NAME``) runs the command bridge on each config's
example goal at its own phase time, with the robot parameters of the same file (the bridge's
defaults for the others). Offline and without ROS running, as ``rolling-disk plan`` does: the
planned maneuver run through the bridge's torque law (core/feasibility/phase_time.py ``plan_load``)
must keep every limit (margin >= 0) and pass the planner's motion limits. The paper's two examples
keep the paper's T = 2 s.
"""

import numpy as np
import pytest
from rolling_disk_ros.cli.plan import plan_goal
from rolling_disk_ros.config_files import config_path, example_names, read_parameters
from rolling_disk_ros.core.planning.maneuver import SURFACE_TOLERANCE

#: The paper's examples and their phase time (section IV-C and V-C).
PAPER_PHASE_TIME = {'flat': 2.0, 'sphere': 2.0}
NAMES = [n for n in example_names()
         if 'example.goal_position' in read_parameters(config_path(n))]


def test_every_surface_config_has_an_example():
    assert set(PAPER_PHASE_TIME) <= set(NAMES)
    assert len(NAMES) >= 10


@pytest.mark.parametrize('name', NAMES)
def test_the_example_maneuver_is_feasible_for_the_configured_robot(name):
    values = read_parameters(config_path(name))
    goal = list(values['example.goal_position']) + list(values['example.goal_heading'])
    result = plan_goal(values, None, goal, None, SURFACE_TOLERANCE)
    assert result['phase_time'] == float(values['phase_time'])
    if name in PAPER_PHASE_TIME:
        assert result['phase_time'] == PAPER_PHASE_TIME[name]
    assert result['mass'] == float(values.get('mass', result['mass']))
    assert result['refused'] is None
    assert result['min_margin'] >= 0.0, (
        f"{name}: the {result['mass']:g} kg robot keeps a margin of {result['min_margin']:.3g} at "
        f"t = {result['min_margin_time']:.3f} s")
    assert np.allclose(result['goal_position'], values['example.goal_position'],
                       atol=SURFACE_TOLERANCE)
