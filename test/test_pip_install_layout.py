"""When pip installed the package, the console scripts are on the environment's PATH."""

from importlib import metadata
import os
import sys
import sysconfig

import pytest

SCRIPTS = ('rolling-disk', 'simulator', 'planner', 'command_bridge')


def test_pip_puts_console_scripts_in_bin_not_lib():
    # setup.cfg sends scripts to lib/rolling_disk_ros for colcon; pip must ignore that.
    # Only this environment's site-packages: a stray rolling_disk_ros.egg-info in the
    # source tree (on sys.path with `python -m pytest`) does not count.
    site_dirs = sorted({sysconfig.get_path('purelib'), sysconfig.get_path('platlib')})
    names = {dist.metadata['Name'] for dist in metadata.distributions(path=site_dirs)}
    if not names & {'rolling_disk_ros', 'rolling-disk-ros'}:
        pytest.skip('rolling_disk_ros is not pip-installed in this interpreter')
    scripts_dir = sysconfig.get_path('scripts')
    for name in SCRIPTS:
        path = os.path.join(scripts_dir, name)
        assert os.path.isfile(path) and os.access(path, os.X_OK), 'missing %s' % path
    assert not os.path.exists(os.path.join(sys.prefix, 'lib', 'rolling_disk_ros'))
