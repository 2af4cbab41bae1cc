"""
The package's modules import each other without circles, and the core's subpackages in one order.

An import anywhere in a module counts, inside functions too (a function-level import only
hides a circle until the function runs); imports under ``if TYPE_CHECKING:`` do not (they never
run). A package's ``__init__`` is left out: every submodule imports its package first, which
Python handles, and the ``__init__`` files only gather submodules.
"""

import ast
import os

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGE = 'rolling_disk_ros'


def module_name(path):
    """Return the dotted module name of a file of the package."""
    relative = os.path.relpath(path, REPO_ROOT)[:-len('.py')]
    return relative.replace(os.sep, '.')


def _type_checking_only(node):
    test = node.test
    return isinstance(node, ast.If) and (
        (isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING')
        or (isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING'))


def _imports(tree, modules):
    """Yield the package modules ``tree`` imports at run time (any depth)."""
    pending = [tree]
    while pending:
        node = pending.pop()
        if isinstance(node, ast.If) and _type_checking_only(node):
            pending.extend(node.orelse)
            continue
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name in modules)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for alias in node.names:
                # ``from package import module`` imports a module, ``from module import name``
                # a name of the module.
                full = f'{node.module}.{alias.name}'
                if full in modules or node.module in modules:
                    yield full if full in modules else node.module
        pending.extend(ast.iter_child_nodes(node))


def import_graph():
    """Return {module: set of package modules it imports}, ``__init__`` files left out."""
    paths = {}
    for folder, _, files in os.walk(os.path.join(REPO_ROOT, PACKAGE)):
        for file_name in files:
            if file_name.endswith('.py') and file_name != '__init__.py':
                path = os.path.join(folder, file_name)
                paths[module_name(path)] = path
    graph = {}
    for name, path in paths.items():
        with open(path, encoding='utf-8') as f:
            tree = ast.parse(f.read(), path)
        graph[name] = {m for m in _imports(tree, paths) if m != name}
    return graph


def find_cycle(graph):
    """Return one import circle as a list of modules (first = last), or None."""
    state = {}  # module -> 'open' while on the search path, 'done' after

    def visit(module, path):
        state[module] = 'open'
        path.append(module)
        for target in sorted(graph[module]):
            if state.get(target) == 'open':
                return path[path.index(target):] + [target]
            if target not in state:
                cycle = visit(target, path)
                if cycle:
                    return cycle
        path.pop()
        state[module] = 'done'
        return None

    for module in sorted(graph):
        if module not in state:
            cycle = visit(module, [])
            if cycle:
                return cycle
    return None


def test_the_package_has_no_import_circle():
    graph = import_graph()
    assert len(graph) > 50 and 'rolling_disk_ros.core.geodesics.solver' in graph
    assert 'rolling_disk_ros.core.base.errors' in graph['rolling_disk_ros.core.geodesics.solver']
    cycle = find_cycle(graph)
    assert cycle is None, 'import circle: ' + ' -> '.join(cycle)


#: The core's subpackages, each importing only from itself and those before it.
CORE_ORDER = ('base', 'surfaces', 'geodesics', 'model', 'robot', 'planning', 'feasibility',
              'control', 'offline')
CORE = PACKAGE + '.core'


def core_layer_imports():
    """Yield (module, imported core module) for every core import, ``__init__`` files included."""
    for folder, _, files in os.walk(os.path.join(REPO_ROOT, PACKAGE, 'core')):
        for file_name in files:
            if not file_name.endswith('.py'):
                continue
            path = os.path.join(folder, file_name)
            with open(path, encoding='utf-8') as f:
                tree = ast.parse(f.read(), path)
            for node in ast.walk(tree):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module] if isinstance(node, ast.ImportFrom) and node.module
                         else [])
                for name in names:
                    if name.startswith(CORE + '.'):
                        yield module_name(path), name


def layer(module):
    """Return the index in CORE_ORDER of a core module's subpackage."""
    return CORE_ORDER.index(module[len(CORE) + 1:].split('.')[0])


def test_the_core_subpackages_import_in_one_order():
    folders = sorted(entry.name for entry in os.scandir(os.path.join(REPO_ROOT, PACKAGE, 'core'))
                     if entry.is_dir() and not entry.name.startswith('_'))
    assert folders == sorted(CORE_ORDER)
    edges = list(core_layer_imports())
    assert len(edges) > 100
    backwards = sorted(f'{source} imports {target}' for source, target in edges
                       if layer(target) > layer(source))
    assert not backwards, 'against the core order %s:\n%s' % (
        ' < '.join(CORE_ORDER), '\n'.join(backwards))


def test_the_order_check_sees_a_backward_import():
    assert layer(CORE + '.surfaces.surface') < layer(CORE + '.geodesics.solver')
    assert layer(CORE + '.offline.graph_loop') == len(CORE_ORDER) - 1


def test_the_circle_finder_finds_circles():
    # Independent of the package: a circle through a function-level import is found, one
    # through a TYPE_CHECKING import is not, and a graph without circles passes.
    source_a = 'def f():\n    from b import g\n'
    source_b = ('from typing import TYPE_CHECKING\nimport a\nif TYPE_CHECKING:\n'
                '    from c import T\n')
    modules = {'a', 'b', 'c'}
    graph = {'a': set(_imports(ast.parse(source_a), modules)),
             'b': set(_imports(ast.parse(source_b), modules)), 'c': {'b'}}
    assert graph == {'a': {'b'}, 'b': {'a'}, 'c': {'b'}}
    assert find_cycle(graph) == ['a', 'b', 'a']
    assert find_cycle({'a': {'b'}, 'b': {'c'}, 'c': set()}) is None
