"""Scenario files: the parameter schema, YAML I/O, the bundled examples and the schema docs.

Outside the core on purpose: the core knows configs and specs, this package knows files.
"""

from .docs import schema_markdown
from .examples import list_examples, resolve_scenario
from .loader import (
    ScenarioError,
    allowed_values_text,
    dump_scenario,
    load_scenario,
    parameters_from_yaml,
    scenario_from_parameters,
    scenario_to_parameters,
    scenario_yaml,
)
from .schema import ParameterSpec, parameter_schema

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
