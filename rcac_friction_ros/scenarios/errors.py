"""The scenarios' error type and package name, in a module of their own that imports nothing
else of the package: ``rcac-sim --list`` (scenarios/examples.py) needs them without loading
the core (numba, numpy)."""

from __future__ import annotations

PACKAGE = 'rcac_friction_ros'


class ScenarioError(ValueError):
    """An invalid scenario file or parameter set.

    Attributes
    ----------
    key : the dotted parameter name at fault, or None when the error concerns the whole file.
    """

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key
