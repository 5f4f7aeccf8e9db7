"""Scenario files: bundled paper examples, round trips, strict validation, ROS 2 parsing."""

from __future__ import annotations

import dataclasses
import math
import sys
import types
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from ros_harness import params_file_parameters

from rcac_friction_ros.core.commands import CommandConfig
from rcac_friction_ros.core.config import CONTROLLER_CLASSES, Scenario
from rcac_friction_ros.core.controllers.auto_settings import derived_settings
from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.friction import CONFIG_CLASSES as FRICTION_CLASSES
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.loop import LoopConfig
from rcac_friction_ros.core.plant import PlantConfig
from rcac_friction_ros.core.spec import SECTION
from rcac_friction_ros.scenarios import (
    ScenarioError,
    dump_scenario,
    list_examples,
    load_scenario,
    parameter_schema,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
    scenario_yaml,
    schema_markdown,
)

REPO = Path(__file__).resolve().parents[1]
CONFIG = REPO / 'config'

# Values printed in the paper: (masses, K, C, n_c, alpha, friction model per mass).
# Section V (Examples 5.1-5.4) and Section VI (Examples 6.1, 6.2).
PAPER_EXAMPLES = {
    'example_5_1': ([1.0], 1.0, 2.0, 20, 0.1, ('dahl',)),
    'example_5_2': ([1.0], 1.0, 2.0, 20, 0.01, ('lugre',)),
    'example_5_3': ([1.0], 1.0, 1.0, 8, 0.01, ('maxwell_slip',)),
    'example_5_4_dahl': ([1.0], 2.0, 1.0, 20, 0.1, ('dahl',)),
    'example_5_4_lugre': ([1.0], 2.0, 1.0, 20, 0.1, ('lugre',)),
    # 6.x: standard-form alpha 1e10 instead of the printed 1, a documented deviation
    # (docs/reproduction.md)
    'example_6_1': ([1.0, 1.0], 1.0, 1.0, 5, 1.0e10, ('lugre', 'lugre')),
    'example_6_2': ([1.0, 1.0], 1.0, 1.0, 5, 1.0e10, ('lugre', 'maxwell_slip')),
}
EXAMPLES = sorted(PAPER_EXAMPLES)


def example_parameters(name: str) -> dict[str, object]:
    return scenario_to_parameters(load_scenario(resolve_scenario(name)))


def write(tmp_path: Path, text: str, name: str = 'bad.yaml') -> Path:
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return path


def rich_scenario() -> Scenario:
    """A scenario exercising what the examples do not: step command, static/none friction,
    given Markov parameters (tiny floats), booleans, odd description text."""
    plant = PlantConfig(
        masses_kg=(2.0, 0.5),
        spring_stiffness_n_per_m=3.0,
        damping_n_s_per_m=0.25,
        sample_period_s=0.0005,
        discretisation='euler',
        substeps=4,
        friction=(friction_config(model='static', viscous_n_s_per_m=0.1), friction_config()),
    )
    command = CommandConfig(
        kind='step',
        amplitudes_m=(),
        frequencies_rad_s=(),
        phases_rad=(),
        offset_m=-0.5,
        step_height_m=2.0,
        step_time_s=1.5,
    )
    controller = RcacConfig(
        order=3,
        form='standard',
        alpha=1.0e12,
        theta0=1.0e-3,
        control_weight=2.5e-16,
        forgetting_factor=0.99999,
        exogenous_signal='first_position',
        relative_degree=3,
        filter_terms=2,
        markov_parameters=(0.0, 0.0, -1.7e-10, 1.0e-10),
        saturation_enabled=True,
        force_limit_n=50.0,
        on_nonfinite='hold',
        decimation=2,
        use_current_sample=True,
    )
    return Scenario(
        name='rich',
        plant=plant,
        command=command,
        controller=controller,
        duration_s=2.0,
        description="odd: text # with 'quotes'",
        theta_record_period_s=0.002,
    )


# ------------------------------------------------------------------------ bundled examples


CHANGE_DEMOS = ['change_chain', 'change_frequency', 'change_friction_x3', 'change_payload']
"""docs/changes.md: a world that changes mid-run, RCAC files and their PID twins
(test_change_demos.py)."""
BEYOND_THE_PAPER = sorted(
    [
        *(f'{name}_pid' for name in EXAMPLES if '_5_' in name),
        'chain_3_gms',
        *CHANGE_DEMOS,
        *(f'{name}_pid' for name in CHANGE_DEMOS),
    ]
)


def test_list_examples_names_every_paper_example_and_the_extensions():
    assert list_examples() == sorted(EXAMPLES + BEYOND_THE_PAPER)


@pytest.mark.parametrize('name', [n for n in BEYOND_THE_PAPER if n.endswith('_pid')])
def test_each_pid_baseline_is_its_rcac_example_with_another_controller(name):
    pid = load_scenario(resolve_scenario(name))
    rcac = load_scenario(resolve_scenario(name.removesuffix('_pid')))
    assert pid.controller.controller_type == 'pid' and rcac.controller.controller_type == 'rcac'
    assert (pid.plant, pid.command, pid.duration_s) == (rcac.plant, rcac.command, rcac.duration_s)


@pytest.mark.parametrize('name', EXAMPLES)
def test_bundled_example_loads_with_the_paper_values(name):
    scenario = load_scenario(resolve_scenario(name))
    masses, stiffness, damping, order, alpha, models = PAPER_EXAMPLES[name]
    assert scenario.name == name
    assert list(scenario.plant.masses_kg) == masses
    assert scenario.plant.spring_stiffness_n_per_m == stiffness
    assert scenario.plant.damping_n_s_per_m == damping
    assert scenario.plant.sample_period_s == 0.001
    assert scenario.controller.order == order
    assert scenario.controller.alpha == alpha
    assert tuple(f.model for f in scenario.plant.friction) == models


@pytest.mark.parametrize('name', EXAMPLES)
def test_bundled_friction_and_command_are_as_printed(name):
    scenario = load_scenario(resolve_scenario(name))
    for index, friction in enumerate(scenario.plant.friction):
        # the models' defaults are the paper's Section II values; 6.1 has sigma_3 = 1 on M2.
        overrides = {'viscous_n_s_per_m': 1.0} if (name, index) == ('example_6_1', 1) else {}
        printed = friction_config(model=friction.model, **overrides)
        assert friction == printed
    command = scenario.command
    if name.startswith('example_5'):  # r = 5 sin(pi/10 t)
        assert (command.amplitudes_m, command.frequencies_rad_s) == ((5.0,), (math.pi / 10,))
        assert scenario.controller.exogenous_signal == 'command'
    else:  # r = 3 sin(4 pi/10 t) + 2 sin(6 pi/10 t)
        assert command.amplitudes_m == (3.0, 2.0)
        assert command.frequencies_rad_s == (4 * math.pi / 10, 6 * math.pi / 10)
        assert scenario.controller.exogenous_signal == 'first_position'


@pytest.mark.parametrize('name', EXAMPLES)
def test_deviations_from_the_paper_carry_a_comment(name):
    lines = (CONFIG / f'{name}.yaml').read_text(encoding='utf-8').splitlines()
    assert lines[0].startswith(f'# Example {name[8]}.{name[10]}')
    for key in ('duration_s:', 'discretisation:', 'control_weight:', 'form: paper'):
        for line in lines:
            if line.strip().startswith(key):
                assert '#' in line, f'{name}: no comment on {line.strip()!r}'


# ------------------------------------------------------------------------------ round trips


@pytest.mark.parametrize('name', EXAMPLES)
def test_parameters_round_trip_exactly(name):
    scenario = load_scenario(resolve_scenario(name))
    assert scenario_from_parameters(scenario_to_parameters(scenario)) == scenario


@pytest.mark.parametrize('name', EXAMPLES)
def test_dump_then_load_is_equal(name, tmp_path):
    scenario = load_scenario(resolve_scenario(name))
    dump_scenario(scenario, tmp_path / 'out.yaml')
    assert load_scenario(tmp_path / 'out.yaml') == scenario


def test_rich_scenario_round_trips_through_parameters_and_files(tmp_path):
    scenario = rich_scenario()
    params = scenario_to_parameters(scenario)
    assert 'command.amplitudes_m' not in params  # empty lists are omitted
    assert params['controller.markov_parameters'] == [0.0, 0.0, -1.7e-10, 1.0e-10]
    assert 'friction.mass_2.coulomb_force_n' not in params  # model 'none' has no parameters
    assert scenario_from_parameters(params) == scenario
    dump_scenario(scenario, tmp_path / 'rich.yaml')
    assert '1.0e-10' in scenario_yaml(scenario)  # never '1e-10', which YAML reads as a string
    assert load_scenario(tmp_path / 'rich.yaml') == scenario


def test_empty_markov_parameters_are_omitted():
    assert 'controller.markov_parameters' not in example_parameters('example_5_1')


def test_missing_keys_take_the_dataclass_defaults():
    required_only = {
        'scenario.name': 'minimal',
        'plant.masses_kg': [1.0],
        'friction.mass_1.model': 'dahl',
        'command.amplitudes_m': [5.0],
        'command.frequencies_rad_s': [math.pi / 10],
    }
    plant = PlantConfig(friction=(friction_config(model='dahl'),))
    command = CommandConfig()
    # no controller key: the settings rule's values, every other key its dataclass default
    derived = derived_settings(plant, command, RcacConfig()).values
    controller = dataclasses.replace(
        RcacConfig(), auto_settings=True, **derived, derived=tuple(derived)
    )
    expected = Scenario(name='minimal', plant=plant, command=command, controller=controller)
    assert scenario_from_parameters(required_only) == expected
    hand_tuned = scenario_from_parameters({**required_only, 'controller.alpha': 0.1})
    assert hand_tuned.controller == RcacConfig()  # a key the rule derives: no rule


def test_an_int_is_accepted_for_a_float():
    params = {**example_parameters('example_5_1'), 'plant.damping_n_s_per_m': 2}
    damping = scenario_from_parameters(params).plant.damping_n_s_per_m
    assert damping == 2.0 and type(damping) is float


def test_a_node_name_section_is_accepted(tmp_path):
    text = (CONFIG / 'example_5_1.yaml').read_text(encoding='utf-8')
    path = write(tmp_path, text.replace('/**:', 'plant_simulator:'), 'node.yaml')
    assert load_scenario(path) == load_scenario(CONFIG / 'example_5_1.yaml')


def test_wildcard_and_node_sections_merge(tmp_path):
    text = (CONFIG / 'example_5_1.yaml').read_text(encoding='utf-8')
    node = 'plant_simulator:\n  ros__parameters:\n    plant:\n      damping_n_s_per_m: {}\n'
    agreeing = load_scenario(write(tmp_path, text + node.format('2.0') + '      substeps: 3\n'))
    assert (agreeing.plant.damping_n_s_per_m, agreeing.plant.substeps) == (2.0, 3)
    with pytest.raises(ScenarioError, match=r'bad\.yaml: plant\.damping_n_s_per_m differs'):
        load_scenario(write(tmp_path, text + node.format('3.0')))


# ------------------------------------------------------------------------------ bad inputs

BAD_PARAMETERS = [
    # (test id, parameters changed in example_5_1, fragments of the expected message)
    (
        'unknown key, with suggestion',
        {'controller.alpah': 0.1},
        ['controller.alpah is not a known parameter', 'did you mean controller.alpha?'],
    ),
    (
        'key in the wrong section',
        {'scenario.alpha': 0.1},
        ['scenario.alpha is not a known parameter', 'did you mean controller.alpha?'],
    ),
    (
        'string for a number',
        {'plant.damping_n_s_per_m': 'two'},
        ["plant.damping_n_s_per_m = 'two' is invalid: allowed a number, >= 0 (finite)"],
    ),
    (
        '1e5 read as a string',
        {'controller.alpha': '1e5'},
        ["controller.alpha = '1e5' is invalid: allowed a number, > 0 (finite)", 'write 1.0e+5'],
    ),
    (
        'float for an int',
        {'controller.order': 20.0},
        ['controller.order = 20.0 is invalid: allowed integer 1..200', 'write 20 without'],
    ),
    (
        'bool for a number',
        {'controller.alpha': True},
        ['controller.alpha = True is invalid: allowed a number'],
    ),
    (
        'number for a bool',
        {'controller.saturation_enabled': 1},
        ['controller.saturation_enabled = 1 is invalid: allowed true or false'],
    ),
    (
        'scalar for a list',
        {'plant.masses_kg': 1.0},
        ['plant.masses_kg = 1.0 is invalid: allowed a list of numbers'],
    ),
    (
        'negative mass',
        {'plant.masses_kg': [-1.0]},
        ['plant.masses_kg = (-1.0,) is invalid: allowed 1..100 values, each > 0'],
    ),
    (
        'three masses, two friction blocks',
        {'plant.masses_kg': [1.0, 1.0, 1.0]},
        ['friction.mass_2.model is required (one per mass; plant.masses_kg has 3 masses)'],
    ),
    (
        'unknown friction model',
        {'friction.mass_1.model': 'coulomb'},
        [
            "friction.mass_1.model = 'coulomb' is invalid: "
            'allowed none, dahl, lugre, maxwell_slip, static'
        ],
    ),
    (
        'order 0',
        {'controller.order': 0},
        ['controller.order = 0 is invalid: allowed integer 1..200'],
    ),
    (
        'negative alpha',
        {'controller.alpha': -1.0},
        ['controller.alpha = -1.0 is invalid: allowed > 0 (finite)'],
    ),
    (
        'mass_2 missing for 2 masses',
        {'plant.masses_kg': [1.0, 1.0]},
        ['friction.mass_2.model is required', 'allowed one of none, dahl'],
    ),
    (
        'mass_2 given for 1 mass',
        {'friction.mass_2.model': 'dahl'},
        ['friction.mass_2.model is invalid, plant.masses_kg has 1 mass: allowed friction.mass_1'],
    ),
    (
        'key of another friction model',
        {'friction.mass_1.bristle_stiffness_n_per_m': 1.0e5},
        [
            'friction.mass_1.bristle_stiffness_n_per_m is a parameter of model lugre',
            "allowed for 'dahl': dahl_stiffness_n_per_m, coulomb_force_n, dahl_shape_exponent",
        ],
    ),
    (
        'choice misspelt',
        {'plant.discretisation': 'rk4'},
        ["plant.discretisation = 'rk4' is invalid: allowed euler, zoh"],
    ),
    (
        'q1 regressor on a 1-DOF plant',
        {'controller.exogenous_signal': 'first_position'},
        ["controller.exogenous_signal = 'first_position' is invalid: allowed 'command'"],
    ),
    (
        'tones of different lengths',
        {'command.frequencies_rad_s': [1.0, 2.0]},
        ['command.frequencies_rad_s is invalid, 2 values: allowed 1 (one per amplitude)'],
    ),
    (
        'a section given a value',
        {'plant': 1.0},
        ['plant is a section: allowed a mapping of parameters'],
    ),
    (
        'unknown controller type',
        {'controller.type': 'lqr'},
        ["controller.type = 'lqr' is invalid: allowed rcac, pid"],
    ),
    (
        'a PID gain in an RCAC block',
        {'controller.proportional_gain_n_per_m': 10.0},
        [
            'controller.proportional_gain_n_per_m is a parameter of type pid, not of '
            "controller.type = 'rcac'"
        ],
    ),
    (
        'an RCAC setting in a PID block',
        {'controller.type': 'pid'},  # example_5_1 holds controller.order etc.
        ["is a parameter of type rcac, not of controller.type = 'pid'"],
    ),
    (
        'actuated mass beyond the chain',
        {'plant.actuated_mass': 2},
        ['plant.actuated_mass = 2 is invalid: allowed 1..1 (one of the masses)'],
    ),
    (
        'friction block of a mass the plant does not have',
        {'friction.mass_3.model': 'gms'},
        ['friction.mass_3.model is invalid, plant.masses_kg has 1 mass: allowed friction.mass_1'],
    ),
    (
        'GMS fractions that do not sum to 1',
        {
            'friction.mass_1.model': 'gms',
            'friction.mass_1.gms_element_fraction': [0.5, 0.2, 0.2, 0.2],
            'friction.mass_1.dahl_stiffness_n_per_m': None,
            'friction.mass_1.dahl_shape_exponent': None,
        },
        ['friction.mass_1.gms_element_fraction = (0.5, 0.2, 0.2, 0.2) is invalid'],
    ),
]


def test_a_run_longer_than_the_sample_budget_is_refused_at_load():
    params = {**example_parameters('example_5_1'), 'scenario.duration_s': 2.0e4}
    assert scenario_from_parameters(params).n_samples == 20_000_000  # the budget itself
    params['scenario.duration_s'] = 2.0001e4
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(params, source='x.yaml')
    assert raised.value.key == 'scenario.duration_s'
    assert 'allowed at most 20,000,000 samples of h = 0.001 s, i.e. <= 20000 s' in str(
        raised.value
    )


def test_a_controller_that_cannot_be_built_for_the_plant_is_refused_at_load():
    # G_f from the nominal model: given Markov parameters too short for filter_terms
    params = {**example_parameters('example_5_1'), 'controller.markov_parameters': [1.0e-6]}
    params['controller.filter_terms'] = 3
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(params, source='x.yaml')
    assert raised.value.key == 'controller.markov_parameters'
    assert 'is invalid, 1 values: allowed at least 3 values' in str(raised.value)
    # a 10-mass chain: the numerator has 20 taps, (q - p)^20 rounds to an unstable filter
    chain = scenario_to_parameters(load_scenario(resolve_scenario('chain_3_gms')))
    chain['plant.masses_kg'] = [1.0] * 10
    for index in range(4, 11):
        chain[f'friction.mass_{index}.model'] = 'gms'
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(chain, source='ten.yaml')
    assert raised.value.key == 'controller.filter_pole_rad_s'
    assert '(q - p)^20 rounds to an unstable denominator' in str(raised.value)
    chain['controller.filter_pole_rad_s'] = 0.0  # FIR G_f: builds
    assert scenario_from_parameters(chain, source='ten.yaml').plant.n_masses == 10


@pytest.mark.parametrize(
    ('changes', 'fragments'),
    [case[1:] for case in BAD_PARAMETERS],
    ids=[case[0] for case in BAD_PARAMETERS],
)
def test_bad_parameters_raise_naming_the_key_and_the_allowed_values(changes, fragments):
    params = {**example_parameters('example_5_1'), **changes}
    params = {key: value for key, value in params.items() if value is not None}  # None: drop
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(params, source='x.yaml')
    message = str(raised.value)
    assert message.startswith('x.yaml: ')
    for fragment in fragments:
        assert fragment in message
    assert raised.value.key in message


@pytest.mark.parametrize(
    'key',
    [
        'scenario.name',
        'plant.masses_kg',
        'friction.mass_1.model',
        'command.amplitudes_m',
        'command.frequencies_rad_s',
    ],
)
def test_a_missing_required_key_is_named(key):
    params = example_parameters('example_5_1')
    del params[key]
    with pytest.raises(ScenarioError, match=rf'^x\.yaml: {key} is required'):
        scenario_from_parameters(params, source='x.yaml')


def test_a_step_command_needs_no_tones():
    params = example_parameters('example_5_1')
    for key in ('command.amplitudes_m', 'command.frequencies_rad_s', 'command.phases_rad'):
        del params[key]
    params['command.kind'] = 'step'
    assert scenario_from_parameters(params).command.amplitudes_m == ()


def test_a_file_error_names_the_file(tmp_path):
    text = (CONFIG / 'example_5_1.yaml').read_text(encoding='utf-8')
    path = write(tmp_path, text.replace('alpha: 0.1', 'alpha: -1.0'), 'example.yaml')
    with pytest.raises(ScenarioError) as raised:
        load_scenario(path)
    assert str(raised.value) == (
        'example.yaml: controller.alpha = -1.0 is invalid: allowed > 0 (finite)'
    )


def test_1e5_in_a_file_suggests_the_yaml_float_spelling(tmp_path):
    text = (CONFIG / 'example_5_2.yaml').read_text(encoding='utf-8')
    path = write(tmp_path, text.replace('1.0e+5', '1e5'), 'lugre.yaml')
    with pytest.raises(ScenarioError, match=r'^lugre\.yaml: friction\.mass_1\.bristle_st') as e:
        load_scenario(path)
    assert 'YAML reads 1e5 as a string' in str(e.value) and 'write 1.0e+5' in str(e.value)


@pytest.mark.parametrize(
    ('text', 'fragment'),
    [
        ('scenario:\n  name: x\n', 'not a ROS 2 parameter file'),
        ('/**:\n  scenario:\n    name: x\n', 'not a ROS 2 parameter file'),
        ('/**:\n  ros__parameters: 3\n', 'ros__parameters is invalid: allowed a mapping'),
        ('- 1\n- 2\n', 'not a ROS 2 parameter file'),
        ('', 'not a ROS 2 parameter file'),
        ('/**:\n  ros__parameters:\n    plant: [1, 2\n', 'not valid YAML'),
        ('/**:\n  ros__parameters:\n    a: 1\n    a: 2\n', "duplicate key 'a'"),
    ],
    ids=['no node', 'no ros__parameters', 'not a mapping', 'a list', 'empty', 'syntax', 'dup'],
)
def test_a_file_that_is_not_a_ros_parameter_file_is_rejected(tmp_path, text, fragment):
    with pytest.raises(ScenarioError, match=r'^bad\.yaml: ') as raised:
        load_scenario(write(tmp_path, text))
    assert fragment in str(raised.value)


def test_a_missing_file_is_a_scenario_error(tmp_path):
    with pytest.raises(ScenarioError, match=r'^absent\.yaml: cannot read'):
        load_scenario(tmp_path / 'absent.yaml')


# -------------------------------------------------------------------------------- resolving


def test_resolve_accepts_names_file_names_and_paths(tmp_path):
    bundled = CONFIG / 'example_5_1.yaml'
    assert resolve_scenario('example_5_1') == bundled
    assert resolve_scenario('example_5_1.yaml') == bundled
    copy = write(tmp_path, bundled.read_text(encoding='utf-8'), 'mine.yaml')
    assert resolve_scenario(copy) == copy.resolve()


def test_resolve_of_an_unknown_name_lists_the_examples():
    with pytest.raises(ScenarioError) as raised:
        resolve_scenario('example_9_9')
    message = str(raised.value)
    assert message.startswith('example_9_9: no such scenario file')
    for name in EXAMPLES:
        assert name in message


def _fake_ament_index(monkeypatch, get_package_share_directory):
    module = types.ModuleType('ament_index_python.packages')
    module.get_package_share_directory = get_package_share_directory
    monkeypatch.setitem(sys.modules, 'ament_index_python.packages', module)


def test_resolve_tolerates_ament_index_absent_or_raising(monkeypatch):
    monkeypatch.setitem(sys.modules, 'ament_index_python.packages', None)  # ImportError
    assert resolve_scenario('example_5_2') == CONFIG / 'example_5_2.yaml'

    def not_installed(package):
        raise LookupError(package)

    _fake_ament_index(monkeypatch, not_installed)
    assert list_examples() == sorted(EXAMPLES + BEYOND_THE_PAPER)


def test_resolve_finds_examples_installed_in_share(monkeypatch, tmp_path):
    (tmp_path / 'config').mkdir()
    installed = write(tmp_path / 'config', 'x: 1\n', 'installed_only.yaml')
    _fake_ament_index(monkeypatch, lambda package: str(tmp_path))
    assert 'installed_only' in list_examples()
    assert resolve_scenario('installed_only') == installed


# ---------------------------------------------------------------------------------- schema


def _field_names(config_class, excluded=()) -> set[str]:
    """Every field, a nested block's (spec.section) as ``block.field``."""
    names = set()
    for field in dataclasses.fields(config_class):
        if SECTION in field.metadata:
            names |= {f'{field.name}.{name}' for name in _field_names(field.default_factory)}
        else:
            names.add(field.name)
    return names - set(excluded)


@pytest.mark.parametrize(
    ('prefix', 'config_classes', 'excluded'),
    [
        ('scenario', (Scenario,), ('plant', 'command', 'controller', 'loop', 'events')),
        ('plant', (PlantConfig,), ('friction',)),
        ('friction.mass_1', tuple(FRICTION_CLASSES.values()), ()),
        ('friction.mass_2', tuple(FRICTION_CLASSES.values()), ()),
        ('command', (CommandConfig,), ()),
        ('loop', (LoopConfig,), ()),
        ('controller', tuple(CONTROLLER_CLASSES.values()), ('derived',)),
    ],
)
def test_schema_covers_every_dataclass_field(prefix, config_classes, excluded):
    schema = parameter_schema()
    in_schema = {key[len(prefix) + 1 :] for key in schema if key.startswith(prefix + '.')}
    fields = set().union(*(_field_names(c, excluded) for c in config_classes))
    selector = {'friction.mass_1': {'model'}, 'friction.mass_2': {'model'}}
    selector['controller'] = {'type'}
    assert in_schema == fields | selector.get(prefix, set())


def test_friction_keys_name_the_models_that_use_them():
    schema = parameter_schema()
    for model, config_class in FRICTION_CLASSES.items():
        for name in _field_names(config_class):
            assert model in schema[f'friction.mass_1.{name}'].models, (model, name)
    assert schema['friction.mass_1.coulomb_force_n'].models == ('dahl', 'lugre', 'static', 'gms')


def test_schema_entries_are_complete():
    for key, spec in parameter_schema().items():
        assert spec.name == key
        assert spec.type in ('double', 'integer', 'bool', 'string', 'double_array')
        assert spec.allowed and spec.description, key
        assert spec.default is not None or spec.required or spec.default_note, key


# A value outside the range of each key: the dataclass must reject it with the schema's text.
OUT_OF_RANGE = [
    ('scenario.duration_s', 0.0),
    ('plant.spring_stiffness_n_per_m', -1.0),
    ('plant.damping_n_s_per_m', -1.0),
    ('plant.sample_period_s', 0.0),
    ('plant.substeps', 0),
    ('friction.mass_1.dahl_stiffness_n_per_m', 0.0),
    ('friction.mass_1.coulomb_force_n', 0.0),
    ('friction.mass_1.dahl_shape_exponent', 0.5),
    ('command.step_time_s', -1.0),
    ('controller.order', 201),
    ('controller.alpha', 0.0),
    ('controller.control_weight', -1.0),
    ('controller.forgetting_factor', 1.5),
    ('controller.relative_degree', 21),
    ('controller.filter_terms', 0),
    ('controller.force_limit_n', 0.0),
    ('controller.decimation', 0),
    ('controller.form', 'target'),
    ('controller.on_nonfinite', 'ignore'),
]


@pytest.mark.parametrize(('key', 'value'), OUT_OF_RANGE)
def test_schema_allowed_text_is_what_validation_says(key, value):
    params = {**example_parameters('example_5_1'), key: value}
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(params)
    assert f'{key} = {value!r} is invalid: allowed {parameter_schema()[key].allowed}' in str(
        raised.value
    )


def test_committed_schema_docs_are_generated_from_the_schema():
    committed = (REPO / 'docs' / 'scenario_schema.md').read_text(encoding='utf-8')
    assert committed == schema_markdown(), (
        'docs/scenario_schema.md is stale; regenerate it with: PYTHONPATH=. .venv/bin/python -c '
        '"from pathlib import Path; from rcac_friction_ros.scenarios import schema_markdown; '
        "Path('docs/scenario_schema.md').write_text(schema_markdown())\""
    )


# ----------------------------------------------------------------------- ROS 2's own parser


_ROS_TYPES = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'bool': Parameter.Type.BOOL,
    'string': Parameter.Type.STRING,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
}


def _check_ros_reading(path: Path) -> None:
    """A ROS 2 node reads every value of ``path`` with the schema's type and our value."""
    scenario = load_scenario(path)
    ours = scenario_to_parameters(scenario)
    schema = parameter_schema(scenario.plant.n_masses)
    received = {k: v for k, v in params_file_parameters(path).items() if k in schema}
    assert received and set(received) <= set(ours)
    for key, parameter in received.items():
        assert parameter.type_ == _ROS_TYPES[schema[key].type], f'{path.name}: {key}'
        value = list(parameter.value) if schema[key].type == 'double_array' else parameter.value
        assert value == ours[key], f'{path.name}: {key}'


@pytest.mark.parametrize('name', EXAMPLES + BEYOND_THE_PAPER)
def test_ros2_parameter_parser_reads_bundled_files_with_our_types(name):
    _check_ros_reading(CONFIG / f'{name}.yaml')


@pytest.mark.parametrize('name', EXAMPLES + BEYOND_THE_PAPER)
def test_ros2_parameter_parser_reads_dumped_files_with_our_types(name, tmp_path):
    dump_scenario(load_scenario(CONFIG / f'{name}.yaml'), tmp_path / f'{name}.yaml')
    _check_ros_reading(tmp_path / f'{name}.yaml')


# ------------------------------------------------------------------------------- fuzzing

_ODD_VALUES = (
    0,
    -1,
    2**63,
    10**400,
    1e308,
    -1e308,
    1e-308,
    -0.0,
    math.inf,
    math.nan,
    1e6,
    100000,
    True,
    'x',
    '',
    [],
    [1e308],
    [0.0],
    [math.nan],
    [1.0] * 5,
)
_FUZZ_BASES = (
    'example_5_1',
    'example_5_2',
    'example_5_3',
    'example_6_1',
    'chain_3_gms',
    'example_5_1_pid',
)


@settings(max_examples=150, deadline=None, derandomize=True)
@given(data=st.data())
def test_mutated_scenarios_load_or_are_refused_with_a_scenario_error(data):
    """Any value in any key of a bundled scenario: a Scenario that runs (or stops, saying why),
    or one ScenarioError naming a key; never another exception."""
    base = data.draw(st.sampled_from(_FUZZ_BASES))
    params = scenario_to_parameters(load_scenario(resolve_scenario(base)))
    keys = sorted(params)
    for key in data.draw(st.lists(st.sampled_from(keys), min_size=1, max_size=3)):
        params[key] = data.draw(st.sampled_from(_ODD_VALUES))
    try:
        scenario = scenario_from_parameters(params, source='fuzz.yaml')
    except ScenarioError as error:
        assert str(error).startswith('fuzz.yaml: ')
        return
    short_s = max(0.02, scenario.plant.sample_period_s)  # at least one sample
    result = simulate(scenario, duration_s=min(scenario.duration_s, short_s))
    assert result.times_s.size > 0 or result.stopped_early


@pytest.mark.parametrize(
    ('content', 'fragment'),
    [
        (b'\xff\xfe\x00 binary', 'not UTF-8 text (byte 0): allowed a YAML text file'),
        (b'/**:\n  ros__parameters:\n    x: ' + b'[' * 5000 + b']' * 5000, 'nested too deeply'),
        (
            b'/**:\n  ros__parameters:\n    plant: {masses_kg: &m [1.0]}\n    command: *m\n',
            'alias *m is not allowed in a scenario file (line 4, column 14)',
        ),
        (b'/**:\n  ros__parameters:\n    scenario: {name: x\n', 'not valid YAML: expected'),
        (
            b'/**:\n  ros__parameters:\n    plant: {masses_kg: [' + b'1.0, ' * 20000 + b']}\n',
            'plant.masses_kg has 20,000 values: allowed at most 100',
        ),
        (b'# ' + b'x' * 1_000_001 + b'\n', 'bytes is too large for a scenario file'),
    ],
    ids=['binary', 'deep', 'alias', 'unclosed', 'long list', 'large'],
)
def test_a_bad_file_gives_one_line_naming_the_file_and_the_problem(tmp_path, content, fragment):
    path = tmp_path / 'bad.yaml'
    path.write_bytes(content)
    with pytest.raises(ScenarioError) as raised:
        load_scenario(path)
    message = str(raised.value)
    assert message.startswith('bad.yaml: ') and '\n' not in message
    assert fragment in message


def test_a_path_that_is_not_a_regular_file_is_refused_in_one_line(tmp_path):
    # /dev/zero would be read forever; a directory gave "no such scenario file"
    with pytest.raises(ScenarioError, match=r'^zero: not a regular file: allowed a YAML text'):
        load_scenario('/dev/zero')
    with pytest.raises(ScenarioError, match=r': a directory: allowed a YAML text file$'):
        load_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r': a directory: allowed a scenario file or an exa'):
        resolve_scenario(tmp_path)
    with pytest.raises(ScenarioError, match=r'^/dev/zero: not a regular file'):
        resolve_scenario('/dev/zero')
