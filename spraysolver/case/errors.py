"""One-line refusals: ``ConfigError``, and the words for a key and what it allows, from the schema.

Every refusal of an input (case file, campaign file, ``--set``, an output directory) is one
``ConfigError`` line, ``'<file>: <dotted.key>: <what is allowed>'``. The "what is allowed"
text is derived from the pydantic schema itself (``allowed``), the same text
``docs/case-reference.md`` shows; ``describe`` turns a pydantic error into that line.
``ConfigError`` is for such refusals only, not for failures of a run.
"""

from __future__ import annotations

import datetime
import difflib
import math
import os
import re
import types
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types
from pydantic import BaseModel
from pydantic.fields import FieldInfo

from spraysolver.case.schema import INT64_MAX, Case, Side
from spraysolver.gas.models import GAS_SIDES


class BadInput(ValueError):
    """Input a command refuses before it does anything (exit 2): one line,
    ``'<where>: <key>: <what is allowed>'``, where ``where`` is a file, a directory or an
    option and ``key`` may be empty. Raised as such for what is not a case or campaign file
    (an output directory that holds another run, a path too long, too little disk space, a
    checkpoint that does not verify)."""

    def __init__(self, source: str | os.PathLike, key: str, message: str) -> None:
        self.source = str(source)
        self.key = key
        self.message = message
        prefix = f"{source}: {key}: " if key else f"{source}: "
        super().__init__(one_line(prefix + message))


class ConfigError(BadInput):
    """A refused value of a case or campaign file: ``where`` is the file, ``key`` the
    dotted key."""


def one_line(text: str) -> str:
    """Escape anything that would end the line (newlines, U+2028, control characters)."""
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def _unwrap(annotation: Any) -> tuple[Any, list[Any]]:
    """Strip ``Annotated`` and ``Optional`` layers: ``(bare type, constraint metadata)``."""
    meta: list[Any] = []
    while True:
        origin = get_origin(annotation)
        if origin is Annotated:
            annotation, *extra = get_args(annotation)
            for item in extra:
                meta.extend(item.metadata if isinstance(item, FieldInfo) else [item])
        elif origin in (Union, types.UnionType):
            args = [a for a in get_args(annotation) if a is not type(None)]
            if len(args) != 1:
                return annotation, meta
            annotation = args[0]
        else:
            return annotation, meta


def _is_model(annotation: Any) -> bool:
    return isinstance(annotation, type) and issubclass(annotation, BaseModel)


def models_of(annotation: Any) -> tuple[type[BaseModel], ...]:
    """The model classes a field holds: one, several (a tagged union), or none (a value)."""
    bare, _ = _unwrap(annotation)
    if get_origin(bare) is list:
        bare, _ = _unwrap(get_args(bare)[0])
    if _is_model(bare):
        return (bare,)
    if get_origin(bare) in (Union, types.UnionType):
        return tuple(a for a in get_args(bare) if _is_model(a))
    return ()


def tag_of(model: type[BaseModel]) -> str | None:
    """The ``type`` value that selects ``model`` in a tagged union, if it has one."""
    field = model.model_fields.get("type")
    if field is None:
        return None
    values = get_args(_unwrap(field.annotation)[0])
    return values[0] if len(values) == 1 else None


def toml_value(value: Any) -> str:
    """``value`` as it is written in TOML (inline form), kept on one line."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        escaped = value.replace("\\", "\\\\").replace('"', '\\"')
        return '"' + one_line(escaped) + '"'
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, BaseModel):
        value = value.model_dump(exclude_none=True)
    if isinstance(value, dict):
        items = ", ".join(f"{_key_text(k)} = {toml_value(v)}" for k, v in value.items())
        return "{" + items + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, datetime.date | datetime.time):
        return value.isoformat()
    return one_line(repr(value))


def _key_text(key: Any) -> str:
    """A key as TOML writes it: bare when it can be, quoted otherwise."""
    key = str(key)
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else toml_value(key)


def _number(value: float | int) -> str:
    if value == INT64_MAX:
        return "2^63 - 1"
    if value == -INT64_MAX - 1:
        return "-2^63"
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def or_list(values: list[str]) -> str:
    return values[0] if len(values) == 1 else ", ".join(values[:-1]) + " or " + values[-1]


def _bounds(meta: list[Any]) -> str:
    low = high = None
    for m in meta:
        if isinstance(m, annotated_types.Gt):
            low = f"> {_number(m.gt)}"
        elif isinstance(m, annotated_types.Ge):
            low = f">= {_number(m.ge)}"
        elif isinstance(m, annotated_types.Lt):
            high = f"< {_number(m.lt)}"
        elif isinstance(m, annotated_types.Le):
            high = f"<= {_number(m.le)}"
    return " and ".join(b for b in (low, high) if b)


def _lengths(meta: list[Any]) -> tuple[int | None, int | None]:
    low = high = None
    for m in meta:
        if isinstance(m, annotated_types.MinLen):
            low = m.min_length
        elif isinstance(m, annotated_types.MaxLen):
            high = m.max_length
    return low, high


def _allowed_type(annotation: Any, meta: list[Any], plural: bool = False) -> str:
    bare, inner = _unwrap(annotation)
    meta = [*meta, *inner]
    bounds = _bounds(meta)
    if bare is Side:
        kinds = [toml_value(k) for k in GAS_SIDES if k != "inflow"]
        return ", ".join(kinds) + ' or an inflow table {type = "inflow", rho = ..., p = ...}'
    if get_origin(bare) is Literal:
        return or_list([toml_value(v) for v in get_args(bare)])
    if bare is bool:
        return "true or false"
    if bare is int:
        if bounds == ">= -2^63 and <= 2^63 - 1":
            return "64-bit integers" if plural else "a 64-bit integer"
        text = "integers" if plural else "an integer"
        return f"{text} {bounds}" if bounds else text
    if bare is float:
        text = "finite numbers" if plural else "a finite number"
        return f"{text} {bounds}" if bounds else text
    if bare is str:
        return "strings" if plural else "a string"
    if get_origin(bare) is list:
        (item,) = get_args(bare)
        low, high = _lengths(meta)
        count = (
            f"{low}"
            if low == high and low is not None
            else f"{low} or {high}"
            if low is not None and high == low + 1
            else f"{low or 0} to {high}"
            if high is not None
            else f"at least {low or 0}"
        )
        return f"an array of {count} {_allowed_type(item, [], plural=True)}"
    models = models_of(bare)
    if len(models) > 1:
        tags = [toml_value(tag_of(m)) for m in models]
        return "a table with type = " + or_list(tags)
    if models:
        return "tables" if plural else "a table"
    return str(bare)


def allowed(field: FieldInfo) -> str:
    """What a field accepts, in words (``'an integer >= 2 and <= 2^63 - 1'``)."""
    return _allowed_type(field.annotation, list(field.metadata))


def _walk(
    loc: tuple, root: type[BaseModel] | None = None
) -> tuple[list[str], FieldInfo | None, type[BaseModel] | None, int | None]:
    """Follow a pydantic error location through the schema of ``root`` (default ``Case``).

    Returns the dotted-key parts as the user writes them (union tags and list indices
    dropped), the field reached (None if unknown), the model holding it, and the list
    index if the location ends inside an array.
    """
    candidates: tuple[type[BaseModel], ...] = (root or Case,)
    parts: list[str] = []
    field = holder = index = None
    for part in loc:
        if isinstance(part, int):
            listed = field is not None and get_origin(_unwrap(field.annotation)[0]) is list
            if listed and candidates:
                parts[-1] += f"[{part}]"  # an array of tables: name the table
            else:
                index = part
            continue
        if len(candidates) > 1:
            chosen = [m for m in candidates if tag_of(m) == part]
            if chosen:
                candidates = tuple(chosen)
                continue
        parts.append(part)
        holder = candidates[0] if len(candidates) == 1 else None
        field = holder.model_fields.get(part) if holder is not None else None
        candidates = models_of(field.annotation) if field is not None else ()
    return parts, field, holder, index


def describe(error: dict, root: type[BaseModel] | None = None) -> tuple[str, str]:
    """Turn one pydantic error of a ``root`` model (default ``Case``) into
    ``(dotted key, what is allowed)``."""
    parts, field, holder, index = _walk(error["loc"], root)
    key = ".".join(p if re.fullmatch(r"[A-Za-z0-9_-]+\[\d+\]", p) else _key_text(p) for p in parts)
    kind = error["type"]
    got = error.get("input")
    if kind == "extra_forbidden":
        names = sorted(holder.model_fields) if holder is not None else []
        what = "table" if isinstance(got, dict) else "key"
        hint = difflib.get_close_matches(parts[-1], names, n=1)
        message = f"unknown {what}"
        if hint:
            message += f" (did you mean {hint[0]!r}?)"
        return key, f"{message}; allowed here: {', '.join(names)}"
    if kind in ("union_tag_not_found", "union_tag_invalid"):
        tags = [toml_value(tag_of(m)) for m in models_of(field.annotation)] if field else []
        allowed_tags = or_list(tags) if tags else "a known type"
        if kind == "union_tag_not_found" or not isinstance(got, dict) or "type" not in got:
            return f"{key}.type", f"required key is missing; must be {allowed_tags}"
        return f"{key}.type", f"must be {allowed_tags} (got {short_text(got['type'])})"
    if field is None:  # not reached through the schema: say what pydantic says
        return key, f"{error['msg'].replace('Input should be', 'must be')} (got {short_text(got)})"
    what = allowed(field)
    if kind == "missing":
        return key, f"required key is missing; must be {what}"
    if kind.startswith("string_unicode"):
        return key, f"must be valid Unicode text (got {short_text(got)})"
    if index is not None:
        return key, f"must be {what} (item {index + 1} is {short_text(got)})"
    return key, f"must be {what} (got {short_text(got)})"


def short_text(value: Any) -> str:
    """``value`` as TOML, cut to 60 characters (for quoting a bad value in a refusal)."""
    text = toml_value(value)
    return text if len(text) <= 60 else text[:57] + "..."
