"""Generate ``docs/case-reference.md`` from the case schema in ``spraysolver.case.schema``.

    python -m spraysolver.case.docs                                # print the reference
    python -m spraysolver.case.docs --path docs/case-reference.md  # (re)write a file
    python -m spraysolver.case.docs --check                        # exit 1 if stale

``--check`` compares with ``--path`` or, by default, the reference that ships with the
package (``spraysolver.docs``, the source tree's ``docs/`` in an editable install).

Every table, key, accepted value, default and description comes from the pydantic models
(``allowed`` gives the same "what is allowed" words the error messages use), so the
reference cannot drift from what ``spraysolver validate`` accepts; a test compares the
committed file with ``generate()``.
"""

from __future__ import annotations

import argparse
import inspect
import sys
from pathlib import Path

from pydantic import BaseModel
from pydantic.fields import FieldInfo

from spraysolver.case.errors import allowed, models_of, tag_of, toml_value
from spraysolver.case.rules import RULES
from spraysolver.case.schema import CASE_FILE, Case, Side


def shipped_doc(name: str) -> Path:
    """The path of the document ``name`` that ships with the package (``spraysolver.docs``)."""
    import spraysolver.docs

    return Path(spraysolver.docs.__file__).resolve().parent / name


DOC_NAME = "case-reference.md"

INTRO = f"""\
# Case file reference

<!-- Generated from the case schema by `python -m spraysolver.case.docs --path FILE`; do not
edit. -->

A case is a directory holding `{CASE_FILE}`, a [TOML](https://toml.io) file. Run it with
`spraysolver run CASE_DIR` or check it with `spraysolver validate CASE_DIR`. Units are SI
throughout. Every key is checked before anything is written: unknown keys, wrong types
(`nx = 8.0` is not an integer; `end = 1` is a number), out-of-range and non-finite values
(`nan`, `inf`) are refused with exit status 2 and one line on stderr naming the file, the
dotted key and what is allowed, for example

    spraysolver: error: sod/case.toml: mesh.nx: must be an integer >= 2 and <= 2^63 - 1 (got 0)

Any key can be overridden from the command line by its dotted path, the value parsed as
TOML (a bare word that is not TOML is taken as a string):

    spraysolver run cases/sod-shock-tube --set mesh.nx=800 --set gas.flux=rusanov \\
        --set 'mesh.x=[0.0, 2.0]'

"Default" is the value used when the key is left out; "unset" means the key is optional
and its description says what happens without it. The resolved case (every default
filled in) is stored in the `case_toml` attribute of `fields.nc`.
"""


def _paths(model: type[BaseModel], path: str, found: dict) -> None:
    """Record, depth first in field order, every place each model appears."""
    for name, field in model.model_fields.items():
        subs = models_of(field.annotation)
        for sub in subs:
            where = f"{path}.{name}" if path else name
            found.setdefault(sub, []).append((where, tag_of(sub) if len(subs) > 1 else None))
            _paths(sub, where, found)


def _heading(model: type[BaseModel], places: list[tuple[str, str | None]]) -> str:
    if model is Case:
        return "## Top level"
    names = [
        f"`[{where}]`" + (f" with `type = {toml_value(tag)}`" if tag else "")
        for where, tag in dict.fromkeys(places)
    ]
    return "## " + ", ".join(names)


def model_doc(model: type[BaseModel]) -> str:
    """The class docstring in Markdown, without the ``[table] ...:`` lead the heading repeats."""
    text = inspect.cleandoc(model.__doc__ or "").replace("``", "`")
    lead, sep, rest = text.partition("`: ")
    if text.startswith("`[") and sep and "\n" not in lead:
        text = rest[:1].upper() + rest[1:]
    return text


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _default(field: FieldInfo) -> str:
    if field.is_required():
        return "required"
    value = field.default
    if value is None:
        return "unset"
    if isinstance(value, Side):
        return f"`{toml_value(value.type)}`"
    if isinstance(value, BaseModel) and not value.model_fields_set:
        return "all defaults"
    return f"`{toml_value(value)}`"


def key_table(model: type[BaseModel]) -> list[str]:
    """The Markdown rows of ``model``'s keys: allowed values, default and description."""
    rows = ["| key | allowed | default | description |", "|---|---|---|---|"]
    fields = sorted(model.model_fields.items(), key=lambda item: item[0] != "type")
    for name, field in fields:
        cells = (f"`{name}`", allowed(field), _default(field), field.description or "")
        rows.append("| " + " | ".join(_cell(c) for c in cells) + " |")
    return rows


def generate() -> str:
    """The whole text of ``docs/case-reference.md``."""
    found: dict = {Case: [("", None)]}
    _paths(Case, "", found)
    parts = [INTRO.rstrip()]
    for model, places in found.items():
        heading = _heading(model, places)
        parts.append("\n".join([heading, "", model_doc(model), "", *key_table(model)]))
    rules = "\n".join(f"- {rule}" for rule in RULES)
    parts.append(f"## Rules that involve several keys\n\n{rules}")
    return "\n\n".join(parts) + "\n"


def reference_main(prog: str, doc_name: str, text: str, argv: list[str] | None) -> int:
    """The command line of a generated reference: print ``text``, write it to ``--path``, or
    with ``--check`` exit 1 if the file (default: the shipped ``doc_name``) differs."""
    parser = argparse.ArgumentParser(prog=prog, description=f"Print or write {doc_name}.")
    parser.add_argument("--path", type=Path, help="write the reference to this file")
    parser.add_argument(
        "--check",
        action="store_true",
        help=f"exit 1 if --path (default: the shipped {doc_name}) differs from the schema",
    )
    args = parser.parse_args(argv)
    if args.check:
        path = args.path or shipped_doc(doc_name)
        current = path.read_text(encoding="utf-8") if path.is_file() else None
        if current != text:
            print(f"{path} is stale; run {prog} --path {path}", file=sys.stderr)
            return 1
        return 0
    if args.path is None:
        sys.stdout.write(text)
        return 0
    try:
        args.path.write_text(text, encoding="utf-8")
    except OSError as err:
        print(f"{prog}: error: {args.path}: {err.strerror or err}", file=sys.stderr)
        return 2
    return 0


def main(argv: list[str] | None = None) -> int:
    """Print, write or check the case reference (``reference_main``)."""
    return reference_main("python -m spraysolver.case.docs", DOC_NAME, generate(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
