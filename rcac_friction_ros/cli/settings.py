"""``rcac-settings``: the settings a controller's rule derives for a scenario, as a block.

::

    rcac-settings NAME|FILE

Prints the settings of the scenario's controller type's rule (docs/control.md, "Settings
from the model"; ``core/controllers/auto_settings.py`` for RCAC, ``pid_rule.py`` for PID) for the
scenario's nominal model and command, with the numbers they come from, as YAML to paste into
the scenario's ``controller`` block, or use
``controller.auto_settings: true`` to have them applied at load (keys the scenario gives win;
they are marked). Errors print one line on stderr and return 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import yaml

from ..core.spec import ConfigError
from ..scenarios import ScenarioError, load_scenario, resolve_scenario
from ..scenarios.loader import SETTINGS_RULES
from .arguments import HelpFormatter, OneLineParser, docstring_help
from .report import EXIT_USAGE

PROGRAM = 'rcac-settings'


def build_parser() -> argparse.ArgumentParser:
    description, epilog = docstring_help(__doc__)
    parser = OneLineParser(
        prog=PROGRAM, description=description, epilog=epilog, formatter_class=HelpFormatter
    )
    parser.add_argument(
        'scenario', metavar='NAME|FILE', help='bundled example name or scenario file'
    )
    return parser


def _yaml_value(value) -> str:
    """A setting's value as a YAML scalar that reads back equal: true/false, an integer, a
    float to the last bit (``1.0e+16``, never ``1e16``, which YAML 1.1 reads as a string), or
    a choice such as ``standard``."""
    return yaml.safe_dump({'v': value}, width=1 << 16).removeprefix('v: ').strip()


def settings_text(scenario) -> str:
    """The rule's controller block for ``scenario`` (RCAC or PID), with its derivation."""
    controller = scenario.controller
    rule = SETTINGS_RULES[controller.controller_type]
    delay = scenario.loop.actuation_delay_samples
    derived = rule.derive(scenario.plant, scenario.command, controller, frozenset(), delay)
    model = controller.nominal_model.describe() or "the plant's"
    lines = [
        f'# {PROGRAM}: the settings rule for {scenario.name} (nominal model: {model})',
        *(f'# {line}' for line in derived.derivation),
        'controller:',
        f'  auto_settings: {_yaml_value(controller.auto_settings)}',
    ]
    for key, value in derived.values.items():
        line = f'  {key}: {_yaml_value(value)}'
        loaded = getattr(controller, key)
        if controller.auto_settings and loaded != value:
            line += f'  # the scenario gives {_yaml_value(loaded)}, which wins'
        lines.append(line)
    return '\n'.join(lines) + '\n'


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_or_status(argv)
    if isinstance(args, int):  # --help, or a usage error already printed
        return args
    try:
        scenario = load_scenario(resolve_scenario(args.scenario))
        if scenario.controller.controller_type not in SETTINGS_RULES:
            raise ScenarioError(
                f'{args.scenario}: controller.type = {scenario.controller.controller_type!r}: '
                f'no settings rule (allowed: {", ".join(SETTINGS_RULES)})'
            )
        text = settings_text(scenario)
    except ScenarioError as error:
        print(f'{PROGRAM}: error: {error}', file=sys.stderr)
        return EXIT_USAGE
    except ConfigError as error:
        print(f'{PROGRAM}: error: {args.scenario}: controller.{error.body()}', file=sys.stderr)
        return EXIT_USAGE
    sys.stdout.write(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
