"""The bundled example scenarios: ``config/<name>.yaml`` in the source tree or the install."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import PACKAGE, ScenarioError


def _installed_config_dir() -> Path | None:
    """``share/rcac_friction_ros/config`` of a colcon install, if ament_index finds one."""
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory(PACKAGE)) / 'config'
    except Exception:  # not installed, no AMENT_PREFIX_PATH, or no ament_index at all
        return None


def _config_dirs() -> list[Path]:
    """Where bundled scenarios live: the source tree's config/, then the installed share/."""
    source_tree = Path(__file__).resolve().parents[2]
    candidates = []
    if (source_tree / 'package.xml').is_file():
        candidates.append(source_tree / 'config')
    candidates.append(_installed_config_dir())
    found = []
    for directory in candidates:
        if directory is not None and directory.is_dir() and directory not in found:
            found.append(directory)
    return found


def list_examples() -> list[str]:
    """Names of the bundled scenario files (``config/<name>.yaml``), sorted."""
    return sorted({path.stem for directory in _config_dirs() for path in directory.glob('*.yaml')})


def resolve_scenario(name_or_path: str | os.PathLike) -> Path:
    """The scenario file meant by a path to an existing file or a bundled example name.

    ``example_5_1`` and ``example_5_1.yaml`` both name a bundled example; anything else is
    taken as a path.

    Raises
    ------
    ScenarioError
        If there is no such file and no such example (the message lists the examples), or the
        path names a directory or a device.
    """
    candidate = Path(name_or_path).expanduser()
    if candidate.is_file():
        return candidate.resolve()
    if candidate.exists():
        what = 'a directory' if candidate.is_dir() else 'not a regular file'
        raise ScenarioError(f'{name_or_path}: {what}: allowed a scenario file or an example name')
    if candidate.parent == Path('.') and candidate.suffix in ('', '.yaml'):
        for directory in _config_dirs():
            bundled = directory / f'{candidate.stem}.yaml'
            if bundled.is_file():
                return bundled
    examples = ', '.join(list_examples()) or 'none found'
    raise ScenarioError(
        f'{name_or_path}: no such scenario file and no bundled example of that name: '
        f'allowed a path to a file or one of: {examples}'
    )
