"""``docs/scenario_schema.md``, generated from :func:`~.schema.parameter_schema`."""

from __future__ import annotations

from ..core.config import MAX_SAMPLES, MAX_WORK_S
from ..core.spec import MAGNITUDE_LIMIT, SMALLEST_MAGNITUDE
from .schema import ParameterSpec, event_schema, parameter_schema


def _markdown_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, list):
        return '[' + ', '.join(_markdown_value(item) for item in value) + ']'
    if value == '':
        return "''"
    return str(value)


def _markdown_cell(text: str) -> str:
    return text.replace('|', '\\|')


def _markdown_row(spec: ParameterSpec) -> str:
    if spec.required:
        default = 'required' if spec.required == 'always' else f'required {spec.required}'
        if spec.default_note:
            default += f'; else {spec.default_note}'
    elif spec.default is None:
        default = spec.default_note
    else:
        default = f'`{_markdown_value(spec.default)}`'
    meaning = spec.description
    if spec.symbol:
        meaning += f' [{spec.symbol}]'
    if spec.models:
        meaning += f' (used by: {", ".join(spec.models)})'
    key = spec.name.replace('mass_1', 'mass_<i>')
    cells = (f'`{key}`', spec.type, spec.unit or '-', default, spec.allowed, meaning)
    return '| ' + ' | '.join(_markdown_cell(cell) for cell in cells) + ' |'


_DOCS_HEADER = """\
# Scenario file schema

<!-- Generated from rcac_friction_ros.scenarios.parameter_schema() by schema_markdown(), which
     reads the setting specs of the core's configs; do not edit by hand. A test fails when this
     file and the schema disagree. -->

A scenario file is a ROS 2 parameter file: a top-level key `/**` (or a node name such as
`plant_simulator`), then `ros__parameters`, then the sections below. Parameter names are the
dotted paths (`controller.alpha`), which is also how the ROS 2 nodes declare them. Missing keys
take the defaults listed; floats are written with a decimal point (`1.0`, `1.0e+5`), because
YAML 1.1 reads `1e5` as a string; an integer for a double is accepted (offline and by the nodes).
The friction section holds one block per mass, `mass_1` .. `mass_<N>`; a block may only hold
the parameters of its `model`, and the controller section only those of its `type`. Empty
lists are left out of files.

Limits checked at load, each naming its key: a run of at least one and at most {max_samples:,}
samples, and of at most an estimated {max_work_s:g} s of computation (the samples times
`plant.substeps` plant sub-steps, the masses, their friction models and the controller, as
measured on the reference machine of `core.config.MAX_WORK_S`); a plant whose discretised model
over one sub-step is finite; friction settings within {smallest:g} (or 0) .. {largest:g}, where
every model's force stays finite.
"""


def schema_markdown() -> str:
    """``docs/scenario_schema.md``: one table per section, generated from the schema."""
    header = _DOCS_HEADER.format(
        max_samples=MAX_SAMPLES,
        max_work_s=MAX_WORK_S,
        smallest=SMALLEST_MAGNITUDE,
        largest=MAGNITUDE_LIMIT,
    )
    lines = [header.rstrip('\n')]
    current = None
    for spec in parameter_schema(n_masses=1).values():
        section = spec.name.rpartition('.')[0].replace('mass_1', 'mass_<i>')
        if section != current:
            current = section
            lines += [
                f'\n## `{section}`\n',
                '| Key | Type | Unit | Default | Allowed | Meaning |',
                '|---|---|---|---|---|---|',
            ]
        lines.append(_markdown_row(spec))
    lines += [
        _EVENTS_HEADER.rstrip('\n'),
        '',
        '| Key | Type | Unit | Default | Allowed | Meaning |',
    ]
    lines.append('|---|---|---|---|---|---|')
    lines += [_markdown_row(spec) for spec in event_schema(n_masses=1).values()]
    return '\n'.join(lines) + '\n'


_EVENTS_HEADER = """
## `scenario.events.<name>`

Changes at exact samples (`rcac_friction_ros.core.events`): each event, named by its block,
gives `at_s` or `at_sample` and the keys it sets, with the type, unit and range of the setting
it changes (a friction key only those of the mass's model, `plant.masses_kg` as many masses).
From the event's sample k on, r(k) is the new command and y(k) has the new sensor; the plant's
step over [k, k + 1] has the new masses, spring, damping and friction settings (its state kept);
the controller is reset or frozen before u(k). No other key can change mid-run: the file is
refused at load, naming the key and these. Written back with `at_sample`.

```yaml
    scenario:
      events:
        friction_x3:
          at_s: 50.0
          friction.mass_1.coulomb_force_n: 3.0
```
"""
