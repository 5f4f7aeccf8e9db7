"""controller.nominal_model: G_f from a model that may differ from the plant."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import rclpy
import rclpy.context
import rclpy.exceptions
import rclpy.node

from rcac_friction_ros.core.controllers.nominal import NominalModelConfig, nominal_plant
from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.controllers.rcac.controller import build
from rcac_friction_ros.core.controllers.rcac.filter_design import nominal_filter
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.core.friction import friction_config
from rcac_friction_ros.core.plant import PlantConfig
from rcac_friction_ros.core.spec import ConfigError
from rcac_friction_ros.nodes import parameters
from rcac_friction_ros.scenarios import (
    ScenarioError,
    dump_scenario,
    load_scenario,
    resolve_scenario,
    scenario_from_parameters,
    scenario_to_parameters,
)

pytestmark = pytest.mark.numerical

ONE_MASS = PlantConfig(masses_kg=(1.0,), spring_stiffness_n_per_m=1.0, damping_n_s_per_m=2.0)
CHAIN = PlantConfig(
    masses_kg=(1.0, 2.0),
    spring_stiffness_n_per_m=80.0,
    damping_n_s_per_m=0.5,
    friction=(friction_config('none'), friction_config('none')),
)
OFF_MODEL = NominalModelConfig(mass_scale=1.3, stiffness_scale=0.7, damping_scale=1.5)


def _with_model(config: RcacConfig, **model) -> RcacConfig:
    return dataclasses.replace(config, nominal_model=NominalModelConfig(**model))


def _scaled(plant: PlantConfig, mass: float, stiffness: float, damping: float) -> PlantConfig:
    return dataclasses.replace(
        plant,
        masses_kg=tuple(mass * m for m in plant.masses_kg),
        spring_stiffness_n_per_m=stiffness * plant.spring_stiffness_n_per_m,
        damping_n_s_per_m=damping * plant.damping_n_s_per_m,
    )


FILTERS = [
    RcacConfig(),
    RcacConfig(filter_terms=3),
    RcacConfig(filter_mode='numerator'),
    RcacConfig(decimation=5, filter_pole_rad_s=20.0),
]


@pytest.mark.parametrize('plant', [ONE_MASS, CHAIN], ids=['1-DOF', '2-DOF'])
@pytest.mark.parametrize('config', FILTERS, ids=['H_d', '3 terms', 'numerator', 'pole'])
def test_g_f_is_that_of_the_plant_the_model_describes(plant, config):
    # the default model is the plant itself, to the bit
    assert np.array_equal(
        nominal_filter(plant, config),
        nominal_filter(
            plant,
            RcacConfig(**{**dataclasses.asdict(config), 'nominal_model': NominalModelConfig()}),
        ),
    )
    wrong = dataclasses.replace(config, nominal_model=OFF_MODEL)
    expected = nominal_filter(_scaled(plant, 1.3, 0.7, 1.5), config)
    got = nominal_filter(plant, wrong)
    assert np.array_equal(got, expected)
    assert not np.allclose(got, nominal_filter(plant, config), rtol=1e-3, atol=0.0)
    controller, reference = build(wrong, plant), build(config, _scaled(plant, 1.3, 0.7, 1.5))
    assert np.array_equal(controller.filter_denominator, reference.filter_denominator)


def test_given_values_replace_the_plants_and_scales_multiply_them():
    given = NominalModelConfig(
        masses_kg=(2.0, 3.0),
        spring_stiffness_n_per_m=10.0,
        damping_n_s_per_m=0.0,
        discretisation='euler',
        mass_scale=0.5,
    )
    model = nominal_plant(CHAIN, given)
    assert model.masses_kg == (1.0, 1.5)
    assert (model.spring_stiffness_n_per_m, model.damping_n_s_per_m) == (10.0, 0.0)
    assert model.discretisation == 'euler' and CHAIN.discretisation == 'zoh'
    # loop settings stay the plant's
    assert (model.sample_period_s, model.actuated_mass, model.friction) == (
        CHAIN.sample_period_s,
        CHAIN.actuated_mass,
        CHAIN.friction,
    )
    assert nominal_plant(CHAIN, NominalModelConfig()) == CHAIN


def test_the_leading_markov_parameter_follows_the_nominal_mass_analytically():
    # 1-DOF, ZOH: H_1 of u -> y is h^2 / (2 M) (1 + O(h C / M)); G_f = -H_1 (z = r - y)
    h = ONE_MASS.sample_period_s
    for scale in (0.2, 1.0, 5.0):
        config = _with_model(RcacConfig(), mass_scale=scale)
        (leading,) = nominal_filter(ONE_MASS, config)
        expected = -(h**2) / (2.0 * scale * ONE_MASS.masses_kg[0])
        # the first neglected term, relative: h C / (3 M), 6.7e-4 at M = 1 kg
        assert leading == pytest.approx(expected, rel=h * 2.0 / (3.0 * scale) * 1.5)


def test_a_model_that_does_not_fit_is_refused_naming_the_key():
    with pytest.raises(ConfigError, match='nominal_model.masses_kg') as raised:
        build(_with_model(RcacConfig(), masses_kg=(1.0,)), CHAIN)
    assert '2 value(s), one per mass' in str(raised.value)
    with pytest.raises(ConfigError, match='mass_scale'):
        NominalModelConfig(mass_scale=0.0)
    with pytest.raises(ConfigError, match='nominal_model'):
        RcacConfig(markov_parameters=(-5e-7,), nominal_model=OFF_MODEL)
    assert RcacConfig(markov_parameters=(-5e-7,)).nominal_model == NominalModelConfig()


def _example_parameters() -> dict:
    return scenario_to_parameters(load_scenario(resolve_scenario('example_5_2')))


@pytest.mark.parametrize(
    ('key', 'value', 'message'),
    [
        ('controller.nominal_model.masses_kg', [1.0, 2.0], 'one per mass of plant.masses_kg'),
        ('controller.nominal_model.spring_stiffness_n_per_m', -1.0, '>= 0'),
        ('controller.nominal_model.discretisation', 'rk4', 'euler, zoh'),
        ('controller.nominal_model.mass_scale', 0.0, '> 0'),
        ('controller.nominal_model.stifness_scale', 1.0, 'did you mean'),
    ],
)
def test_scenario_keys_are_validated_with_their_dotted_name(key, value, message):
    params = {**_example_parameters(), key: value}
    with pytest.raises(ScenarioError) as raised:
        scenario_from_parameters(params, 'model.yaml')
    assert raised.value.key == key
    assert f'model.yaml: {key}' in str(raised.value) and message in str(raised.value)


def test_a_scenario_file_round_trips_the_nominal_model(tmp_path):
    params = {
        **_example_parameters(),
        'controller.nominal_model.masses_kg': [1.2],
        'controller.nominal_model.spring_stiffness_n_per_m': 3,  # an integer reads as 3.0
        'controller.nominal_model.stiffness_scale': 0.9,
    }
    scenario = scenario_from_parameters(params)
    assert scenario.controller.nominal_model == NominalModelConfig(
        masses_kg=(1.2,), spring_stiffness_n_per_m=3.0, stiffness_scale=0.9
    )
    dump_scenario(scenario, tmp_path / 'off.yaml')
    text = (tmp_path / 'off.yaml').read_text(encoding='utf-8')
    assert 'nominal_model:' in text and 'damping_n_s_per_m: null' not in text
    assert load_scenario(tmp_path / 'off.yaml') == scenario


def test_a_model_error_changes_the_run_and_the_true_model_does_not():
    base = load_scenario(resolve_scenario('example_5_2')).with_duration(2.0)
    same = dataclasses.replace(
        base,
        controller=_with_model(
            base.controller,
            masses_kg=base.plant.masses_kg,
            spring_stiffness_n_per_m=base.plant.spring_stiffness_n_per_m,
            damping_n_s_per_m=base.plant.damping_n_s_per_m,
            discretisation=base.plant.discretisation,
        ),
    )
    heavier = dataclasses.replace(base, controller=_with_model(base.controller, mass_scale=1.3))
    reference = simulate(base)
    assert np.array_equal(simulate(same).control_n, reference.control_n)
    assert not np.array_equal(simulate(heavier).control_n, reference.control_n)


def test_the_nodes_declare_and_apply_the_nominal_model(tmp_path):
    path = resolve_scenario('example_5_1')
    overrides = [
        '-p',
        'controller.nominal_model.mass_scale:=1.3',
        '-p',
        'controller.nominal_model.spring_stiffness_n_per_m:=2',
        '-p',
        'controller.nominal_model.discretisation:=euler',
    ]
    context = rclpy.context.Context()
    rclpy.init(args=['--ros-args', '--params-file', str(path), *overrides], context=context)
    try:
        node = rclpy.node.Node('rcac_controller', context=context)
        try:
            scenario = parameters.declare_scenario(node)
            typed_only = node.describe_parameter('controller.nominal_model.damping_n_s_per_m')
            assert typed_only.type == rclpy.Parameter.Type.DOUBLE.value  # declared, typed
            with pytest.raises(rclpy.exceptions.ParameterUninitializedException):
                node.get_parameter('controller.nominal_model.damping_n_s_per_m')  # the plant's C
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert scenario.controller.nominal_model == NominalModelConfig(
        spring_stiffness_n_per_m=2.0, discretisation='euler', mass_scale=1.3
    )
    offline = load_scenario(path)
    assert scenario.plant == offline.plant  # the model is the controller's, not the plant's


def test_the_controller_says_when_its_model_is_not_the_plant():
    assert build(RcacConfig(), ONE_MASS).describe() == 'RCAC n_c = 20'
    off = _with_model(RcacConfig(), masses_kg=(2.0,), mass_scale=1.3, discretisation='euler')
    assert (
        build(off, ONE_MASS).describe() == 'RCAC n_c = 20 (nominal model: M = 2 kg, M x1.3, euler)'
    )
