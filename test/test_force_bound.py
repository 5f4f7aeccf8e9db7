"""The force bound that grows (RcacConfig.force_limit_growth; rcac/force_bound.py).

A window of force_limit_window_s trips when more than half its samples saturated while
sum z^2 > 0.5 sum r^2 (the output barely moves); after BOUND_STUCK_WINDOWS such windows in a row
the limit grows by force_limit_growth per window, up to force_limit_ceiling_n, and once the
output follows again it gets BOUND_HEADROOM. Driven here with a frozen controller whose
force is always far above the limit, so every sample saturates and z alone decides.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rcac_friction_ros.core.controllers.rcac.config import RcacConfig
from rcac_friction_ros.core.controllers.rcac.controller import RcacController
from rcac_friction_ros.core.controllers.rcac.force_bound import (
    BOUND_HEADROOM,
    BOUND_SQRT_WEIGHT,
    BOUND_STUCK_WINDOWS,
)
from rcac_friction_ros.scenarios import ScenarioError, load_scenario, resolve_scenario

WINDOW = 10  # control samples: 0.01 s at h_c = 1 ms


def _controller(**changes) -> RcacController:
    settings = {
        'order': 1,
        'theta0': 1e3,  # u = 1e3 (u + z + r): far above every limit below
        'saturation_enabled': True,
        'force_limit_n': 1.0,
        'force_limit_growth': 2.0,
        'force_limit_window_s': WINDOW * 1e-3,
        'force_limit_ceiling_n': 8.0,
    } | changes
    controller = RcacController(RcacConfig(**settings), np.array([1e-6]), control_period_s=1e-3)
    controller.set_adaptation(False)
    return controller


def _limits(controller, windows: int, performance_m: float, reference_m: float = 1.0):
    """The limit after each of ``windows`` windows of constant z and r."""
    limits = []
    for _ in range(windows):
        for _ in range(WINDOW):
            force = controller.step(performance_m, reference_m, reference_m)
            assert abs(force) <= controller.force_limit_now_n
        limits.append(controller.force_limit_now_n)
    return limits


def test_a_stuck_output_grows_the_limit_after_four_windows_up_to_the_ceiling():
    limits = _limits(_controller(), 8, performance_m=1.0)  # z = r: nothing moves
    stuck = BOUND_STUCK_WINDOWS - 1
    assert limits == [1.0] * stuck + [2.0, 4.0, 8.0, 8.0, 8.0][: 8 - stuck]


def test_an_output_that_follows_keeps_the_limit_although_saturated():
    # RMS z = 0.7 RMS r: just below the stuck level sqrt(0.5) = 0.707
    assert _limits(_controller(), 10, performance_m=0.7) == [1.0] * 10


def test_once_the_output_follows_the_grown_limit_gets_headroom():
    controller = _controller(force_limit_ceiling_n=100.0)
    grown = _limits(controller, BOUND_STUCK_WINDOWS + 1, performance_m=1.0)[-1]
    assert grown == 4.0
    after = _limits(controller, 3, performance_m=0.1)
    assert after == [BOUND_HEADROOM * grown] * 3  # once, then it stays


def test_the_headroom_stops_at_the_ceiling():
    controller = _controller(force_limit_ceiling_n=5.0)
    _limits(controller, BOUND_STUCK_WINDOWS + 1, performance_m=1.0)
    assert _limits(controller, 1, performance_m=0.1) == [5.0]


def test_growth_one_or_no_saturation_keeps_the_fixed_limit():
    assert _limits(_controller(force_limit_growth=1.0), 8, 1.0) == [1.0] * 8
    assert _limits(_controller(saturation_enabled=False), 2, 1.0) == [math.inf] * 2


def test_a_ceiling_below_the_limit_is_the_limit():
    assert _limits(_controller(force_limit_ceiling_n=0.0), 8, 1.0) == [1.0] * 8


def test_reset_starts_the_limit_and_its_window_again():
    controller = _controller()
    _limits(controller, 6, performance_m=1.0)
    assert controller.force_limit_now_n > 1.0
    controller.reset()
    controller.set_adaptation(False)
    assert _limits(controller, 1, performance_m=1.0) == [1.0]


@pytest.mark.parametrize(
    'key, value',
    [('force_limit_growth', 0.5), ('force_limit_window_s', 0.0), ('force_limit_ceiling_n', -1.0)],
)
def test_bad_bound_settings_name_the_key(key, value, tmp_path):
    text = resolve_scenario('example_5_1').read_text(encoding='utf-8')
    path = tmp_path / 'bad.yaml'
    path.write_text(text.replace('    controller:\n', f'    controller:\n      {key}: {value}\n'))
    with pytest.raises(ScenarioError, match=f'controller.{key}') as error:
        load_scenario(path)
    assert '\n' not in str(error.value)


def test_once_it_follows_the_restart_relearns_with_a_stiffer_loop():
    """force_limit_restart: the window that follows after a growth of 4 restarts the learning
    at theta0 and P0, with (R_u + 1) / 1 divided by 4 (paper form: rho = 1)."""
    controller = _controller(
        force_limit_restart=True, force_limit_ceiling_n=100.0, control_weight=400.0, alpha=0.1
    )
    controller.set_adaptation(True)
    _limits(controller, BOUND_STUCK_WINDOWS + 1, performance_m=1.0)  # grows to 4
    assert controller.learning_restarts == 0
    assert controller.covariance_trace() < 3 * 0.1  # it has learned
    _limits(controller, 1, performance_m=0.1)  # follows: headroom and the restart
    assert controller.learning_restarts == 1 and controller.force_limit_now_n == 8.0
    np.testing.assert_array_equal(controller.theta, np.full(3, 1e3))  # theta0
    np.testing.assert_array_equal(controller.covariance_sqrt, math.sqrt(0.1) * np.eye(3))
    weight = controller.kernel_arrays.bound[BOUND_SQRT_WEIGHT] ** 2
    assert weight == pytest.approx((400.0 + 1.0) / 4.0 - 1.0, rel=1e-12)


def test_without_restart_the_learning_goes_on():
    controller = _controller(force_limit_ceiling_n=100.0, control_weight=400.0)
    controller.set_adaptation(True)
    _limits(controller, BOUND_STUCK_WINDOWS + 2, performance_m=1.0)
    _limits(controller, 1, performance_m=0.1)
    assert controller.learning_restarts == 0
    assert controller.kernel_arrays.bound[BOUND_SQRT_WEIGHT] ** 2 == pytest.approx(400.0)
