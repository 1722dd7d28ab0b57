"""Reading TOML and JSON files into tables, and writing numpy values to JSON, with errors
that name the file."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def read_toml(path: str | Path, what: str) -> dict:
    """The table in TOML file ``path``, or an IiobsError naming the file and ``what`` it is."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: bad TOML ({exc})") from None


def json_default(obj):
    """``json.dumps``'s default for numpy arrays and scalars."""
    import numpy as np  # loaded already wherever a numpy value exists: free here

    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def read_json_object(path: str | Path, what: str) -> dict:
    """The JSON object in ``path``, or an IiobsError naming the file and ``what`` it should be."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        doc = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: not a {what} (a JSON object)")
    return doc
