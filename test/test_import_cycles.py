"""No package of rcac_friction_ros has an import circle among its modules (static, via ast).

Every import statement counts, at module level or inside a function: an import deferred into
a function to get past a circle at load time is still a circle of dependencies (nodes/ had one
of nine files that way: the parameter docs imported every node, two of the nodes' helpers
imported the parameter docs back inside functions). Imports under ``if TYPE_CHECKING:`` never
run and do not count. An edge goes to the module named (``from . import x``: module ``x`` when
it is one, else the package), not to the parent packages Python imports on the way.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'rcac_friction_ros'


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix('').parts)
    return '.'.join(parts[:-1] if parts[-1] == '__init__' else parts)


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING') or (
        isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING'
    )


def _import_statements(tree: ast.AST):
    """Every Import / ImportFrom of ``tree``, at any depth, except under TYPE_CHECKING."""
    for node in ast.iter_child_nodes(tree):
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            yield from (statement for child in node.orelse for statement in _walk(child))
            continue
        yield from _walk(node)


def _walk(node: ast.AST):
    if isinstance(node, (ast.Import, ast.ImportFrom)):
        yield node
    yield from _import_statements(node)


def import_graph(root: Path) -> dict[str, set[str]]:
    """{module: the modules of the ``root`` package tree it imports} for every .py under it."""
    paths = {_module_name(path, root): path for path in sorted(root.rglob('*.py'))}
    graph = {}
    for module, path in paths.items():
        package = module if path.name == '__init__.py' else module.rpartition('.')[0]
        targets = set()
        for statement in _import_statements(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(statement, ast.Import):
                names = [alias.name for alias in statement.names]
            else:
                base = package.split('.')
                if statement.level:
                    base = base[: len(base) - (statement.level - 1)]
                    prefix = '.'.join(base + ([statement.module] if statement.module else []))
                else:
                    prefix = statement.module or ''
                # from X import y: module X.y where it is one, else (a name of) X
                names = [
                    f'{prefix}.{alias.name}' if f'{prefix}.{alias.name}' in paths else prefix
                    for alias in statement.names
                ]
            for name in names:
                if name in paths and name != module:
                    targets.add(name)
        graph[module] = targets
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), each sorted."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def visit(module: str) -> None:
        index[module] = low[module] = len(index)
        stack.append(module)
        on_stack.add(module)
        for target in sorted(graph[module]):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in on_stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == module:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return sorted(found)


def test_no_package_has_an_import_circle():
    graph = import_graph(PACKAGE)
    assert len(graph) > 40 and 'rcac_friction_ros.nodes.declarations' in graph
    assert circles(graph) == []


@pytest.mark.parametrize(
    ('files', 'expected'),
    [
        (  # at module level
            {'__init__.py': '', 'a.py': 'from . import b\n', 'b.py': 'from .a import x\n'},
            [['pkg.a', 'pkg.b']],
        ),
        (  # the deferred import of the old nodes/ circle: inside a function
            {
                '__init__.py': '',
                'docs.py': 'from . import node\n',
                'node.py': 'from . import common\n',
                'common.py': 'def run():\n    from .docs import node_help\n',
            },
            [['pkg.common', 'pkg.docs', 'pkg.node']],
        ),
        (  # a subpackage importing its parent's module, which imports it back
            {
                '__init__.py': '',
                'top.py': 'import pkg.sub.leaf\n',
                'sub/__init__.py': '',
                'sub/leaf.py': 'from .. import top\n',
            },
            [['pkg.sub.leaf', 'pkg.top']],
        ),
        (  # TYPE_CHECKING imports never run; a one-way chain is no circle
            {
                '__init__.py': '',
                'a.py': 'import typing\nif typing.TYPE_CHECKING:\n    from . import b\n',
                'b.py': 'from . import a\n',
                'c.py': 'from .b import y\n',
            },
            [],
        ),
    ],
)
def test_the_checker_finds_circles_and_only_circles(tmp_path, files, expected):
    root = tmp_path / 'pkg'
    for name, source in files.items():
        (root / name).parent.mkdir(parents=True, exist_ok=True)
        (root / name).write_text(source)
    assert circles(import_graph(root)) == expected
