"""Typed tables: the one way iiobs validates what users write (scenario files, their [realism]
section, sweep files), as pydantic models whose bad values become one-line ConfigErrors naming
the file, the table and the key.

A table's field says what it must be with :func:`setting` (``must``: the phrase of the error
message, e.g. ``"a number > 0"``, with units), and what it means in its description (the JSON
schema in ``docs/scenario.schema.json`` is generated from these models).
"""

from __future__ import annotations

import types
import typing
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar, TypeVar, Union

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError

from .errors import ConfigError

# Scalars are strict (TOML's 1 is no bool, "2" no number); containers are lax so that Python
# callers may pass tuples where a file has lists.
Num = Annotated[float, Strict(), Field(allow_inf_nan=False)]
Pos = Annotated[float, Strict(), Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Strict(), Field(ge=0, allow_inf_nan=False)]
Probability = Annotated[float, Strict(), Field(ge=0, lt=1, allow_inf_nan=False)]
NonNegs = Annotated[list[NonNeg], Field(min_length=1)]
Int = Annotated[int, Strict()]
Bool = Annotated[bool, Strict()]
Str = Annotated[str, Strict()]
Vec3 = tuple[Num, Num, Num]

T = TypeVar("T", bound="Table")
# pydantic validates a nested table through its __init__: set while a validation runs
_VALIDATING: ContextVar[bool] = ContextVar("iiobs_validating", default=False)


def setting(default: Any = ..., must: str = "", doc: str = "") -> Any:
    """A table's field: its default (``...``: required), what it must be (the error message's
    phrase, with units) and what it means."""
    # pydantic copies a mutable default for each instance
    extra: dict[str, Any] | None = {"must": must} if must else None
    return Field(default, description=doc or must or None, json_schema_extra=extra)


class Table(BaseModel):
    """A TOML table as a typed, immutable value. Built from Python (``Table(**values)``) or
    from a file's table (:meth:`parse`), a bad value is a :class:`ConfigError` naming it."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=False)
    #: the table's name in messages (``"control"`` is ``[control]``; ``""`` the top level)
    TABLE: ClassVar[str] = ""
    #: the message for keys the table does not have, from ``keys``, ``where`` and ``allowed``
    UNKNOWN: ClassVar[str] = "unknown key '{key}' in [{where}] (allowed: {allowed})"

    def __init__(self, **values: Any) -> None:
        if _VALIDATING.get():  # a table within a table: the outer one names the error
            super().__init__(**values)
            return
        token = _VALIDATING.set(True)
        try:
            super().__init__(**values)
        except ValidationError as exc:
            raise table_error(type(self), exc, values, "") from None
        finally:
            _VALIDATING.reset(token)

    @classmethod
    def parse(cls: type[T], table: Any, source: str) -> T:
        """``table`` (as read from ``source``'s TOML) checked, defaults filled in."""
        if not isinstance(table, dict):
            raise ConfigError(f"{source}: [{cls.TABLE or 'top level'}] must be a table")
        token = _VALIDATING.set(True)
        try:
            return cls.model_validate(table)
        except ValidationError as exc:
            raise table_error(cls, exc, table, source) from None
        finally:
            _VALIDATING.reset(token)

    def as_table(self) -> dict[str, Any]:
        """The values as a TOML-like table (None values dropped: TOML has no null)."""
        return _drop_none(self.model_dump(mode="json"))

    def replaced(self: T, **changes: Any) -> T:
        """A copy with ``changes``, checked like the original."""
        return type(self)(**{**dict(self), **changes})


def _drop_none(table: dict) -> dict:
    return {
        k: _drop_none(v) if isinstance(v, dict) else v for k, v in table.items() if v is not None
    }


def _members(annotation: Any) -> tuple[Any, ...]:
    """The types an annotation allows (Annotated and Optional unwrapped)."""
    while typing.get_origin(annotation) is Annotated:
        annotation = typing.get_args(annotation)[0]
    if typing.get_origin(annotation) in (Union, types.UnionType):
        return tuple(m for a in typing.get_args(annotation) for m in _members(a))
    return (annotation,)


def _tables(annotation: Any) -> list[type[Table]]:
    return [m for m in _members(annotation) if isinstance(m, type) and issubclass(m, Table)]


def _member(tables: list[type[Table]], tag: Any) -> type[Table] | None:
    """The table of a union that a location's branch tag names: its class name, or its
    ``kind`` (a tagged union's)."""
    for t in tables:
        kind = t.model_fields.get("kind")
        if tag == t.__name__ or (kind is not None and kind.default == tag):
            return t
    return None


def _value_at(data: Any, path: list) -> Any:
    for part in path:
        if isinstance(data, dict) and part in data:
            data = data[part]
        else:
            return None
    return data


@dataclass
class _Located:
    """Where a pydantic error location points: the tables on the way, the table (or union of
    tables) it ends in, the key and its path in the data."""

    where: list[str]
    node: type[Table]
    unions: list[type[Table]] = field(default_factory=list)
    path: list[str] = field(default_factory=list)
    name: str | None = None
    #: the error is about an entry of the key's value (a list's), not the key itself
    inside: bool = False
    #: False for the error of a union's non-table branch when a table was given
    relevant: bool = True


def _locate(cls: type[Table], loc: tuple, data: Any) -> _Located:
    at = _Located([cls.TABLE] if cls.TABLE else [], cls)
    parts = list(loc)
    while parts:
        part = parts.pop(0)
        if at.unions:  # a union's location names its branch
            member = _member(at.unions, part)
            if member is None:
                at.relevant = False
                return at
            at.node, at.unions = member, []
            continue
        if not isinstance(part, str):
            return at
        at.path.append(part)
        spec = at.node.model_fields.get(part)
        tables = _tables(spec.annotation) if spec is not None else []
        if spec is None or not (tables and isinstance(_value_at(data, at.path), dict)):
            at.name, at.inside = part, bool(parts)
            return at
        at.where.append(part)
        others = [m for m in _members(spec.annotation) if m is not type(None)]
        if len(others) == 1:
            at.node = tables[0]
        else:
            at.unions = tables
    return at


def table_error(cls: type[Table], exc: ValidationError, data: Any, source: str) -> ConfigError:
    """A one-line ConfigError from pydantic's errors: which file, table and key, what was
    given and what it must be."""
    errors = exc.errors()
    located = [_locate(cls, e["loc"], data) for e in errors]
    i = next((i for i, at in enumerate(located) if at.relevant), 0)
    err, at = errors[i], located[i]
    kind = err["type"]
    prefix = f"{source}: " if source else ""
    table = ".".join(at.where) or "top level"
    value = _value_at(data, at.path)
    if kind == "value_error":
        message = str(err["ctx"]["error"]) if "ctx" in err else err["msg"]
        if message.startswith("[") or not at.where:  # names its own table, or top level
            return ConfigError(prefix + message)
        return ConfigError(f"{prefix}[{table}] {message}")
    if kind in ("union_tag_invalid", "union_tag_not_found"):
        tags = ", ".join(str(t.model_fields["kind"].default) for t in at.unions)
        given = _value_at(data, [*at.path, "kind"])
        return ConfigError(f"{prefix}[{table}] kind must be one of {tags}, got {given!r}")
    if at.name is None:
        return ConfigError(f"{prefix}[{table}] must be a table")
    node = at.node
    spec = node.model_fields.get(at.name)
    if spec is None:
        sections = [k for k, f in node.model_fields.items() if _tables(f.annotation)]
        if sections and isinstance(value, dict):
            return ConfigError(
                f"{prefix}unknown section [{'.'.join([*at.where, at.name])}] "
                f"(allowed: {', '.join(sorted(sections))})"
            )
        allowed = ", ".join(node.model_fields)
        return ConfigError(prefix + node.UNKNOWN.format(key=at.name, where=table, allowed=allowed))
    extra = spec.json_schema_extra if isinstance(spec.json_schema_extra, dict) else {}
    must = str(extra.get("must") or spec.description or "of another type")
    if kind in ("missing", "missing_argument") and not at.inside:
        return ConfigError(f"{prefix}[{table}] needs '{at.name}' ({must})")
    return ConfigError(f"{prefix}[{table}] {at.name} = {value!r} must be {must}")


def json_schema(cls: type[Table], title: str) -> dict:
    """The JSON schema (draft 2020-12) of a file that is ``cls``'s table, for editors and
    docs: every key's type, default, unit and what it must be (``must``)."""
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        **cls.model_json_schema(),
        "title": title,
    }
