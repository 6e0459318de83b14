"""One TOML configuration for the pipeline: packaged defaults, a user file, then CLI options."""

from __future__ import annotations

import tomllib
from dataclasses import fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

from tennis_coach.errors import InputError


def load_toml(path: Path | None, defaults_resource: str = "defaults.toml",
              package: str = "tennis_coach") -> dict[str, dict[str, Any]]:
    """Packaged defaults updated section by section with a user TOML file (unknown keys refused)."""
    config = tomllib.loads(resources.files(package).joinpath(defaults_resource).read_text())
    if path is None:
        return config
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "config file not found")
    try:
        user = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
        raise InputError(path, f"not valid TOML ({error})") from None
    for section, values in user.items():
        if section not in config or not isinstance(values, dict):
            raise InputError(path, f"unknown section [{section}] (known: {', '.join(config)})")
        unknown = set(values) - set(config[section])
        if unknown:
            raise InputError(path, f"unknown key(s) in [{section}]: {', '.join(sorted(unknown))}")
        config[section].update(values)
    return config


def build(cls: type, values: dict[str, Any], path: Path | None) -> Any:
    """Instantiate a config dataclass, turning wrong types into an InputError naming the file."""
    names = {f.name: f for f in fields(cls)}
    kwargs = {}
    for key, value in values.items():
        if key not in names:
            continue
        default = names[key].default
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise InputError(path, f"{key} must be a number, got {value!r}")
            value = type(default)(value)
        kwargs[key] = value
    return cls(**kwargs)


def override(obj: Any, **changes: Any) -> Any:
    """A copy of a config dataclass with the given non-None fields replaced."""
    return replace(obj, **{k: v for k, v in changes.items() if v is not None})
