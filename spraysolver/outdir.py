"""Output directories: claiming one, replacing a run in it and putting it back, telling a
completed run, and checking the free space, for ``spraysolver run`` and campaigns alike.

A directory is *claimed* (``claim``) when its path is usable (``check_out_path``: UTF-8,
short enough), it can be created and written (``check_writable``) and the outputs fit
(``check_disk``); the caller then locks it (``dirlock.DirectoryLock``). ``--overwrite``
moves the previous run into ``.replaced-run`` (``set_aside``) and puts it back if the new
run leaves nothing to continue from (``restore_if_nothing_written``; after a signal while
starting ``restore_unless_continuable``; and
``recover_replaced_run`` after a kill). A run is *completed* (``completed``) when
``run.json`` says so and ``fields.nc`` holds exactly the case asked for up to its end time
(``verify_completed`` then checks its files as a resume would). Every refusal is a
``case.errors.BadInput``: one line, exit status 2, nothing written.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

from spraysolver import checkpoint
from spraysolver.analysis.outputs import set_paths
from spraysolver.case.errors import BadInput
from spraysolver.case.rules import output_bytes, outputs_of
from spraysolver.case.schema import Case
from spraysolver.checkpoint import CHECKPOINT_FILE
from spraysolver.output import FIELDS_FILE, RUN_FILE, SPACE_MARGIN, output_records, run_files

MAX_PATH = 4096 - 64
"""Longest output directory path: PATH_MAX (4096 on Linux) less room for the file names."""

REPLACED_RUN = ".replaced-run"
"""Where ``--overwrite`` keeps the run it replaces until the new run has an output."""


# -- claiming


def check_out_path(path: Path, option: str) -> None:
    """Refuse an output path that is not UTF-8, or too long for the file system, in one line
    (its files' names must also fit; every name is encoded as UTF-8 in ``run.json`` and
    the netCDF attributes)."""
    text = str(path)
    try:
        raw = text.encode("utf-8")
    except UnicodeEncodeError:
        raise BadInput(
            option, "", f"not UTF-8 text (got {ascii(text)}); use a UTF-8 path"
        ) from None
    longest = max((len(part.encode()) for part in Path(text).parts), default=0)
    limit = 255  # NAME_MAX of every Linux file system
    total = len(os.path.abspath(raw))
    if longest > limit or total > MAX_PATH:
        raise BadInput(
            option,
            "",
            f"path too long (a name of {longest} bytes, {total} in all; at most "
            f"{limit} per name and {MAX_PATH} in all)",
        )


def check_writable(out_dir: Path) -> None:
    """Refuse an output directory that cannot be created or written: create it if needed
    and write and remove a probe file (a directory this created is removed on refusal)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise BadInput(out_dir, "", "exists and is not a directory")
    if os.path.lexists(out_dir) and not out_dir.exists():  # a link to nothing, or a loop
        try:
            os.stat(out_dir)
            reason = "it leads to no directory"
        except OSError as err:
            reason = err.strerror or str(err)
        raise BadInput(
            out_dir,
            "",
            f"is a symbolic link that leads to no directory ({reason}); remove it "
            "or give another --out",
        )
    created = not out_dir.exists()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        probe = out_dir / ".spraysolver-write-test"
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as err:
        if created and out_dir.is_dir() and not any(out_dir.iterdir()):
            out_dir.rmdir()
        reason = err.strerror or str(err)
        raise BadInput(out_dir, "", f"cannot write the output here ({reason})") from None


def claim(out_dir: Path, case: Case) -> None:
    """Make ``out_dir`` ready for a run of ``case``: created and writable
    (``check_writable``), with room for its outputs (``check_disk``); a directory this
    created is removed again when the disk check refuses it (nothing written)."""
    created = not out_dir.exists()
    check_writable(out_dir)
    try:
        advice = "use a larger interval, a coarser mesh or another --out"
        what = f"{outputs_of(case)} outputs"
        check_disk(out_dir, [output_bytes(case)], 1, what, "output.interval", advice)
    except BadInput:
        if created and not any(out_dir.iterdir()):
            out_dir.rmdir()
        raise


def previous_run(out_dir: Path, overwrite: bool) -> list[str]:
    """The output files of a run already in ``out_dir``; refused unless ``overwrite``."""
    existing = run_files(out_dir)
    if existing and not overwrite:
        raise BadInput(
            out_dir,
            "",
            f"already holds a run ({', '.join(existing)}); use --overwrite to replace it",
        )
    return existing


# -- free space


def check_disk(
    out_dir: Path, run_bytes: list[int], running: int, what: str, key: str, advice: str
) -> None:
    """Refuse runs whose outputs would not fit in the free space where ``out_dir`` is.

    Each run needs its outputs (``run_bytes``, from ``case.rules.output_bytes``) times the
    margin ``output.SPACE_MARGIN`` for the file format; each of the ``running`` runs at a
    time needs besides the copy its next output is written to (``output.FieldWriter``
    writes each output to a copy of the file it goes into, renamed over it when complete),
    counted, generously, as the largest run's. One run alone thus needs its outputs twice.
    ``what`` names what needs the space, ``key`` the case key to name, ``advice`` what to
    change.
    """
    if not run_bytes:
        return
    need = SPACE_MARGIN * (sum(run_bytes) + max(run_bytes) * running)
    stat = os.statvfs(out_dir)
    free = stat.f_bavail * stat.f_frsize
    if need > free:
        raise BadInput(
            out_dir,
            key,
            f"{what} need about {need / 2**30:.3g} GiB (8 bytes per value, x{SPACE_MARGIN} "
            "for the file format, and the copy each running run writes its next output to), "
            f"{free / 2**30:.3g} GiB are free here; {advice}",
        )


# -- a completed run


def completed(out_dir: Path, case: Case) -> bool:
    """Whether ``out_dir`` holds a completed run of exactly ``case``: ``run.json`` says
    ``completed``, and the last of its field files (``fields.nc``, or the last file that
    continues it) opens, carries the same resolved case (its ``case_toml`` attribute) and
    ends at the case's end time."""
    import netCDF4

    try:
        record = json.loads((out_dir / RUN_FILE).read_text(encoding="utf-8"))
        if record.get("status") != "completed":
            return False
        with netCDF4.Dataset(set_paths(out_dir / FIELDS_FILE)[-1], "r") as ds:  # the last
            written = ds.getncattr("case_toml")
            last = float(ds["time"][-1])
    except (OSError, ValueError, KeyError, AttributeError, IndexError, RuntimeError):
        return False
    return written == case.to_toml() and last == case.time.end


def verify_completed(out_dir: Path, case: Case, trust: bool = False) -> None:
    """Check a completed run's checkpoint and outputs as a resume would (checksums,
    signature, owner, records), and every output against the digests ``run.json`` recorded
    at the end (the only check of a run without checkpoints), so that "nothing to do" is
    never said of damaged or foreign files; refused (``BadInput``) if they fail. ``trust``
    accepts a checkpoint signed with another key (``checkpoint.load``)."""
    case_toml = case.to_toml()
    try:
        checks = []
        if (out_dir / CHECKPOINT_FILE).exists():
            checks.append(checkpoint.load(out_dir, case_toml, trust)[1])
        try:  # every output, also of a run without checkpoints (checkpoint_every = 0)
            checks.append(recorded_outputs(out_dir))
        except checkpoint.CheckpointError:
            if not checks:
                raise
        for done in checks:
            checkpoint.verify_outputs(out_dir, case_toml, case.seed, done)
    except checkpoint.CheckpointError as err:
        raise BadInput(out_dir, "", str(err).removeprefix(f"{out_dir}/")) from None


def recorded_outputs(out_dir: Path) -> checkpoint.Progress:
    """The outputs a completed run's ``run.json`` says it wrote, with their digests
    (``run.handlers.RunRecord``); ``CheckpointError`` if it records none (a release before
    the record, or an edited file)."""
    path = out_dir / RUN_FILE
    try:
        recorded = json.loads(path.read_text(encoding="utf-8"))["outputs"]
        return checkpoint.Progress(**recorded)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise checkpoint.CheckpointError(
            f"{path}: records no digests of the outputs ({type(err).__name__}: {err}), and the"
            " run wrote no checkpoint: it cannot be verified"
        ) from None


# -- replacing a run and putting it back


def set_aside(out_dir: Path, names: list[str]) -> Path | None:
    """``--overwrite``: move the previous run's files into a hidden directory (renames are
    atomic), so that the new run starts clean and the old one can come back if the new one
    leaves nothing it can continue from."""
    if not names:
        return None
    backup = out_dir / REPLACED_RUN
    if backup.exists():  # the older run an earlier, continuable --overwrite replaced
        shutil.rmtree(backup)
        print(
            f"spraysolver: removed {backup} (the run replaced by an earlier --overwrite)",
            file=sys.stderr,
        )
    backup.mkdir()
    for name in names:
        os.replace(out_dir / name, backup / name)
    return backup


def recover_replaced_run(out_dir: Path, overwrite: bool) -> None:
    """An ``--overwrite`` that was killed (SIGKILL, power cut) before its first checkpoint
    left the previous run in ``.replaced-run`` and nothing to continue: put the previous run
    back, and say so, before anything else happens in the directory."""
    backup = out_dir / REPLACED_RUN
    if not backup.is_dir():
        return
    try:
        status = json.loads((out_dir / RUN_FILE).read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError, AttributeError):
        status = None
    continuable = (out_dir / CHECKPOINT_FILE).is_file() or status in ("completed", "failed")
    if continuable and output_records(out_dir / FIELDS_FILE) > 0:
        if not overwrite:
            print(
                f"spraysolver: note: {backup} holds the run an --overwrite replaced; it is "
                "removed when this run completes",
                file=sys.stderr,
            )
        return
    _put_back(out_dir, backup)
    print(
        f"spraysolver: note: put back the previous run from {backup}: the --overwrite that "
        "replaced it was stopped before its first checkpoint",
        file=sys.stderr,
    )


def restore_if_nothing_written(out_dir: Path, backup: Path | None) -> None:
    """Put the previous run back when the new one failed before its first complete
    output (its partial files are removed)."""
    if backup is None or not backup.exists() or output_records(out_dir / FIELDS_FILE) > 0:
        return
    _put_back(out_dir, backup)


def restore_unless_continuable(out_dir: Path, backup: Path | None) -> None:
    """Put the previous run back when the new one was stopped before its first checkpoint
    (a signal while starting): it leaves nothing to continue, whatever it wrote."""
    if backup is None or not backup.exists() or (out_dir / CHECKPOINT_FILE).is_file():
        return
    _put_back(out_dir, backup)


def discard_replaced_run(out_dir: Path) -> None:
    """Remove the run an ``--overwrite`` set aside, once the replacing run completed."""
    backup = out_dir / REPLACED_RUN
    if backup.exists():
        shutil.rmtree(backup)


def _put_back(out_dir: Path, backup: Path) -> None:
    """Replace the output files of ``out_dir`` by the run set aside in ``backup``."""
    for name in run_files(out_dir):
        (out_dir / name).unlink(missing_ok=True)
    for path in backup.iterdir():
        os.replace(path, out_dir / path.name)
    backup.rmdir()
