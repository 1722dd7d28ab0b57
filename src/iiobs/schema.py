"""The hand-written TOML schema machinery shared by scenarios, their [realism] section and
sweeps, and the file readers they share.

A schema maps each key to ``(default, validator, what it must be)``; :func:`section` checks a
table against it and fills the defaults, naming the file, table and key at fault.
"""

from __future__ import annotations

import copy
import json
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

REQUIRED = object()  # a schema default: the key must be given
_num = (int, float)


def is_num(v) -> bool:
    return isinstance(v, _num) and not isinstance(v, bool) and math.isfinite(v)


def vec_or(*words: str) -> Callable[[Any], bool]:
    return lambda v: v in words or (isinstance(v, list) and all(is_num(x) for x in v))


def num_or(*words: str) -> Callable[[Any], bool]:
    return lambda v: v in words or is_num(v)


def num_vec_or(*words: str) -> Callable[[Any], bool]:
    return lambda v: num_or(*words)(v) or vec_or()(v)


def nonneg_num_or_vec(v) -> bool:
    return (is_num(v) and v >= 0) or (
        isinstance(v, list) and len(v) > 0 and all(is_num(x) and x >= 0 for x in v)
    )


POS = lambda v: is_num(v) and v > 0  # noqa: E731
NONNEG = lambda v: is_num(v) and v >= 0  # noqa: E731
PROBABILITY = lambda v: is_num(v) and 0 <= v < 1  # noqa: E731
BOOL = lambda v: isinstance(v, bool)  # noqa: E731
STR = lambda v: isinstance(v, str)  # noqa: E731
OPT_STR = lambda v: v is None or isinstance(v, str)  # noqa: E731
VEC3 = lambda v: isinstance(v, list) and len(v) == 3 and all(is_num(x) for x in v)  # noqa: E731


def section(table: dict, schema: dict, where: str, source: str) -> dict:
    """``table`` checked against ``schema``, defaults filled in (deep copies)."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source}: [{where}] must be a table")
    unknown = sorted(set(table) - set(schema))
    if unknown:
        raise ConfigError(
            f"{source}: unknown key '{unknown[0]}' in [{where}] (allowed: {', '.join(schema)})"
        )
    out = {}
    for key, (default, ok, what) in schema.items():
        if key not in table and default is REQUIRED:
            raise ConfigError(f"{source}: [{where}] needs '{key}' ({what})")
        value = table.get(key, default)
        if key in table and not ok(value):
            raise ConfigError(f"{source}: [{where}] {key} = {value!r} must be {what}")
        out[key] = copy.deepcopy(value)
    return out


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
