"""Reading driveline configurations: a preset name or a TOML file (the CLIs' one entry).

The schema is :mod:`sim.config`'s (``docs/driveline-toml.md``); this module adds the file
I/O that ``sim`` does not do, and reports file problems (missing file, TOML syntax error
with its line) as :class:`~sim.errors.ConfigError` naming the file.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from sim.config import DrivelineConfig, config_from_dict
from sim.errors import ConfigError
from sim.presets import load_preset, preset_names

__all__ = ["DrivelineConfig", "load_config", "read_toml"]


def read_toml(path: str | os.PathLike[str]) -> dict[str, object]:
    """Parse a TOML file, reporting problems as :class:`ConfigError` naming the file.

    Parameters
    ----------
    path : str or path-like
        The file.
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError("no such file", source=str(p))
    if p.is_dir():
        raise ConfigError("is a directory, expected a TOML driveline file", source=str(p))
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:  # the message carries "(at line L, column C)"
        raise ConfigError(f"invalid TOML: {exc}", source=str(p)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not a UTF-8 text file ({exc.reason} at byte {exc.start})",
                          source=str(p)) from None
    except PermissionError:
        raise ConfigError("permission denied", source=str(p)) from None


def load_config(spec: str | os.PathLike[str]) -> DrivelineConfig:
    """Load a driveline configuration from a preset name or a TOML file path.

    Parameters
    ----------
    spec : str or path-like
        A preset name (:func:`sim.presets.preset_names`: ``table1-540``, ``table1-1000``,
        ``mower-fleet``, ``front-rear``) or the path of a ``.toml`` driveline file. A file
        that exists wins over a preset of the same name only when written as a path
        (``./table1-540``).

    Returns
    -------
    DrivelineConfig
        The validated driveline, its default excitation and ``[fleet]`` ranges.

    Raises
    ------
    ConfigError
        Naming the file (or preset), the field and what was expected.
    """
    text = os.fspath(spec)
    if text in preset_names():
        return load_preset(text)
    p = Path(text)
    if not p.exists() and p.suffix.lower() != ".toml" and os.sep not in text \
            and "/" not in text:
        raise ConfigError(f"{text!r} is neither a preset nor an existing file; presets: "
                          f"{', '.join(preset_names())}, or give the path of a .toml file")
    return config_from_dict(read_toml(p), source=str(p))
