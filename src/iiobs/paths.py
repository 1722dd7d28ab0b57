"""Where commands write: one rule for every ``--out``. A missing folder is made when the first
result is written; a file in the way, an existing folder where a file is to go, or a folder
that cannot be written is refused, in one line, before any work."""

from __future__ import annotations

import os
from pathlib import Path

from .errors import ConfigError


def _writable_ancestor(path: Path, option: str) -> None:
    existing = path
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"{option} {path}: {existing} is a file, not a folder")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{option} {path}: cannot write in {existing} (permission denied)")


def output_folder(path: str | os.PathLike, option: str = "--out") -> Path:
    """``path`` as an output folder, checked (it is made when results are written)."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{option} {out}: exists and is not a folder")
    _writable_ancestor(out, option)
    return out


def output_file(
    path: str | os.PathLike, option: str = "--out", suffix: str | None = None, what: str = "file"
) -> Path:
    """``path`` as an output file (with ``suffix``, when given), checked; its folder is made
    when it is written."""
    out = Path(path)
    if out.is_dir() or (suffix is not None and out.suffix.lower() != suffix):
        name = f"NAME{suffix}" if suffix else "a file name"
        raise ConfigError(f"{option} {out}: give the path of the {what} to write ({name})")
    _writable_ancestor(out.parent, option)
    return out


def prepare(path: Path) -> Path:
    """Make the folder a checked output file goes in; returns the file's path."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return path
