"""The one TOML loader of the project: packaged defaults, a user file, then command-line options.

Precedence, for every command: defaults < the `--config` file < options given on the command
line. A user file may only hold the sections and keys of the defaults, each value of the
default's type (a bool is `true` or `false`, a string is quoted, a float field takes any finite
number, a list keeps its length); anything else raises `InputError(path, problem)`.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from tennis_coach.errors import InputError


def load_toml(path: Path | None, defaults_resource: str = "defaults.toml",
              package: str = "tennis_coach") -> dict[str, dict[str, Any]]:
    """Packaged defaults updated section by section with a user TOML file, type-checked."""
    text = resources.files(package).joinpath(defaults_resource).read_text(encoding="utf-8")
    config = tomllib.loads(text)
    if path is not None:
        merge_checked(config, read_toml_file(Path(path)), Path(path))
    return config


def read_toml_file(path: Path) -> dict[str, Any]:
    """A user's TOML file; InputError if it is absent, unreadable or not TOML."""
    if not path.is_file():
        raise InputError(path, "config file not found")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as error:
        raise InputError(path, f"cannot read config file: {error}") from None
    except tomllib.TOMLDecodeError as error:
        raise InputError(path, f"not valid TOML: {error}") from None


def merge_checked(config: dict[str, dict[str, Any]], user: dict[str, Any], path: Path) -> None:
    """Override `config` in place with `user`, checking sections, keys, types and lengths."""
    for section, table in user.items():
        if section not in config or not isinstance(table, dict):
            raise InputError(path, f"unknown section [{section}] (known: {', '.join(config)})")
        for key, value in table.items():
            if key not in config[section]:
                raise InputError(path, f"unknown key {key!r} in [{section}] (known: "
                                       f"{', '.join(config[section])})")
            default = config[section][key]
            if not same_kind(value, default):
                raise InputError(path, f"[{section}] {key} must be {describe(default)}, "
                                       f"not {value!r}")
            config[section][key] = value


def same_kind(value: Any, default: Any) -> bool:
    """Whether a user value may replace a default: same type, finite numbers, same length."""
    if isinstance(default, bool) or isinstance(value, bool):
        return type(value) is type(default)
    if isinstance(default, float):
        return isinstance(value, (int, float)) and math.isfinite(value)
    if isinstance(default, list):  # pairs keep two values; other lists need at least one
        length_ok = len(value) == 2 if len(default) == 2 else len(value) >= 1
        return (isinstance(value, list) and length_ok
                and all(same_kind(v, default[0]) for v in value))
    return type(value) is type(default)


def describe(default: Any) -> str:
    """What `same_kind` asks for, in words."""
    if isinstance(default, list):
        return "a list of 2 numbers" if len(default) == 2 else "a non-empty list of numbers"
    return {bool: "true or false", int: "an integer", float: "a finite number",
            str: "a quoted string"}[type(default)]


def build(cls: type, values: dict[str, Any]) -> Any:
    """Instantiate a config dataclass from checked values (ints become floats where needed)."""
    kinds = {f.name: f.default for f in fields(cls)}
    return cls(**{key: float(value) if isinstance(kinds[key], float) else value
                  for key, value in values.items() if key in kinds})


def override(obj: Any, **changes: Any) -> Any:
    """A copy of a config dataclass with the given non-None fields replaced."""
    return replace(obj, **{k: v for k, v in changes.items() if v is not None})
