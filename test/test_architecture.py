"""The layers of docs/architecture.md: their order, module and function sizes, no cycle, no ROS."""
import ast
import pathlib

import pytest

PACKAGE = pathlib.Path(__file__).resolve().parents[1] / 'reentry_id_ros'
MAX_LINES = 650
MAX_FUNCTION_LINES = 80
#: The layers of docs/architecture.md, lowest first: a module imports its own layer and those
#: below it only.
LAYERS = ('core.numerics', 'core.model', 'core.simulation', 'core.windowing', 'core.estimation',
          'core.control', 'io', 'campaign', 'experiment', 'nodes', 'commands')
ROS_MODULES = ('rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'sensor_msgs',
               'diagnostic_msgs', 'rosgraph_msgs')


def module_name(path):
    parts = path.relative_to(PACKAGE.parent).with_suffix('').parts
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def imports_of(path):
    """Return every module ``path`` imports (at any depth), relative imports resolved."""
    name = module_name(path)
    package = name if path.name == '__init__.py' else name.rsplit('.', 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ''
            if node.level:
                anchor = package.rsplit('.', node.level - 1)[0] if node.level > 1 else package
                base = f'{anchor}.{base}' if base else anchor
            found.add(base)
            found.update(f'{base}.{alias.name}' for alias in node.names)
    return found


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob('*.py'))}
GRAPH = {name: sorted(m for m in imports_of(path) if m in MODULES and m != name)
         for name, path in MODULES.items()}


def test_the_import_graph_sees_the_package():
    assert 'reentry_id_ros.core.windowing' in GRAPH[
        'reentry_id_ros.core.estimation.identification']
    assert 'reentry_id_ros.nodes.pacing' in GRAPH['reentry_id_ros.nodes.simulator']


def find_cycles(graph):
    """Return the import cycles of ``graph`` {module: [modules it imports]} (depth first)."""
    state = {}
    cycles = []

    def visit(name, stack):
        state[name] = 'open'
        for target in graph[name]:
            if state.get(target) == 'open':
                cycles.append(stack[stack.index(target):] + [target])
            elif target not in state:
                visit(target, stack + [target])
        state[name] = 'done'

    for name in graph:
        if name not in state:
            visit(name, [name])
    return cycles


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycles({'a': ['b'], 'b': ['c'], 'c': ['a']}) == [['a', 'b', 'c', 'a']]
    assert find_cycles({'a': ['b', 'c'], 'b': ['c'], 'c': []}) == []


def test_no_import_cycle():
    assert find_cycles(GRAPH) == []


@pytest.mark.parametrize('name', sorted(MODULES))
def test_module_size(name):
    lines = len(MODULES[name].read_text().splitlines())
    assert lines <= MAX_LINES, f'{name} has {lines} lines (at most {MAX_LINES})'


@pytest.mark.parametrize('name', sorted(n for n in MODULES if n.startswith('reentry_id_ros.core')
                                        or n == 'reentry_id_ros.nodes.processes'))
def test_core_and_processes_import_no_ros(name):
    ros = sorted(m for m in imports_of(MODULES[name]) if m.split('.')[0] in ROS_MODULES
                 or m.startswith(('reentry_id_ros.nodes', 'reentry_id_ros.io.messages',
                                  'reentry_id_ros.io')))
    assert not ros, f'{name} imports {ros}'


COMPILERS = ('njit', 'jit', 'intrinsic', 'vectorize', 'guvectorize', 'cfunc', 'overload')


def numba_compilers_used(path):
    """Return the numba decorators ``path`` takes from numba itself (not from core/codegen)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if (isinstance(node, ast.ImportFrom) and not node.level
                and (node.module or '').split('.')[0] == 'numba'):
            found += [alias.name for alias in node.names if alias.name in COMPILERS]
        elif (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
              and node.value.id == 'numba' and node.attr in COMPILERS):
            found.append(f'numba.{node.attr}')
    return found


def test_every_kernel_is_declared_through_codegen(tmp_path):
    # core/codegen.py configures numba's code generator before the first kernel is compiled
    offenders = {name: numba_compilers_used(path) for name, path in MODULES.items()
                 if name != 'reentry_id_ros.core.numerics.codegen'}
    assert {name: used for name, used in offenders.items() if used} == {}
    assert 'reentry_id_ros.core.numerics.codegen' in GRAPH[
        'reentry_id_ros.core.simulation.integration']
    example = tmp_path / 'example.py'
    example.write_text('import numba\nfrom numba.extending import intrinsic\nnumba.njit(f)\n')
    assert numba_compilers_used(example) == ['intrinsic', 'numba.njit']


def layer_of(name):
    """Return the index in :data:`LAYERS` of module ``name`` (None for the package roots)."""
    short = name.replace('reentry_id_ros.', '', 1)
    found = [i for i, layer in enumerate(LAYERS)
             if short == layer or short.startswith(layer + '.')]
    return found[-1] if found else None


def test_every_module_sits_in_a_layer():
    roots = {'reentry_id_ros', 'reentry_id_ros.core'}
    assert sorted(n for n in MODULES if layer_of(n) is None and n not in roots) == []


def test_imports_go_down_the_layers_only():
    upward = [(name, target) for name, targets in GRAPH.items() for target in targets
              if layer_of(name) is not None and layer_of(target) is not None
              and layer_of(target) > layer_of(name)]
    assert upward == []
    assert layer_of('reentry_id_ros.core.model.sensors') < layer_of(
        'reentry_id_ros.core.simulation.integration')


def test_the_architecture_document_lists_every_module():
    text = (PACKAGE.parent / 'docs' / 'architecture.md').read_text()
    missing = [name for name, path in MODULES.items() if path.name != '__init__.py'
               and f'`{path.relative_to(PACKAGE).as_posix()}`' not in text]
    assert missing == []


@pytest.mark.parametrize('name', sorted(MODULES))
def test_function_size(name):
    long = [f'{node.name} ({node.end_lineno - node.lineno + 1} lines)'
            for node in ast.walk(ast.parse(MODULES[name].read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
            and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert long == [], f'{name}: {long}'


def test_the_fast_dds_profile_the_nodes_load_is_there():
    # silently skipped when missing (use_fastdds_profiles): the layout move once broke the path
    from reentry_id_ros.nodes.processes import FASTDDS_PROFILES
    assert FASTDDS_PROFILES.is_file(), FASTDDS_PROFILES
