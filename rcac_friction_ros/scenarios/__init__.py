"""Scenario files: the parameter schema, YAML I/O, the bundled examples and the schema docs.

Outside the core on purpose: the core knows configs and specs, this package knows files.

The names below are loaded on first use (PEP 562 ``__getattr__``): the loader and the schema
import the core (numba, numpy: 0.5-1 s), which ``rcac-sim --list`` and ``--help`` must not pay
for (test/test_startup_imports.py). ``list_examples``, ``resolve_scenario`` and
``ScenarioError`` come from modules that import nothing of the core.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy_names import lazy_names

if TYPE_CHECKING:  # what the lazy names are, for type checkers and editors
    from .docs import schema_markdown
    from .errors import ScenarioError
    from .examples import list_examples, resolve_scenario
    from .loader import (
        allowed_values_text,
        dump_scenario,
        load_scenario,
        parameters_from_yaml,
        scenario_from_parameters,
        scenario_to_parameters,
        scenario_yaml,
    )
    from .schema import ParameterSpec, parameter_schema

_MODULE_OF = {
    'ParameterSpec': '.schema',
    'ScenarioError': '.errors',
    'allowed_values_text': '.loader',
    'dump_scenario': '.loader',
    'list_examples': '.examples',
    'load_scenario': '.loader',
    'parameter_schema': '.schema',
    'parameters_from_yaml': '.loader',
    'resolve_scenario': '.examples',
    'scenario_from_parameters': '.loader',
    'scenario_to_parameters': '.loader',
    'scenario_yaml': '.loader',
    'schema_markdown': '.docs',
}

__all__ = [
    'ParameterSpec',
    'ScenarioError',
    'allowed_values_text',
    'dump_scenario',
    'list_examples',
    'load_scenario',
    'parameter_schema',
    'parameters_from_yaml',
    'resolve_scenario',
    'scenario_from_parameters',
    'scenario_to_parameters',
    'scenario_yaml',
    'schema_markdown',
]


__getattr__, __dir__ = lazy_names(__name__, _MODULE_OF)
