"""
The package stays a house a newcomer can walk into: small modules, small folders, thin nodes.

Folders hold at most MAX_MODULES modules (``__init__`` not counted), no module is longer than
MAX_LINES lines, a node module is at most MAX_NODE_LINES (nodes are wiring), and no module is a
grab bag named ``utils``.
"""

import os

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE_DIR = os.path.join(REPO_ROOT, 'rolling_disk_ros')
MAX_MODULES = 15
MAX_LINES = 600
MAX_NODE_LINES = 500
GRAB_BAGS = ('utils.py', 'util.py', 'helpers.py', 'misc.py', 'common.py')


def package_folders():
    """Yield (folder, its module file names) for every folder of the package."""
    for folder, dirs, files in os.walk(PACKAGE_DIR):
        dirs[:] = [d for d in dirs if not d.startswith(('_', '.'))]
        yield folder, sorted(f for f in files if f.endswith('.py'))


def line_count(path):
    """Return the number of lines of a text file."""
    with open(path, encoding='utf-8') as f:
        return sum(1 for _ in f)


def test_folders_hold_at_most_fifteen_modules():
    sizes = {os.path.relpath(folder, REPO_ROOT): len([f for f in files if f != '__init__.py'])
             for folder, files in package_folders()}
    assert len(sizes) >= 12 and 'rolling_disk_ros/core/model' in sizes
    assert {folder: n for folder, n in sizes.items() if n > MAX_MODULES} == {}


def test_no_module_is_long_and_nodes_are_wiring():
    lengths = {os.path.relpath(os.path.join(folder, f), REPO_ROOT):
               line_count(os.path.join(folder, f))
               for folder, files in package_folders() for f in files}
    assert len(lengths) > 80
    assert {path: n for path, n in lengths.items() if n > MAX_LINES} == {}
    nodes = {path: n for path, n in lengths.items() if path.startswith('rolling_disk_ros/nodes/')}
    assert set(nodes) >= {f'rolling_disk_ros/nodes/{name}.py'
                          for name in ('planner', 'simulator', 'command_bridge')}
    assert {path: n for path, n in nodes.items() if n > MAX_NODE_LINES} == {}


def test_no_grab_bag_modules():
    assert [os.path.join(folder, f) for folder, files in package_folders() for f in files
            if f in GRAB_BAGS] == []
