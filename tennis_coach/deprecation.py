"""Names that moved to another module keep working at their old place for one release, with a
DeprecationWarning that names the new place (a module's `__getattr__ = moved_names(...)`)."""

from __future__ import annotations

import importlib
import warnings
from collections.abc import Callable
from typing import Any

REMOVED_IN = "tennis-coach 0.3"


def moved_names(old_module: str, new_modules: dict[str, str]) -> Callable[[str], Any]:
    """A module `__getattr__` giving each name of `new_modules` (name -> the module it moved
    to, which must stand below the old one) with a DeprecationWarning."""

    def __getattr__(name: str) -> Any:
        if name not in new_modules:
            raise AttributeError(f"module {old_module!r} has no attribute {name!r}")
        warnings.warn(f"{old_module}.{name} moved to {new_modules[name]}.{name}; the old name "
                      f"goes in {REMOVED_IN}", DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(new_modules[name]), name)

    return __getattr__
