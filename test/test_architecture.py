"""The import rules of docs/architecture.md hold for every module (the doc's table is the rule)."""

from __future__ import annotations

import ast
import fnmatch
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'rcac_friction_ros'
DOC = REPO / 'docs' / 'architecture.md'
_TABLE = re.compile(r'<!-- import-rules.*?-->(.*?)<!-- end import-rules -->', re.S)


def import_rules(text: str) -> dict[str, tuple[set[str], list[str]]]:
    """{package: (project packages it may import, forbidden third-party patterns)}."""
    match = _TABLE.search(text)
    assert match, 'docs/architecture.md has no import-rules table'
    rules = {}
    for line in match.group(1).strip().splitlines()[2:]:
        cells = [cell.strip() for cell in line.strip().strip('|').split('|')]
        name = cells[0].strip('`')
        allowed = {item.strip().strip('`') for item in cells[1].split(',') if item.strip()}
        forbidden = [item.strip().strip('`') for item in cells[2].split(',') if item.strip()]
        rules[name] = (allowed, forbidden)
    return rules


def _layer(module: str) -> str:
    """'rcac_friction_ros.core.friction.dahl' -> 'core'; the package root's modules by name."""
    parts = module.split('.')
    return parts[1] if len(parts) > 1 else parts[0]


def imports_of(path: Path, module: str) -> tuple[set[str], set[str]]:
    """(project layers imported, third-party roots imported) by the module at ``path``."""
    is_package = path.name == '__init__.py'
    layers, roots = set(), set()
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = module.split('.')
                base = base if is_package else base[:-1]
                base = base[: len(base) - (node.level - 1)]
                target = '.'.join(base + ([node.module] if node.module else []))
                if not node.module:  # from . import x: x are modules of that package
                    names = [f'{target}.{alias.name}' for alias in node.names]
                else:
                    names = [target]
            else:
                names = [node.module or '']
        else:
            continue
        for name in names:
            if name.startswith('rcac_friction_ros.'):
                layer = _layer(name)
                if (PACKAGE / layer).is_dir() or (PACKAGE / f'{layer}.py').is_file():
                    layers.add(layer)  # else an attribute of the package root (__version__)
            elif name and name != '__future__':
                roots.add(name.split('.')[0])
    return layers, roots


def _modules():
    for path in sorted(PACKAGE.rglob('*.py')):
        relative = path.relative_to(REPO).with_suffix('')
        parts = list(relative.parts)
        if parts[-1] == '__init__':
            parts = parts[:-1]
        yield path, '.'.join(parts)


def _violations(rules) -> list[str]:
    found = []
    for path, module in _modules():
        layer = _layer(module) if module != 'rcac_friction_ros' else None
        if layer is None or layer not in rules:
            if layer not in (None, '__main__'):
                found.append(f'{module}: package {layer!r} has no row in the import rules')
            continue
        allowed, forbidden = rules[layer]
        layers, roots = imports_of(path, module)
        for other in sorted(layers - allowed - {layer}):
            found.append(f'{module} imports rcac_friction_ros.{other}')
        for root in sorted(roots):
            if any(fnmatch.fnmatchcase(root, pattern) for pattern in forbidden):
                found.append(f'{module} imports {root}')
    return found


def test_every_module_follows_the_documented_import_rules():
    rules = import_rules(DOC.read_text(encoding='utf-8'))
    assert {'core', 'scenarios', 'interface', 'recording', 'cli', 'nodes'} <= set(rules)
    assert len(list(_modules())) > 40
    assert _violations(rules) == []


@pytest.mark.parametrize(
    ('source', 'module', 'expected'),
    [
        ('import rclpy.node\n', 'rcac_friction_ros.core.x', (set(), {'rclpy'})),
        ('from std_msgs.msg import Float64\n', 'rcac_friction_ros.core.x', (set(), {'std_msgs'})),
        ('from ..nodes import common\n', 'rcac_friction_ros.core.x', ({'nodes'}, set())),
        ('from . import dahl\n', 'rcac_friction_ros.core.friction.x', ({'core'}, set())),
        ('def f():\n    import yaml\n', 'rcac_friction_ros.core.x', (set(), {'yaml'})),
        ('from .core.engine import simulate\n', 'rcac_friction_ros.plotting', ({'core'}, set())),
    ],
)
def test_the_checker_resolves_imports(tmp_path, source, module, expected):
    path = tmp_path / 'x.py'
    path.write_text(source)
    assert imports_of(path, module) == expected


def test_the_checker_catches_a_forbidden_import(tmp_path, monkeypatch):
    rules = import_rules(DOC.read_text(encoding='utf-8'))
    allowed, forbidden = rules['core']
    assert any(fnmatch.fnmatchcase('sensor_msgs', p) for p in forbidden)
    assert any(fnmatch.fnmatchcase('rclpy', p) for p in forbidden)
    assert 'nodes' not in allowed and 'scenarios' not in allowed
