"""package.xml declares every third-party import, and the loop nodes load no recording stack.

Every ``import`` statement of every module (including imports inside functions) is read with
``ast``: a third-party import of ``rcac_friction_ros/`` needs an ``exec_depend``, one of ``test/``
(and of the ``bench/`` helpers the tests import) a ``test_depend`` or an ``exec_depend``, under
its rosdep key (:data:`IMPORT_KEYS`; ROS packages are their own key). A declared key that nothing
imports is an error too. The plant, controller and command nodes run the 1 kHz loop: importing
them must not load the recording stack (mcap, rosbags, compression), checked in a fresh
interpreter.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections import defaultdict
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / 'rcac_friction_ros'
TESTS = REPO / 'test'
BENCH = REPO / 'bench'
PACKAGE_XML = REPO / 'package.xml'
HERE = Path(__file__).resolve().relative_to(REPO)

IMPORT_KEYS = {
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'numba': 'python3-numba',
    'mcap': 'python3-mcap-pip',
    'mcap_ros2': 'mcap-ros2-support',
    'rosbags': 'python3-rosbags-pip',
    'zstandard': 'python3-zstandard',
    'lz4': 'python3-lz4',
    'foxglove': 'python3-foxglove-sdk-pip',
    'distributed': 'python3-distributed-pip',
    'pytest': 'python3-pytest',
    'hypothesis': 'python3-hypothesis',
    'websockets': 'python3-websockets',
}
"""Import name -> rosdep key where they differ (a ROS package's import name is its key).
A pip-only distribution without a rosdep key takes ``python3-<name>-pip`` and an XML comment
in package.xml that names the pip package."""

USED_BY_CONFIGURATION = {
    'python3-pytest-timeout': ('pyproject.toml', 'timeout = '),
    'python3-pytest-xdist': ('scripts/test.sh', 'pytest -n '),
}
"""test_depend keys used without an import: (file, text that uses them)."""

RECORDING_STACK = ('mcap', 'mcap_ros2', 'rosbags', 'zstandard', 'lz4')
LOOP_NODES = (
    'rcac_friction_ros.nodes.plant_node',
    'rcac_friction_ros.nodes.controller_node',
    'rcac_friction_ros.nodes.command_node',
)


def local_names() -> set[str]:
    """Top-level names the repository itself provides (the package, test and bench modules)."""
    names = {PACKAGE.name}
    for folder in (TESTS, BENCH):
        names |= {path.stem for path in folder.glob('*.py')}
    return names


def import_roots(path: Path) -> list[tuple[str, int]]:
    """(top-level module, line) of every absolute import in ``path``, at any depth."""
    roots = []
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'), filename=str(path))):
        if isinstance(node, ast.Import):
            roots += [(alias.name.partition('.')[0], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            roots.append((node.module.partition('.')[0], node.lineno))
    return roots


def third_party_imports(paths, local: set[str]) -> dict[str, list[str]]:
    """{import root: ['file:line', ...]} for every import neither stdlib nor local."""
    found = defaultdict(list)
    for path in paths:
        for root, line in import_roots(path):
            if root not in sys.stdlib_module_names and root not in local:
                found[root].append(f'{path.relative_to(REPO)}:{line}')
    return dict(found)


def key_of(root: str) -> str:
    return IMPORT_KEYS.get(root, root)


def undeclared(imports: dict[str, list[str]], declared: set[str], tag: str) -> list[str]:
    """One line per import whose key is not declared: the module, its key and where."""
    problems = []
    for root, places in sorted(imports.items()):
        key = key_of(root)
        if key not in declared:
            hint = ''
            if root not in IMPORT_KEYS:
                hint = (
                    f' (a rosdep key other than the import name goes into IMPORT_KEYS of {HERE})'
                )
            problems.append(
                f'import {root} in {", ".join(places)}: package.xml has no <{tag}>{key}</{tag}>'
                + hint
            )
    return problems


def declared_keys() -> dict[str, list[str]]:
    """{dependency tag: [keys in file order]} of package.xml."""
    keys = defaultdict(list)
    for element in ET.parse(PACKAGE_XML).getroot():
        if element.tag.endswith('depend'):
            keys[element.tag].append(element.text.strip())
    return keys


def package_modules() -> list[Path]:
    return sorted(PACKAGE.rglob('*.py'))


def modules_of_the_tests() -> list[Path]:
    """Every module of test/ and the bench/ helpers they import (transitively)."""
    paths = sorted(TESTS.rglob('*.py'))
    pending = list(paths)
    while pending:
        for root, _ in import_roots(pending.pop()):
            helper = BENCH / f'{root}.py'
            if helper.is_file() and helper not in paths:
                paths.append(helper)
                pending.append(helper)
    return paths


def _exec_keys() -> set[str]:
    keys = declared_keys()
    return set(keys['exec_depend']) | set(keys['depend'])


def test_package_xml_is_format_3_with_every_dependency_before_export():
    root = ET.parse(PACKAGE_XML).getroot()
    assert root.tag == 'package' and root.get('format') == '3'
    tags = [element.tag for element in root]
    assert tags[-1] == 'export', f'package.xml: <export> must come last, found {tags}'
    assert root.find('export/build_type').text.strip() == 'ament_python'
    for tag, keys in declared_keys().items():
        twice = sorted({key for key in keys if keys.count(key) > 1})
        assert not twice, f'package.xml: <{tag}> given twice for {twice}'


def test_every_third_party_import_of_the_package_is_an_exec_depend():
    imports = third_party_imports(package_modules(), local_names())
    assert {'rclpy', 'numpy', 'rosbags'} <= set(imports)  # the scan sees the package
    problems = undeclared(imports, _exec_keys(), 'exec_depend')
    assert not problems, '\n'.join(problems)


def test_every_third_party_import_of_the_tests_is_declared():
    imports = third_party_imports(modules_of_the_tests(), local_names())
    assert {'pytest', 'hypothesis', 'mcap_ros2'} <= set(imports)
    declared = _exec_keys() | set(declared_keys()['test_depend'])
    problems = undeclared(imports, declared, 'test_depend')
    assert not problems, '\n'.join(problems)


def test_nothing_declared_is_unused():
    local = local_names()
    package_keys = {key_of(root) for root in third_party_imports(package_modules(), local)}
    test_keys = {key_of(root) for root in third_party_imports(modules_of_the_tests(), local)}
    for key, (name, usage) in USED_BY_CONFIGURATION.items():
        assert usage in (REPO / name).read_text(encoding='utf-8'), (
            f'{key}: {name} no longer uses it'
        )
    keys = declared_keys()
    unused_exec = sorted(_exec_keys() - package_keys)
    assert not unused_exec, f'package.xml: no module of the package imports {unused_exec}'
    test_depends = set(keys['test_depend'])
    unused_test = sorted(test_depends - test_keys - set(USED_BY_CONFIGURATION))
    assert not unused_test, f'package.xml: no test imports the test_depend {unused_test}'
    both = sorted(test_depends & _exec_keys())
    assert not both, f'package.xml: {both} are exec_depends already, drop their test_depend'


def test_a_new_import_without_an_entry_is_reported_with_its_module_and_file(tmp_path):
    module = tmp_path / 'new_module.py'
    module.write_text(
        'import os\nimport numpy as np\nfrom . import sibling\n\n\n'
        'def load():\n    from requests.adapters import HTTPAdapter\n    import yaml\n'
    )
    assert sorted(import_roots(module)) == [('numpy', 2), ('os', 1), ('requests', 7), ('yaml', 8)]
    imports = {'requests': ['rcac_friction_ros/new_module.py:7'], 'yaml': ['x.py:8']}
    problems = undeclared(imports, {'python3-yaml'}, 'exec_depend')
    assert len(problems) == 1
    assert 'import requests in rcac_friction_ros/new_module.py:7' in problems[0]
    assert '<exec_depend>requests</exec_depend>' in problems[0]


_LOADED = (
    'import importlib, json, sys; importlib.import_module(sys.argv[1]); '
    'print(json.dumps(sorted({name.partition(".")[0] for name in sys.modules})))'
)


def _loaded_roots(module: str) -> set[str]:
    """Top-level modules in ``sys.modules`` after importing ``module`` in a fresh interpreter
    of this venv (environment intact: the ROS wheels re-exec it at start-up)."""
    done = subprocess.run(
        [sys.executable, '-c', _LOADED, module],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, f'import {module} failed:\n{done.stderr}'
    return set(json.loads(done.stdout.strip().splitlines()[-1]))


@pytest.mark.parametrize('module', LOOP_NODES)
def test_the_loop_nodes_load_nothing_of_the_recording_stack(module):
    loaded = _loaded_roots(module)
    assert 'rclpy' in loaded
    assert not loaded & set(RECORDING_STACK), (
        f'import {module} loads {sorted(loaded & set(RECORDING_STACK))}: import them lazily, '
        'inside the functions that need them (see interface/topics.py typestore)'
    )


def test_the_recorder_does_load_it():
    """The check above can see a recording import: the recorder node loads the writer."""
    assert {'mcap', 'zstandard', 'lz4'} <= _loaded_roots('rcac_friction_ros.nodes.recorder_node')
