"""Parameter sweeps over a scenario: the spec, its points, where they run, the tables, plots.

``rcac-sweep`` (cli/sweep.py) is the command; docs/sweep.md the user's guide. The modules, from
the spec to the figures: :mod:`.forms` (how a key's values are written), :mod:`.spec` (the
spec file), :mod:`.points` (the points and their check), :mod:`.worker` (one point's run and
metrics), :mod:`.runners` (local processes or a Dask cluster), :mod:`.store` (the sweep
directory: resume log and tables), :mod:`.progress` and :mod:`.plots`.
"""

from .forms import SweepError
from .plots import heat_map_possible, non_dominated, numeric_columns, plot_heat_map, plot_pareto
from .points import (
    SweepPoint,
    check_points,
    expand_points,
    point_source,
    settings_text,
    sweep_hash,
)
from .progress import SweepProgress
from .runners import DaskRunner, Job, LocalRunner, Outcome, RunnerError, default_worker_count
from .spec import SweepSpec, load_sweep_spec
from .store import SweepDirectory, check_directory, manifest_for, read_log, write_tables
from .worker import flat_metrics, run_point

__all__ = [
    'DaskRunner',
    'Job',
    'LocalRunner',
    'Outcome',
    'RunnerError',
    'SweepDirectory',
    'SweepError',
    'SweepPoint',
    'SweepProgress',
    'SweepSpec',
    'check_directory',
    'check_points',
    'default_worker_count',
    'expand_points',
    'flat_metrics',
    'heat_map_possible',
    'load_sweep_spec',
    'manifest_for',
    'non_dominated',
    'numeric_columns',
    'plot_heat_map',
    'plot_pareto',
    'point_source',
    'read_log',
    'run_point',
    'settings_text',
    'sweep_hash',
    'write_tables',
]
