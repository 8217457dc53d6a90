"""Checkpoints: everything a run needs to continue bit for bit, written atomically.

A checkpoint (``checkpoint.pkl`` in the output directory) holds the gas state (``U``), the
coupling's last source rates and lifetime (the next step's midpoint estimate and step limit
read them), the whole spray (parcels in their order, injectors with their random streams
and samplers, tallies), the time, the step count and time-step statistics, and how far the
output files got (records of ``fields.nc`` and of ``parcels.nc``, and the next output
index). Continuing from it repeats exactly the operations the uninterrupted run would have
done, so the outputs are identical; outputs written after the checkpoint by the run that
stopped are written again, identically, at the same positions.

The file is a pickle written to a temporary name, flushed to disk and renamed over the old
checkpoint (``os.replace`` is atomic on POSIX), so a kill at any moment leaves either the
old or the new checkpoint, whole. It is only ever read back by the same code that wrote it:
``FORMAT`` and the resolved case text are checked before anything is restored.
"""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spraysolver.output import CHECKPOINT_FILE

FORMAT = 1
"""Version of the checkpoint layout; a different version is refused."""


@dataclass
class Progress:
    """How far the output files of a run got (what a resumed run continues from)."""

    next_output: int = 1
    """Index ``k`` of the next output time ``k * interval``."""
    field_records: int = 0
    parcel_records: int = 0
    parcel_rows: int = 0
    """Parcels written to ``parcels.nc`` so far (its ragged ``parcel`` dimension)."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be used for this run (the message says why)."""


def save(out_dir: Path, case_toml: str, state: dict[str, Any], progress: Progress) -> Path:
    """Write ``state`` and ``progress`` atomically to ``out_dir/checkpoint.pkl``."""
    path = Path(out_dir) / CHECKPOINT_FILE
    tmp = path.with_suffix(".pkl.tmp")
    payload = {"format": FORMAT, "case_toml": case_toml, "state": state, "progress": progress}
    try:
        with open(tmp, "wb") as handle:
            pickle.dump(payload, handle, protocol=pickle.HIGHEST_PROTOCOL)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError:
        tmp.unlink(missing_ok=True)  # the previous checkpoint stays as it was
        raise
    return path


def load(out_dir: Path, case_toml: str) -> tuple[dict[str, Any], Progress]:
    """The state and progress of ``out_dir/checkpoint.pkl``, checked against the case."""
    path = Path(out_dir) / CHECKPOINT_FILE
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint to resume from")
    try:
        with open(path, "rb") as handle:
            payload = pickle.load(handle)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as err:
        raise CheckpointError(f"{path}: unreadable checkpoint ({err})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: written by another version (format {FORMAT} expected)")
    if payload["case_toml"] != case_toml:
        raise CheckpointError(
            f"{path}: written for a different case; resume with the same case.toml and --set"
        )
    return payload["state"], payload["progress"]
