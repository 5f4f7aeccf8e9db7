"""A sweep directory: its spec hash, the append-only log of finished points, the tables.

::

    DIR/sweep.json      the sweep: spec hash, spec and base files, point count, keys
    DIR/points.jsonl    one JSON line per finished point, in finishing order (what resumes)
    DIR/table.csv       every point's row in point-id order, rewritten at the end of a run
    DIR/table.jsonl     the same rows as JSON lines
    DIR/table.parquet   the same, when pyarrow is importable (optional)

A line of ``points.jsonl`` is written, flushed and fsynced as its point finishes, so a killed
sweep loses only the points that were running. A sweep resumes when DIR's spec hash is its
own; DIR holding another sweep, or files but no sweep, is refused. A lock file keeps two
sweeps out of one directory.
"""

from __future__ import annotations

import csv
import fcntl
import importlib
import importlib.util
import io
import json
import os
import time
from pathlib import Path

from ..output_files import OutputPathError, check_output_path, write_output
from .forms import SweepError
from .worker import RUN_COLUMNS

MANIFEST = 'sweep.json'
LOG = 'points.jsonl'
LOCK = '.rcac_sweep.lock'
TABLE = 'table'
MANIFEST_FORMAT = 1
HEAD_COLUMNS = ('point_id', 'status', 'error')


def _read_manifest(directory: Path) -> dict | None:
    try:
        return json.loads((directory / MANIFEST).read_text(encoding='utf-8'))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as error:
        raise SweepError(f'--out {directory}: cannot read {MANIFEST}: {error}') from error


def check_directory(directory: Path, spec_hash: str) -> None:
    """Refuse ``directory`` (writing nothing) unless it is new, empty, or holds this sweep."""
    if directory.exists() and not directory.is_dir():
        raise SweepError(f'--out {directory}: not a directory')
    if not directory.is_dir():
        existing = next(p for p in (directory, *directory.parents) if p.exists())
        if not existing.is_dir():
            raise SweepError(f'--out {directory}: {existing} is not a directory')
        return  # created with its parents when the first point starts
    manifest = _read_manifest(directory)
    if manifest is None:
        if any(path.name != LOCK for path in directory.iterdir()):
            raise SweepError(
                f'--out {directory}: holds files but no sweep ({MANIFEST}): allowed a new or '
                'empty directory, or one of this sweep'
            )
        return
    if manifest.get('spec_hash') != spec_hash:
        raise SweepError(
            f'--out {directory} holds a sweep of another spec ({manifest.get("spec", "?")}, '
            f'hash {str(manifest.get("spec_hash"))[:12]}, this one {spec_hash[:12]}): use '
            'another directory, or delete it to start again'
        )
    for path in table_paths(directory):  # before any point runs, not after the last
        try:
            check_output_path(path)
        except OutputPathError as error:
            raise SweepError(str(error)) from None


def table_paths(directory: Path) -> list[Path]:
    """The table files of a sweep directory: CSV, JSON lines, Parquet."""
    return [directory / f'{TABLE}.{suffix}' for suffix in ('csv', 'jsonl', 'parquet')]


def _json_line(row: dict) -> str:
    return json.dumps(row, allow_nan=False, separators=(',', ':')) + '\n'


class SweepDirectory:
    """An open sweep directory: locked, its manifest written, its log open for appending.

    Use as a context manager; :attr:`finished` holds the rows of the points already finished
    (by point id) when it is entered.
    """

    def __init__(self, directory: Path, manifest: dict):
        self.directory = directory
        self._manifest = {'format': MANIFEST_FORMAT, **manifest}
        self.finished: dict[int, dict] = {}
        self._lock = None
        self._log = None

    def __enter__(self) -> SweepDirectory:
        self.directory.mkdir(parents=True, exist_ok=True)
        self._lock = open(self.directory / LOCK, 'w')  # held until __exit__
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as error:
            self._lock.close()
            raise SweepError(f'--out {self.directory}: another rcac-sweep uses it') from error
        try:
            check_directory(self.directory, self._manifest['spec_hash'])  # again, locked
            if _read_manifest(self.directory) is None:
                write_output(
                    self.directory / MANIFEST, json.dumps(self._manifest, indent=1) + '\n'
                )
            log_path = self.directory / LOG
            self.finished, good_bytes = read_log(log_path)
            self._log = open(log_path, 'ab')  # held until __exit__
            self._log.truncate(good_bytes)  # a line cut short by a kill is dropped
        except BaseException:
            self._lock.close()
            raise
        return self

    def __exit__(self, *exc_info) -> None:
        self._log.close()
        self._lock.close()

    def append(self, row: dict) -> None:
        """Record a finished point: one JSON line, flushed and fsynced before returning."""
        self._log.write(_json_line(row).encode())
        self._log.flush()
        os.fsync(self._log.fileno())
        self.finished[row['point_id']] = row


def read_log(path: Path) -> tuple[dict[int, dict], int]:
    """({point id: row} of the log at ``path``, bytes of its complete lines).

    A last line without its newline (the sweep was killed while writing it) is not counted;
    any other line that is not a JSON row with an integer point_id is an error.
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}, 0
    end = data.rfind(b'\n') + 1
    finished = {}
    for number, line in enumerate(data[:end].splitlines(), start=1):
        try:
            row = json.loads(line)
        except ValueError as error:
            raise SweepError(f'{path} line {number}: not JSON ({error})') from error
        if not isinstance(row, dict) or type(row.get('point_id')) is not int:
            raise SweepError(f'{path} line {number}: not a point row (no integer point_id)')
        finished[row['point_id']] = row
    return finished, end


def table_columns(rows: list[dict], settings_columns: list[str]) -> list[str]:
    """Head, settings, then every metric in first-seen order, then the run columns."""
    columns = [*HEAD_COLUMNS, *settings_columns]
    seen = set(columns) | set(RUN_COLUMNS)
    for row in rows:
        for key in row:
            if key not in seen:
                seen.add(key)
                columns.append(key)
    return columns + [column for column in RUN_COLUMNS if any(column in r for r in rows)]


def _csv_cell(value) -> str:
    """Text as is, a missing or None value empty, anything else as JSON (lists, true/false,
    floats to the last digit)."""
    if value is None:
        return ''
    if isinstance(value, str):
        return value
    return json.dumps(value, allow_nan=False)


def _write_parquet(path: Path, columns: list[str], rows: list[dict]) -> str:
    """Write the table as Parquet if pyarrow is importable: '' or why not."""
    # optional, not a dependency: imported by name, only where it is installed
    if importlib.util.find_spec('pyarrow') is None:
        return 'pyarrow is not installed'
    pyarrow = importlib.import_module('pyarrow')
    parquet = importlib.import_module('pyarrow.parquet')
    try:
        table = pyarrow.Table.from_pylist([{c: row.get(c) for c in columns} for row in rows])
        sink = io.BytesIO()
        parquet.write_table(table, sink)
    except (ValueError, TypeError) as error:  # pyarrow's ArrowInvalid is a ValueError
        return f'pyarrow: {error}'
    write_output(path, sink.getvalue())
    return ''


def write_tables(
    directory: Path, rows: list[dict], settings_columns: list[str]
) -> tuple[list[Path], str]:
    """Write ``rows`` (sorted by point id) as CSV, JSON lines, and Parquet when pyarrow is
    importable; (the paths written, why there is no Parquet file or '')."""
    rows = sorted(rows, key=lambda row: row['point_id'])
    columns = table_columns(rows, settings_columns)
    text = io.StringIO()
    writer = csv.writer(text, lineterminator='\n')
    writer.writerow(columns)
    writer.writerows([[_csv_cell(row.get(column)) for column in columns] for row in rows])
    csv_path, jsonl_path, parquet_path = table_paths(directory)
    written = [csv_path, jsonl_path]
    write_output(csv_path, text.getvalue())
    write_output(jsonl_path, ''.join(_json_line(row) for row in rows))
    no_parquet = _write_parquet(parquet_path, columns, rows)
    if not no_parquet:
        written.append(parquet_path)
    return written, no_parquet


def manifest_for(spec_hash: str, spec_path: Path, base_path: Path, points: int, keys) -> dict:
    """What ``sweep.json`` says of a sweep."""
    return {
        'spec_hash': spec_hash,
        'spec': str(spec_path),
        'base': str(base_path),
        'points': points,
        'keys': list(keys),
        'created_unix_s': time.time(),
    }
