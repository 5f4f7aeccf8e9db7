"""The envelope of random plants (sweep/envelope.py) and the rules on a seeded subset of it.

The full benchmark is ``bench/random_plants.py`` (docs/control.md, "Control out of the box");
here 12 one-tone plants at 30 s, the suite's share of it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rcac_friction_ros.core import events
from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.controllers.auto_settings import _performance_response
from rcac_friction_ros.core.engine import simulate_metrics
from rcac_friction_ros.core.spec import field_specs
from rcac_friction_ros.scenarios import scenario_from_parameters
from rcac_friction_ros.sweep.envelope import (
    CHAIN_RANGES,
    FAMILIES,
    FREQUENCY_RAD_S,
    FRICTION_STEP,
    ONE_MASS_RANGES,
    VARIANTS,
    chain_modes_rad_s,
    chain_response,
    draw_plants,
    need_force_n,
    outcome,
    summary,
    variant_parameters,
)

SEED = 7
SUBSET = 12
SUBSET_DURATION_S = 30.0


@pytest.mark.parametrize('family', FAMILIES)
def test_every_drawn_plant_loads_and_lies_in_its_envelope(family):
    plants = draw_plants(family, 20, SEED)
    ranges = CHAIN_RANGES if family == 'chain' else ONE_MASS_RANGES
    for plant in plants:
        scenario = scenario_from_parameters(plant.parameters, plant.name)
        masses = scenario.plant.masses_kg
        assert all(ranges['mass_kg'][0] <= m <= ranges['mass_kg'][1] for m in masses)
        low, high = ranges['spring_n_per_m']
        assert low <= scenario.plant.spring_stiffness_n_per_m <= high
        assert ranges['breakaway_n'][0] * len(masses) <= plant.breakaway_n
        assert plant.breakaway_n <= ranges['breakaway_n'][1] * len(masses)
        tones = scenario.command.frequencies_rad_s
        if family == 'chain':  # between 0.3 times the first mode and 1.2 times the second
            first, second = chain_modes_rad_s(masses, scenario.plant.spring_stiffness_n_per_m)
            assert all(0.3 * first <= w <= 1.2 * second for w in tones)
        else:
            assert all(FREQUENCY_RAD_S[0] <= w <= FREQUENCY_RAD_S[1] for w in tones)
        assert plant.need_force_n > plant.breakaway_n


def test_the_draw_is_seeded_and_a_longer_draw_starts_with_the_shorter():
    assert draw_plants('one_tone', 5, SEED) == draw_plants('one_tone', 8, SEED)[:5]
    assert draw_plants('one_tone', 5, SEED) != draw_plants('one_tone', 5, SEED + 1)


def test_the_force_needed_is_the_true_plants_inverse_response_plus_breakaway():
    """F_need = A / |G(j omega)| + F_b, G from the package's continuous model (one mass:
    |K - M omega^2 + j C omega|; the chain's closed form against the state-space model)."""
    for family in ('one_tone', 'chain'):
        for plant in draw_plants(family, 10, SEED):
            scenario = scenario_from_parameters(plant.parameters)
            (amplitude,), (omega,) = (
                scenario.command.amplitudes_m,
                scenario.command.frequencies_rad_s,
            )
            response = _performance_response(scenario.plant, omega)
            expected = amplitude / abs(response) + plant.breakaway_n
            assert plant.need_force_n == pytest.approx(expected, rel=1e-9)
            if family == 'chain':
                p = scenario.plant
                closed = chain_response(
                    p.masses_kg, p.spring_stiffness_n_per_m, p.damping_n_s_per_m, omega
                )
                assert closed == pytest.approx(response, rel=1e-9)


def test_the_chain_modes_are_the_undamped_eigenfrequencies():
    # M1 = M2 = 1, K = 1: omega^2 = (3 -+ sqrt(5)) / 2
    first, second = chain_modes_rad_s((1.0, 1.0), 1.0)
    assert first == pytest.approx(math.sqrt((3 - math.sqrt(5)) / 2), rel=1e-12)
    assert second == pytest.approx(math.sqrt((3 + math.sqrt(5)) / 2), rel=1e-12)


def test_the_model_error_is_the_same_for_every_controller_and_within_30_percent():
    plant = draw_plants('one_tone', 1, SEED)[0]
    rcac = variant_parameters(plant, 'rule_model_error', SEED)
    pid = variant_parameters(plant, 'pid_rule_model_error', SEED)
    for key in ('mass_scale', 'stiffness_scale'):
        value = rcac[f'controller.nominal_model.{key}']
        assert value == pid[f'controller.nominal_model.{key}'] and 0.7 <= value <= 1.3


def _subset(variant: str, count: int = SUBSET):
    outcomes = []
    for plant in draw_plants('one_tone', count, SEED, SUBSET_DURATION_S):
        scenario = scenario_from_parameters(variant_parameters(plant, variant, SEED))
        result = simulate_metrics(scenario)
        row = {'status': 'stopped' if result.stopped_early else 'ok', **analyse(result)}
        outcomes.append(outcome(plant, variant, row))
    return outcomes


def test_the_rule_tracks_the_subset_within_ten_times_the_force_needed():
    """Measured: 11 of 12 work and reach RMS z / A <= 1e-3 (one_tone_008: LuGre at 8.5 mm,
    break-away 430 times the linear force, tracks to 2.5e-2), peaks 0.8-5.0 F_need. The targets
    on the full envelope are 95 % working, 75 % at 1e-3 and none above 10 F_need."""
    counts = summary(_subset('rule'))
    assert counts['within_peak'] == SUBSET, counts
    assert counts['works'] >= SUBSET - 1, counts
    assert counts['fine'] >= 9, counts  # the target: 75 %


def test_without_a_rule_the_defaults_start_with_huge_forces():
    """The RCAC defaults with the rule switched off: tracking, but at 1e4-1e17 F_need (why a
    scenario without controller keys gets the rule)."""
    counts = summary(_subset('unbounded', 4))
    assert counts['within_peak'] == 0 and counts['median_peak_over_need'] > 1e3, counts


def test_the_variants_are_documented_keys():
    plant = draw_plants('one_tone', 1, SEED)[0]
    for variant in VARIANTS:
        scenario_from_parameters(variant_parameters(plant, variant, SEED), variant)
    assert np.isfinite(plant.need_force_n)


def test_the_friction_step_triples_every_force_setting_at_mid_run_on_every_model():
    # every model of the envelope (chain plants carry two masses of drawn models)
    plants = draw_plants('one_tone', 20, SEED) + draw_plants('chain', 10, SEED)
    models = set()
    for plant in plants:
        before = plant.parameters
        scenario = scenario_from_parameters(variant_parameters(plant, 'rule_friction_x3', SEED))
        (event,) = scenario.events
        h = scenario.plant.sample_period_s
        assert event.sample == round(0.5 * scenario.duration_s / h)
        changed = dict(event.changes)
        for index, friction in enumerate(scenario.plant.friction, start=1):
            models.add(friction.model)
            after = events.world_at(scenario, event.sample).plant.friction[index - 1]
            for name, declared in field_specs(type(friction)).items():
                key = f'friction.mass_{index}.{name}'
                old, new = np.asarray(getattr(friction, name)), np.asarray(getattr(after, name))
                if declared.spec.unit.startswith('N'):  # a force, a stiffness, a damping
                    assert key in changed and np.allclose(new, FRICTION_STEP * old, rtol=1e-15)
                else:  # lengths, velocities, fractions, exponents stay
                    assert key not in changed and np.array_equal(new, old)
        assert before == plant.parameters  # the plant's own parameters are untouched
    assert models >= {'dahl', 'lugre', 'maxwell_slip', 'gms'}, models
    plant = plants[0]
    added = (FRICTION_STEP - 1.0) * plant.breakaway_n
    assert need_force_n(plant, 'rule_friction_x3') == plant.need_force_n + added
    assert need_force_n(plant, 'pid_rule_friction_x3') == plant.need_force_n + added
    assert need_force_n(plant, 'rule') == plant.need_force_n
