"""The compiled kernels each process uses, each called once: compile them, or load them from
numba's on-disk cache (core/_jit_cache.py), before they are needed.

numba compiles a kernel at its first call; with an empty cache the plant's take about 2 s, the
controller's (one loop per controller type) about 6 s and the offline engine's about 7 s on an
idle core, several times that when four processes compile at once on two loaded cores. A node
calls its function in its constructor, before it creates its publishers and subscriptions, so
no sample waits for a compile and its peers see it once it is ready; ``rcac-warm-up``
(cli/warm_up.py, run by scripts/ensure_venv.sh) calls all of them for every bundled scenario, so
that a node only loads them (0.2-0.3 s). The kernels are typed by the shapes of their
arguments' fields, not their sizes: one compile per controller type covers every scenario.
"""

from __future__ import annotations

from .commands import command_sample
from .config import Scenario
from .controllers.registry import build_controller
from .engine import simulate
from .plant import Plant, PlantConfig

ENGINE_WARM_UP_SAMPLES = 10  # the engine's loop is compiled by a run this long


def plant_kernels(plant: PlantConfig) -> None:
    """``Plant.step`` (plant_step and every friction model's update, dispatched at run time)
    and, for a sensor that is not ideal, ``Plant.measured_positions_m`` (core/sensor.py)."""
    sampled = Plant(plant)
    sampled.step(0.0)
    sampled.measured_positions_m(0)


def controller_kernels(scenario: Scenario) -> None:
    """The step and record of the scenario's controller type, on a throwaway controller."""
    controller = build_controller(scenario.controller, scenario.plant)
    controller.step(0.0, 0.0, 0.0)
    controller.record()


def command_kernels(scenario: Scenario) -> None:
    """``command_sample`` (harmonic and step commands share one compile)."""
    command_sample(scenario.command.coefficients(), 0, scenario.plant.sample_period_s)


def engine_kernels(scenario: Scenario) -> None:
    """The offline engine's compiled loop for the scenario's controller type (rcac-sim,
    rcac-analyze --compare-offline)."""
    period_s = scenario.plant.sample_period_s
    simulate(scenario.with_duration(ENGINE_WARM_UP_SAMPLES * period_s))


def node_kernels(scenario: Scenario) -> None:
    """Every kernel of the plant, controller and command nodes for ``scenario``."""
    plant_kernels(scenario.plant)
    controller_kernels(scenario)
    command_kernels(scenario)
