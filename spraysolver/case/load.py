"""Reading a case: ``CASE_DIR/case.toml`` read with ``tomllib``, ``--set`` overrides applied,
and the table validated into a ``schema.Case`` (the schema's types and ranges, then the
rules over several keys of ``case.rules``). Nothing in this module writes a file.
"""

from __future__ import annotations

import copy
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from spraysolver.case.errors import ConfigError, describe, one_line, toml_value
from spraysolver.case.rules import MAX_NESTING, check_consistency
from spraysolver.case.schema import CASE_FILE, Case

_DOTTED_KEY = re.compile(r"[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*")


def parse_override(text: str) -> tuple[str, Any]:
    """``'mesh.nx=256'`` -> ``('mesh.nx', 256)``; the value is parsed as TOML, else a string."""
    key, sep, raw = text.partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ConfigError(
            "--set",
            key if _DOTTED_KEY.fullmatch(key) else toml_value(key) if key else "",
            f"--set expects KEY=VALUE, without spaces around =, e.g. --set mesh.nx=256 "
            f"(got {toml_value(text)})",
        )
    if not _DOTTED_KEY.fullmatch(key):
        raise ConfigError(
            "--set",
            toml_value(key),
            "--set expects a dotted key of names (letters, digits, _ and -), e.g. mesh.nx",
        )
    try:
        text.encode("utf-8")
    except UnicodeEncodeError:
        raise ConfigError(
            "--set", key, f"not UTF-8 text (got {one_line(ascii(text))}); give UTF-8 values"
        ) from None
    try:
        parsed = tomllib.loads(f"v = {raw}")
    except tomllib.TOMLDecodeError:
        parsed = {}
    except (RecursionError, ValueError) as err:
        raise ConfigError("--set", key, _too_big(err)) from None
    _check_nesting(parsed, "--set")
    value = parsed["v"] if list(parsed) == ["v"] else raw
    return key, value


def apply_overrides(
    raw: dict, overrides: list[tuple[str, Any]], source: str | os.PathLike = "--set"
) -> dict:
    """Set each dotted key of ``overrides`` in a copy of the raw case table."""
    data = copy.deepcopy(raw)
    for key, value in overrides:
        node = data
        parts = key.split(".")
        for depth, part in enumerate(parts[:-1]):
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                where = ".".join(parts[: depth + 1])
                raise ConfigError(source, key, f"cannot --set it: {where} is a value, not a table")
            node = child
        node[parts[-1]] = value
    return data


def read_toml(path: Path) -> dict:
    """The table of a TOML file; ``ConfigError`` (with the line's dotted key where it can
    be found) if it cannot be read, is not UTF-8 or is not valid TOML."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise ConfigError(path, "", f"cannot be read ({err.strerror or err})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as err:
        line = data.count(b"\n", 0, err.start) + 1
        key = _key_at(data.decode("utf-8", errors="replace").split("\n"), line)
        raise ConfigError(
            path, key, f"not UTF-8 text at line {line} ({err.reason}); save the file as UTF-8"
        ) from None
    try:
        table = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        key, message = _toml_error(text, str(err))
        raise ConfigError(path, key, message) from None
    except (RecursionError, ValueError) as err:  # deep nesting; an integer of > 4300 digits
        raise ConfigError(path, "", _too_big(err)) from None
    _check_nesting(table, path)
    return table


def _too_big(err: BaseException) -> str:
    if isinstance(err, RecursionError):
        return f"tables or arrays nested too deeply; at most {MAX_NESTING} levels are allowed"
    return "a number has more than 4300 digits; no key takes such a value"


def _check_nesting(table: object, source: str | os.PathLike) -> None:
    """Refuse nesting deeper than ``MAX_NESTING`` (iteratively, so it cannot recurse)."""
    stack = [(table, 0)]
    while stack:
        node, depth = stack.pop()
        if depth > MAX_NESTING:
            raise ConfigError(
                source,
                "",
                f"tables or arrays nested {depth} levels deep; at most {MAX_NESTING} are allowed",
            )
        children = node.values() if isinstance(node, dict) else node
        stack.extend((child, depth + 1) for child in children if isinstance(child, dict | list))


def not_a_file(path: Path) -> str:
    """What ``path``, which is not a regular file, is instead: missing, a symbolic link to
    nothing (or a loop), a named pipe, a device, a socket (never read: a pipe or a device
    would block or never end)."""
    if not os.path.lexists(path):
        return "missing"
    try:
        mode = path.stat().st_mode
    except OSError as err:
        return f"a symbolic link that leads to no file ({err.strerror or err})"
    kinds = ((stat.S_ISFIFO, "a named pipe (FIFO)"), (stat.S_ISCHR, "a character device"),
             (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"))  # fmt: skip
    kind = next((name for test, name in kinds if test(mode)), "not a regular file")
    return f"is {kind}, not a regular file"


def load_case(case_dir: str | os.PathLike, overrides: list[str] | None = None) -> Case:
    """Read, override and validate ``CASE_DIR/case.toml``; raise ``ConfigError`` if refused."""
    case_dir = Path(case_dir)
    path = case_dir / CASE_FILE
    if not case_dir.is_dir():
        raise ConfigError(case_dir, "", f"not a directory; CASE_DIR must hold a {CASE_FILE}")
    if path.is_dir():
        raise ConfigError(path, "", f"is a directory, not a file; CASE_DIR must hold a {CASE_FILE}")
    if not path.is_file():
        raise ConfigError(path, "", f"{not_a_file(path)}; CASE_DIR must hold a {CASE_FILE}")
    raw = read_toml(path)
    parsed = []
    try:
        parsed = [parse_override(o) for o in overrides or []]
        raw = apply_overrides(raw, parsed, path)
    except ConfigError as err:
        raise ConfigError(path, err.key, err.message) from None
    return validate_case(raw, path, {k for k, _ in parsed})


def _toml_error(text: str, message: str) -> tuple[str, str]:
    """``(dotted key or '', one-line message)`` for a TOML syntax error, best effort."""
    lines = text.split("\n")  # TOML counts lines by newlines only
    found = re.search(r"\s*\(at line (\d+), column \d+\)$", message)
    if found:
        number = int(found.group(1))
        message = message[: found.start()]
    elif message.endswith("(at end of document)"):
        number = next((i + 1 for i in range(len(lines) - 1, -1, -1) if lines[i].strip()), 0)
        message = message[: -len("(at end of document)")].rstrip()
    else:
        return "", f"not valid TOML: {message}"
    return _key_at(lines, number), f"not valid TOML at line {number}: {message}"


def _key_at(lines: list[str], number: int) -> str:
    """The dotted key written on line ``number`` (1-based) of a TOML text, or ``''``."""
    table, key = [], ""
    for line in lines[:number]:
        header = re.match(r"\s*\[\[?\s*([A-Za-z0-9_.\- ]+?)\s*\]", line)
        if header:
            table = [header.group(1).replace(" ", "")]
            key = table[0]
    current = lines[number - 1] if 0 < number <= len(lines) else ""
    entry = re.match(r"\s*([A-Za-z0-9_\-]+(\s*\.\s*[A-Za-z0-9_\-]+)*)\s*=", current)
    if entry:
        key = ".".join([*table, entry.group(1).replace(" ", "")])
    return key


def validate_model(
    raw: dict,
    source: str | os.PathLike,
    root: type[BaseModel],
    overridden: set[str] = frozenset(),
) -> BaseModel:
    """Validate a raw table (as read from TOML) into a ``root`` model; the first refusal is
    one ``ConfigError`` naming ``source``, the dotted key and what is allowed."""
    try:
        return root.model_validate(raw)
    except ValidationError as err:
        errors = err.errors()
        # a misspelt key also makes the right one "missing": report the spelling first
        unknown = [e for e in errors if e["type"] == "extra_forbidden"]
        key, message = describe((unknown or errors)[0], root)
        raise _error(source, key, message, overridden) from None


def validate_case(raw: dict, source: str | os.PathLike, overridden: set[str] = frozenset()) -> Case:
    """Validate a raw case table (as read from TOML) into a ``Case``."""
    case = validate_model(raw, source, Case, overridden)
    try:
        check_consistency(case)
    except ConfigError as err:
        raise _error(source, err.key, err.message, overridden) from None
    return case


def _error(source, key: str, message: str, overridden: set[str]) -> ConfigError:
    if any(key == o or key.startswith(o + ".") or o.startswith(key + ".") for o in overridden):
        message += " (value given with --set)"
    return ConfigError(source, key, message)
