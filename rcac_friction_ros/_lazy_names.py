"""Names of a package loaded on first use (PEP 562), for packages whose modules import the
core (numba, numpy) while a light command needs only a few of them (`rcac-sim --list`)."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping


def lazy_names(
    package: str, module_of: Mapping[str, str]
) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package`` for the names in ``module_of``
    (name -> module relative to the package, e.g. ``'.loader'``). A name is imported on its
    first look-up and then kept in the package, so later look-ups do not come back here."""

    def load(name: str):
        module = module_of.get(name)
        if module is None:
            raise AttributeError(f'module {package!r} has no attribute {name!r}')
        value = getattr(importlib.import_module(module, package), name)
        setattr(sys.modules[package], name, value)
        return value

    def names() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(module_of))

    return load, names
