"""rolling_disk_ros.core must import and run without ROS 2 (README, Layout)."""

import ast
import json
import os
import subprocess
import sys
import textwrap

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CORE_DIR = os.path.join(REPO_ROOT, 'rolling_disk_ros', 'core')
FORBIDDEN = frozenset({
    'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'action_msgs', 'diagnostic_msgs',
    'geometry_msgs', 'nav_msgs', 'rosgraph_msgs', 'sensor_msgs', 'std_msgs',
    'trajectory_msgs', 'rosbags', 'rosidl_runtime_py', 'rpyutils', 'ament_index_python',
})

# Runs in a fresh interpreter, so that nothing pytest or other tests imported counts.
_CHILD = textwrap.dedent("""\
    import importlib, json, pkgutil, sys
    package = importlib.import_module(sys.argv[1])
    names = [info.name for info in pkgutil.walk_packages(package.__path__, package.__name__ + '.')]
    for name in names:
        importlib.import_module(name)
    print(json.dumps({'file': package.__file__, 'modules': names, 'loaded': sorted(sys.modules)}))
    """)


def imported_modules(package, path_entry):
    """Import every module of package in a clean interpreter; return what it reports."""
    env = dict(os.environ, PYTHONPATH=path_entry)
    result = subprocess.run(
        [sys.executable, '-c', _CHILD, package], cwd=path_entry, env=env,
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, 'importing %s failed:\n%s' % (package, result.stderr)
    return json.loads(result.stdout.splitlines()[-1])


def forbidden_loaded(report):
    return sorted(name for name in report['loaded'] if name.split('.')[0] in FORBIDDEN)


def forbidden_imports(directory):
    """Return (files scanned, 'file:line: module' for each import of a forbidden package)."""
    scanned, found = [], []
    for folder, _, files in os.walk(directory):
        for file_name in sorted(files):
            if not file_name.endswith('.py'):
                continue
            path = os.path.join(folder, file_name)
            scanned.append(path)
            with open(path, encoding='utf-8') as f:
                tree = ast.parse(f.read(), path)
            for node in ast.walk(tree):
                for name in _imported_names(node):
                    if name.split('.')[0] in FORBIDDEN:
                        found.append('%s:%d: %s' % (path, node.lineno, name))
    return scanned, found


def _imported_names(node):
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if isinstance(node, ast.ImportFrom):
        return [node.module or ''] if node.level == 0 else []
    # importlib.import_module('x') and __import__('x') with a literal name.
    if isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant):
        func = node.func
        func_name = func.attr if isinstance(func, ast.Attribute) else getattr(func, 'id', '')
        if func_name in ('import_module', '__import__') and isinstance(node.args[0].value, str):
            return [node.args[0].value]
    return []


def test_importing_all_of_core_loads_no_ros_module():
    report = imported_modules('rolling_disk_ros.core', REPO_ROOT)
    assert os.path.dirname(report['file']) == CORE_DIR, 'imported a different copy of core'
    assert report['modules'], 'rolling_disk_ros.core has no modules: nothing was checked'
    assert forbidden_loaded(report) == [], 'core pulled in ROS modules'


def test_core_source_has_no_ros_import():
    scanned, found = forbidden_imports(CORE_DIR)
    assert len(scanned) > 1, 'rolling_disk_ros/core has no modules: nothing was checked'
    assert found == [], 'ROS imports in core:\n' + '\n'.join(found)


def test_both_checks_can_fail(tmp_path):
    """A fake core that imports a (stub) rclpy and std_msgs must be caught by both checks."""
    (tmp_path / 'rclpy').mkdir()
    (tmp_path / 'rclpy' / '__init__.py').write_text('')
    core = tmp_path / 'fake' / 'core'
    core.mkdir(parents=True)
    (tmp_path / 'fake' / '__init__.py').write_text('')
    (core / '__init__.py').write_text('')
    assert imported_modules('fake.core', str(tmp_path))['modules'] == []
    (core / 'clean.py').write_text('import json\n')
    (core / 'bad.py').write_text(
        'import importlib\nimport rclpy\n\n\ndef f():\n'
        '    from std_msgs.msg import Header\n    importlib.import_module("nav_msgs.msg")\n')
    report = imported_modules('fake.core', str(tmp_path))
    assert sorted(report['modules']) == ['fake.core.bad', 'fake.core.clean']
    assert forbidden_loaded(report) == ['rclpy']
    _, found = forbidden_imports(str(core))
    assert sorted(entry.split(': ')[-1] for entry in found) == [
        'nav_msgs.msg', 'rclpy', 'std_msgs.msg']
