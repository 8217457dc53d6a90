"""The example cases that ship with the package, and ``spraysolver example NAME DIR``.

The cases of the source tree's ``cases/`` are installed as the data-only package
``spraysolver.cases`` (see ``setup.py``), so that an installed spraysolver has something to
start from; ``copy_example`` copies one case directory (its ``case.toml``) to a new
directory, as OpenFOAM's ``foamCloneCase`` does.
"""

from __future__ import annotations

import shutil
import tomllib
from pathlib import Path

from spraysolver.case.errors import BadInput
from spraysolver.case.schema import CASE_FILE


def examples_dir() -> Path:
    """The directory of the installed example cases (``cases/`` in an editable install)."""
    import spraysolver.cases

    return Path(spraysolver.cases.__file__).parent


def example_names() -> list[str]:
    """The names of the example cases, sorted."""
    return sorted(p.parent.name for p in examples_dir().glob(f"*/{CASE_FILE}"))


def example_list() -> str:
    """One line per example case: its name and the ``description`` of its case file."""
    lines = []
    for name in example_names():
        case = tomllib.loads((examples_dir() / name / CASE_FILE).read_text(encoding="utf-8"))
        lines.append(f"{name:22s} {case.get('description', '')}")
    return "\n".join(lines)


def copy_example(name: str, dest: Path) -> Path:
    """Copy the example case ``name`` into the new directory ``dest`` and return the path of
    its case file; ``BadInput`` for an unknown name or a ``dest`` that exists."""
    names = example_names()
    if name not in names:
        raise BadInput("NAME", "", f"must be one of {', '.join(names)} (got {name!r})")
    dest = Path(dest)
    if dest.exists():
        raise BadInput(dest, "", "exists; name a new directory to copy the case into")
    try:
        dest.mkdir(parents=True)
    except OSError as err:
        raise BadInput(dest, "", f"cannot be created ({err.strerror or err})") from None
    target = dest / CASE_FILE
    shutil.copyfile(examples_dir() / name / CASE_FILE, target)
    return target
