"""Bit-identity check for refactors: every shipped case and a reduced copy of every campaign.

A refactor that only moves code must leave every output byte-identical. This script runs

* every shipped case ``cases/*/case.toml`` as shipped (``spraysolver run``),
* every shipped case with a spray again with ``output.parcels = true`` (no shipped case
  writes ``parcels.nc`` by default), and
* a reduced copy of every shipped campaign file ``cases/campaigns/**/*.toml``: the same
  rules, metrics, overrides and reference kind, cut to the first two levels, at most two
  seeds, a reference at twice the finest level, and a run of 1e-4 s (``time.end``), so the
  whole set costs minutes rather than hours,

into ``OUT`` and, with ``--compare BEFORE``, compares every ``fields.nc``, ``parcels.nc`` and
``campaign.nc`` byte for byte with the same file under ``BEFORE`` (``cmp`` semantics).

    python benchmarks/house_identity.py /tmp/house-before            # on the baseline
    python benchmarks/house_identity.py /tmp/house-after --compare /tmp/house-before
    python benchmarks/house_identity.py OUT --parts parcels   # one part only

Exit status 0 when every file is identical (or when only running), 1 otherwise.
"""

from __future__ import annotations

import argparse
import filecmp
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

ROOT = Path(__file__).resolve().parents[1]
CASES = ROOT / "cases"
COMPARED = ("fields.nc", "parcels.nc", "campaign.nc")
END = 1.0e-4
INTERVAL = 5.0e-5


def reduced_campaign(path: Path) -> dict[str, Any]:
    """The campaign of ``path`` cut to two levels, two seeds and 1e-4 s, case path absolute."""
    spec = tomllib.loads(path.read_text())
    spec["case"] = str((path.parent / spec["case"]).resolve())
    levels = spec["levels"][:2]
    spec["levels"] = levels
    spec["seeds"] = min(spec.get("seeds", 1), 2)
    overrides = dict(spec.get("set", {}))
    overrides.update({"time.end": END, "output.interval": INTERVAL})
    spec["set"] = overrides
    for rule in spec.get("rule", []):
        if "levels" in rule:
            rule["levels"] = [n for n in rule["levels"] if n in levels] or levels[:1]
    if "reference" in spec:
        spec["reference"]["nx"] = 2 * max(levels)
        spec["reference"]["seeds"] = 1
    return spec


def run(command: list[str]) -> None:
    print("+", " ".join(command), flush=True)
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)


PARTS = ("cases", "parcels", "campaigns")


def run_all(out: Path, parts: tuple[str, ...] = PARTS) -> None:
    for case in sorted(CASES.glob("*/case.toml")):
        name, where = case.parent.name, str(case.parent)
        if "cases" in parts:
            run(
                [
                    "spraysolver",
                    "run",
                    where,
                    "--out",
                    str(out / "cases" / name),
                    "--quiet",
                    "--overwrite",
                ]
            )
        if "parcels" in parts and "spray" in tomllib.loads(case.read_text()):
            run(
                [
                    "spraysolver",
                    "run",
                    where,
                    "--out",
                    str(out / "parcels" / name),
                    "--quiet",
                    "--overwrite",
                    "--set",
                    "output.parcels=true",
                ]
            )
    if "campaigns" not in parts:
        return
    for path in sorted((CASES / "campaigns").glob("*/*.toml")):
        name = f"{path.parent.name}--{path.stem}"
        copy = out / "campaign-files" / f"{name}.toml"
        copy.parent.mkdir(parents=True, exist_ok=True)
        copy.write_text(tomli_w.dumps(reduced_campaign(path)))
        run(
            [
                "spraysolver",
                "campaign",
                "run",
                str(copy),
                "--out",
                str(out / "campaigns" / name),
                "--workers",
                "2",
            ]
        )


def compare(after: Path, before: Path) -> int:
    failures = 0
    checked = 0
    for old in sorted(before.rglob("*.nc")):
        if old.name not in COMPARED:
            continue
        new = after / old.relative_to(before)
        checked += 1
        if not new.exists():
            print(f"MISSING {new}")
            failures += 1
        elif not filecmp.cmp(old, new, shallow=False):
            print(f"DIFFERS {new}")
            failures += 1
    print(f"{checked} files compared, {failures} differ or are missing")
    return 1 if failures or not checked else 0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path)
    parser.add_argument("--compare", type=Path, metavar="BEFORE")
    parser.add_argument("--no-run", action="store_true", help="only compare")
    parser.add_argument(
        "--parts", default=",".join(PARTS), help=f"what to run, comma-separated: {PARTS}"
    )
    args = parser.parse_args()
    if not args.no_run:
        run_all(args.out, tuple(args.parts.split(",")))
    return compare(args.out, args.compare) if args.compare else 0


if __name__ == "__main__":
    sys.exit(main())
