"""
Build the package with a real colcon, as a ROS 2 user would, and check the install tree.

``ros2 run rolling_disk_ros simulator`` finds packages through the ament index and
executables in ``<prefix>/lib/rolling_disk_ros/``. ros2cli is not installable from PyPI,
so this checks that contract directly. colcon runs every build step with the interpreter
that runs colcon, so the build uses this test's interpreter and needs no sourced ROS.
"""

import glob
import json
import os
import shutil
import subprocess
import sys
import textwrap

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'rolling_disk_ros'
NODES = ('simulator', 'planner', 'command_bridge')
ALL_SCRIPTS = ('rolling-disk',) + NODES
COLCON = 'import sys; from colcon_core.command import main; sys.exit(main(argv=sys.argv[1:]))'


def _source_files():
    """Return the package's files relative to REPO_ROOT: git's view, or the tree minus junk."""
    try:
        listed = subprocess.run(
            ['git', 'ls-files', '--cached', '--others', '--exclude-standard', '-z'],
            cwd=REPO_ROOT, capture_output=True, check=True).stdout.decode()
        return [path for path in listed.split('\0')
                if path and os.path.isfile(os.path.join(REPO_ROOT, path))]
    except (OSError, subprocess.CalledProcessError):
        skip = {'.git', 'build', 'install', 'log', '__pycache__'}
        files = []
        for folder, dirs, names in os.walk(REPO_ROOT):
            dirs[:] = [d for d in dirs if d not in skip and not d.startswith('.')
                       and not d.endswith('.egg-info') and d != 'venv']
            files.extend(os.path.relpath(os.path.join(folder, n), REPO_ROOT) for n in names)
        return files


@pytest.fixture(scope='module', params=[False, True], ids=['install', 'symlink-install'])
def install_prefix(request, tmp_path_factory):
    pytest.importorskip('colcon_core', reason="colcon is in the 'test' extra")
    workspace = tmp_path_factory.mktemp('ws')
    package_dir = workspace / 'src' / PACKAGE
    for path in _source_files():
        target = package_dir / path
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(os.path.join(REPO_ROOT, path), target)
    env = dict(os.environ, COLCON_HOME=str(workspace / 'colcon_home'))
    for name in ('COLCON_DEFAULTS_FILE', 'COLCON_PREFIX_PATH', 'AMENT_PREFIX_PATH'):
        env.pop(name, None)
    argv = [sys.executable, '-c', COLCON, 'build', '--base-paths', 'src',
            '--event-handlers', 'console_direct+']
    if request.param:
        argv.append('--symlink-install')
    result = subprocess.run(argv, cwd=workspace, env=env, capture_output=True, text=True,
                            timeout=900)
    assert result.returncode == 0, 'colcon build failed:\n%s\n%s' % (
        result.stdout[-8000:], result.stderr[-4000:])
    return workspace / 'install' / PACKAGE


@pytest.mark.slow
def test_executables_are_where_ros2_run_looks(install_prefix):
    for name in ALL_SCRIPTS:
        path = install_prefix / 'lib' / PACKAGE / name
        assert path.is_file(), '%s not installed in lib/%s' % (name, PACKAGE)
        assert os.access(path, os.X_OK), '%s is not executable' % path
        with open(path) as f:
            assert f.readline().startswith('#!'), '%s has no shebang' % path
    assert not (install_prefix / 'bin').exists(), 'scripts also went to bin/'


@pytest.mark.slow
def test_package_is_in_the_ament_index_with_its_data(install_prefix):
    share = install_prefix / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / PACKAGE).is_file()
    assert (share / PACKAGE / 'package.xml').is_file()
    for pattern in ('*.yaml', '*.rviz'):
        sources = sorted(os.path.basename(p) for p in glob.glob(
            os.path.join(REPO_ROOT, 'config', pattern)))
        assert sources, f'no config/{pattern} in the package (parameter files, RViz config)'
        installed = sorted(os.path.basename(p) for p in glob.glob(
            str(share / PACKAGE / 'config' / pattern)))
        assert installed == sources


@pytest.mark.slow
def test_ament_index_python_resolves_the_package(install_prefix):
    code = textwrap.dedent("""\
        import json
        from ament_index_python.packages import get_package_prefix
        from ament_index_python.packages import get_package_share_directory
        print(json.dumps([get_package_prefix('%s'), get_package_share_directory('%s')]))
        """ % (PACKAGE, PACKAGE))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(install_prefix))
    result = subprocess.run([sys.executable, '-c', code], env=env, cwd=install_prefix,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    prefix, share = json.loads(result.stdout)
    assert os.path.realpath(prefix) == os.path.realpath(install_prefix)
    assert os.path.realpath(share) == os.path.realpath(install_prefix / 'share' / PACKAGE)


@pytest.mark.slow
def test_scripts_entry_points_load_in_the_sourced_workspace(install_prefix):
    # What the installed scripts do before main(): find the console_scripts entry points
    # of the distribution and import their modules. Nothing is called, no node starts.
    code = textwrap.dedent("""\
        import json
        from importlib.metadata import distribution
        import rolling_disk_ros
        errors = {}
        scripts = {}
        for entry in distribution('rolling_disk_ros').entry_points:
            if entry.group == 'console_scripts':
                scripts[entry.name] = entry.value
                try:
                    assert callable(entry.load())
                except Exception as e:
                    errors[entry.name] = repr(e)
        print(json.dumps([rolling_disk_ros.__file__, scripts, errors]))
        """)
    # As a user does: source the workspace, then run.
    workspace = install_prefix.parent.parent
    env = {k: v for k, v in os.environ.items() if k not in ('PYTHONPATH', 'AMENT_PREFIX_PATH')}
    result = subprocess.run(
        ['sh', '-c', '. install/setup.sh && exec "$0" -c "$1"', sys.executable, code],
        env=env, cwd=workspace, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    module_file, scripts, errors = json.loads(result.stdout.splitlines()[-1])
    # From the install tree, or with --symlink-install from links to the workspace's src.
    assert os.path.realpath(module_file).startswith(os.path.realpath(workspace)), module_file
    assert scripts == {
        'rolling-disk': 'rolling_disk_ros.cli.main:main',
        'simulator': 'rolling_disk_ros.nodes.simulator:main',
        'planner': 'rolling_disk_ros.nodes.planner:main',
        'command_bridge': 'rolling_disk_ros.nodes.command_bridge:main',
    }
    assert errors == {}, 'entry points that do not load: %s' % errors
