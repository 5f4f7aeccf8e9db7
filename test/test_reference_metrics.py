"""The metrics of every bundled scenario, to the last bit, against a recorded reference.

``data/reference_metrics.json`` holds ``analyse(simulate(scenario))`` of each bundled scenario
at its own duration, recorded before the kernels were rewritten for speed (issue 11) with
kernels that did the same arithmetic in another order of passes. A kernel change that changes
rounding anywhere in the loop (plant, friction, command, RCAC, PID) changes these numbers;
such a change is deliberate and re-records the file (``python test/test_reference_metrics.py
--write``), saying why in its commit. The values depend on libm and BLAS results on this
machine kind (the zoh model comes from scipy.linalg.expm).
"""

import json
import sys
from pathlib import Path

import pytest

from rcac_friction_ros.core.analysis import analyse
from rcac_friction_ros.core.engine import simulate
from rcac_friction_ros.scenarios import list_examples, load_scenario, resolve_scenario

REFERENCE = Path(__file__).parent / 'data' / 'reference_metrics.json'


def _metrics(name: str) -> dict:
    # through JSON, as recorded: tuples become lists, floats round-trip exactly
    return json.loads(json.dumps(analyse(simulate(load_scenario(resolve_scenario(name))))))


def _reference() -> dict:
    return json.loads(REFERENCE.read_text())


def test_every_bundled_scenario_has_a_reference():
    assert sorted(_reference()) == sorted(list_examples())


@pytest.mark.parametrize('name', sorted(list_examples()))
def test_the_metrics_equal_the_recorded_ones_to_the_last_bit(name):
    expected, got = _reference()[name], _metrics(name)
    differing = {
        key: (expected[key], got.get(key)) for key in expected if got.get(key) != expected[key]
    }
    assert not differing, f'{name}: metrics differ from {REFERENCE.name}: {differing}'
    assert got == expected


if __name__ == '__main__' and sys.argv[1:] == ['--write']:
    REFERENCE.write_text(
        json.dumps(
            {name: _metrics(name) for name in sorted(list_examples())}, indent=1, sort_keys=True
        )
    )
