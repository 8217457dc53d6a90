"""Checkpoints: everything a run needs to continue bit for bit, written atomically.

A checkpoint (``checkpoint.npz`` in the output directory) holds the gas state (``U``) and
its boundary-flux integrals (``x_faces``, ``y_faces``: the budgets of ``fields.nc``), the
coupling's last source rates and lifetime (the next step's midpoint estimate and step limit
read them), the mutable state of the spray (parcels in their order with their cell and
status, the tallies and the liquid's budget terms, and per injector the parcels released,
the points drawn and the state of its random stream and Sobol' engine), the time, the
step count and time-step statistics, and how far the output files got (records of
``fields.nc`` and of ``parcels.nc``, the next output index, and a SHA-256 digest chained
over the output records written).
A resumed run rebuilds the spray from the case (same seed, so the same random permutations
and scrambling) and then sets this state, so it repeats exactly the operations the
uninterrupted run would have done and the outputs are identical; outputs written after the
checkpoint by the run that stopped are written again, identically, at the same positions.

Format: a NumPy ``.npz`` archive of plain arrays (numbers and text), read with
``allow_pickle=False``, so loading a checkpoint cannot run code, whoever wrote it. Before
anything is used the archive is verified: the zip CRC of every member, a SHA-256 over every
array (names, dtypes, shapes and bytes) stored in the archive (accidents), the signature of
that SHA-256 with the user's key (``spraysolver.signing``: edits, since the key is not in
the output directory; ``trust`` accepts a checkpoint signed with another key), the format
version, the resolved case text and the progress record, and the shapes against the run;
then the restored values are checked for sense whatever the signature
(``spraysolver.restore_checks``). A checkpoint that fails any check is refused
(``CheckpointError``; the command line exits 2 with one line). The digests of the output
records let ``--resume`` check that ``fields.nc`` and ``parcels.nc`` still hold, bit for
bit, what the run wrote before the checkpoint.

The archive is written to a temporary name, flushed to disk and renamed over the old
checkpoint (``os.replace`` is atomic on POSIX), so a kill at any moment leaves either the
old or the new checkpoint, whole.
"""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spraysolver import signing
from spraysolver.output import CHECKPOINT_FILE

FORMAT = 4
"""Version of the checkpoint layout; a different version is refused (1 was a pickle, 2 was
not signed, 3 had no budget integrals: boundary fluxes, injected and outflow energy)."""

DIGEST_KEY = "sha256"
SIGNER_KEY = "signed_by"
"""The name of the key that signed the checkpoint (``signing.key_id``)."""
SIGNATURE_KEY = "signature"
"""HMAC-SHA256 of the SHA-256 with that key (``signing.sign``)."""


@dataclass
class Progress:
    """How far the output files of a run got (what a resumed run continues from)."""

    next_output: int = 1
    """Index ``k`` of the next output time ``k * interval``."""
    field_records: int = 0
    parcel_records: int = 0
    parcel_rows: int = 0
    """Parcels written to ``parcels.nc`` so far (its ragged ``parcel`` dimension)."""
    field_digest: str = ""
    """SHA-256 chained over the ``fields.nc`` records written so far (``chain``)."""
    parcel_digest: str = ""
    """The same over the ``parcels.nc`` snapshots."""
    field_variables: list[str] = field(default_factory=list)
    """The variables of ``fields.nc`` the digests cover (what the run writes per record)."""
    parcel_variables: list[str] = field(default_factory=list)


class CheckpointError(ValueError):
    """A checkpoint that cannot be used for this run (the message says why)."""


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}\0{a.dtype.str}\0{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save(out_dir: Path, case_toml: str, state: dict[str, np.ndarray], progress: Progress) -> Path:
    """Write ``state`` (name -> array) and ``progress`` atomically to the checkpoint."""
    path = Path(out_dir) / CHECKPOINT_FILE
    tmp = path.with_name(path.name + ".tmp")
    meta = {"format": FORMAT, "case_toml": case_toml, "progress": progress.__dict__}
    arrays = {
        "meta": np.array(json.dumps(meta)),
        **{f"state/{k}": np.asarray(v) for k, v in state.items()},
    }
    arrays[DIGEST_KEY] = np.array(_digest(arrays))
    signer, signature = signing.sign(str(arrays[DIGEST_KEY]))
    arrays[SIGNER_KEY], arrays[SIGNATURE_KEY] = np.array(signer), np.array(signature)
    try:
        with open(tmp, "wb") as handle:
            np.savez(handle, allow_pickle=False, **arrays)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except OSError as err:
        tmp.unlink(missing_ok=True)  # the previous checkpoint stays as it was
        raise OSError(f"cannot write {path} ({err.strerror or err})") from None
    return path


def load(
    out_dir: Path, case_toml: str, trust: bool = False
) -> tuple[dict[str, np.ndarray], Progress]:
    """The state (name -> array) and progress of the checkpoint, verified (module
    docstring); ``CheckpointError`` says what failed. With ``trust`` a checkpoint signed
    with another user's key (or on another machine) is accepted; every other check stays."""
    path = Path(out_dir) / CHECKPOINT_FILE
    if not path.is_file():
        raise CheckpointError(f"{path}: no checkpoint to resume from")
    try:
        with np.load(path, allow_pickle=False) as archive:
            arrays = {name: archive[name] for name in archive.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as err:
        raise CheckpointError(f"{path}: damaged checkpoint, cannot be read ({err})") from None
    signer, signature = arrays.pop(SIGNER_KEY, None), arrays.pop(SIGNATURE_KEY, None)
    stored = arrays.pop(DIGEST_KEY, None)
    digest = _digest(arrays)
    if stored is None or stored.dtype.kind != "U" or str(stored) != digest:
        raise CheckpointError(f"{path}: damaged checkpoint (its SHA-256 checksum does not match)")
    meta = _meta(path, arrays.pop("meta", None))
    if meta["case_toml"] != case_toml:
        raise CheckpointError(
            f"{path}: written for a different case; resume with the same case.toml and --set"
        )
    _check_signature(path, digest, signer, signature, trust)
    state = {k.removeprefix("state/"): v for k, v in arrays.items()}
    return state, meta["progress"]


def _meta(path: Path, stored: np.ndarray | None) -> dict[str, Any]:
    """The ``meta`` record of a checkpoint: its format, case text and ``Progress``, each of
    the type it must have."""
    try:
        meta = json.loads(str(stored)) if stored is not None and stored.dtype.kind == "U" else {}
        version = meta["format"] if isinstance(meta, dict) else None
    except (KeyError, ValueError, TypeError):
        version = None
    if version is None:
        raise CheckpointError(f"{path}: not a spraysolver checkpoint")
    if version != FORMAT:
        raise CheckpointError(f"{path}: written by another version (format {FORMAT} expected)")
    if not isinstance(meta.get("case_toml"), str):
        raise CheckpointError(f"{path}: meta: case_toml must be the case text, got none")
    progress = meta.get("progress")
    allowed = Progress.__dataclass_fields__
    if not isinstance(progress, dict) or set(progress) != set(allowed):
        got = sorted(progress) if isinstance(progress, dict) else type(progress).__name__
        raise CheckpointError(
            f"{path}: meta: progress must hold exactly {', '.join(allowed)} (got {got})"
        )
    for name, value in progress.items():
        want = list if name.endswith("variables") else str if name.endswith("digest") else int
        if not isinstance(value, want) or (want is int and isinstance(value, bool)):
            raise CheckpointError(
                f"{path}: meta: progress.{name} must be {want.__name__}, got {value!r:.40}"
            )
    meta["progress"] = Progress(**progress)
    return meta


def _check_signature(
    path: Path, digest: str, signer: np.ndarray | None, signature: np.ndarray | None, trust: bool
) -> None:
    """Refuse a checkpoint not signed with this user's key (``signing``), unless ``trust``
    and it was signed with another key."""
    if signer is None or signature is None or {signer.dtype.kind, signature.dtype.kind} != {"U"}:
        raise CheckpointError(f"{path}: not signed (written by another version)")
    try:
        why = signing.check(digest, str(signer), str(signature))
    except signing.SigningKeyError as err:
        raise CheckpointError(f"{path}: {err}") from None
    if why == "edited":
        raise CheckpointError(
            f"{path}: edited after it was written (its signature with this user's key "
            f"{signing.key_path()} does not match); it cannot be resumed"
        )
    if why == "elsewhere" and not trust:
        raise CheckpointError(
            f"{path}: signed with another key (another user or machine, key {str(signer):.16}, "
            f"not the key in {signing.key_path()}); resume with --trust-checkpoint if you "
            "trust where it comes from"
        )


def check_shape(state: dict[str, np.ndarray], name: str, shape: tuple[int, ...]) -> np.ndarray:
    """``state[name]``, refused unless it has ``shape`` (a checkpoint of this case whose
    arrays do not fit the run is damaged or forged)."""
    value = state.get(name)
    if value is None or value.shape != tuple(shape) or value.dtype.kind not in "fiub":
        got = "missing" if value is None else f"{value.dtype} {value.shape}"
        raise CheckpointError(f"{CHECKPOINT_FILE}: {name} must be {shape}, got {got}")
    return value


# ---------------------------------------------------------------------- the spray's state
def spray_state(spray: Any) -> dict[str, np.ndarray]:
    """The mutable state of a ``Spray``, as arrays (see the module docstring)."""
    p = spray.parcels
    out: dict[str, Any] = {"parcels/n": p.n, "parcels/capacity": p.capacity,
                           "parcels/cell": p.cell, "parcels/status": p.status,
                           "parcels/outflow": p.outflow.values, "parcels/removed": p.removed.values,
                           "injected": spray.injected.values,
                           "injected_energy": spray.injected_energy,
                           "outflow_energy": spray.outflow_energy,
                           "wall_change": spray.wall_change}  # fmt: skip
    for name, buf in p._buf.items():
        out[f"parcels/{name}"] = buf[: p.n]
    for k, injector in enumerate(spray.injectors):
        sampler = injector._sampler
        out[f"injector{k}/released"] = injector.released
        out[f"injector{k}/drawn"] = sampler.drawn
        out[f"injector{k}/rng"] = json.dumps(sampler.rng.bit_generator.state)
        sobol = getattr(sampler, "_sobol", None)
        if sobol is not None:
            out[f"injector{k}/sobol_quasi"] = sobol._quasi
            out[f"injector{k}/sobol_generated"] = sobol.num_generated
            out[f"injector{k}/sobol_rng"] = json.dumps(sobol.rng.bit_generator.state)
    return {k: np.asarray(v) for k, v in out.items()}


def restore_spray(spray: Any, state: dict[str, np.ndarray]) -> None:
    """Set the state of ``spray_state`` on a ``Spray`` freshly built from the same case."""
    p = spray.parcels
    n = int(check_shape(state, "spray/parcels/n", ()))
    if n < 0:
        raise CheckpointError(f"{CHECKPOINT_FILE}: spray/parcels/n = {n}")
    p.n = 0
    p.reserve(int(check_shape(state, "spray/parcels/capacity", ())))
    for name, buf in p._buf.items():
        buf[:n] = check_shape(state, f"spray/parcels/{name}", (n,))
    p._cell[:n] = check_shape(state, "spray/parcels/cell", (n,))
    p._status[:n] = check_shape(state, "spray/parcels/status", (n,))
    p.n = n
    p.outflow.values[:] = check_shape(state, "spray/parcels/outflow", p.outflow.values.shape)
    p.removed.values[:] = check_shape(state, "spray/parcels/removed", p.removed.values.shape)
    spray.injected.values[:] = check_shape(state, "spray/injected", spray.injected.values.shape)
    spray.injected_energy = float(check_shape(state, "spray/injected_energy", ()))
    spray.outflow_energy = float(check_shape(state, "spray/outflow_energy", ()))
    spray.wall_change[:] = check_shape(state, "spray/wall_change", spray.wall_change.shape)
    for k, injector in enumerate(spray.injectors):
        sampler, key = injector._sampler, f"spray/injector{k}"
        injector.released = int(check_shape(state, f"{key}/released", ()))
        sampler.drawn = int(check_shape(state, f"{key}/drawn", ()))
        try:
            sampler.rng.bit_generator.state = json.loads(str(state[f"{key}/rng"]))
            sobol = getattr(sampler, "_sobol", None)
            if sobol is not None:
                sobol._quasi[:] = check_shape(state, f"{key}/sobol_quasi", sobol._quasi.shape)
                sobol.num_generated = int(state[f"{key}/sobol_generated"])
                sobol.rng.bit_generator.state = json.loads(str(state[f"{key}/sobol_rng"]))
        except (KeyError, ValueError, TypeError) as err:
            raise CheckpointError(f"{CHECKPOINT_FILE}: {key}: bad random state ({err})") from None


# ---------------------------------------------------------------------- the output files
def verify_outputs(out_dir: Path, case_toml: str, seed: int, progress: Progress) -> None:
    """Refuse to continue output files that are not this run's: ``fields.nc`` (and
    ``parcels.nc`` when the checkpoint counts snapshots), with the files that continue them
    (``analysis.outputs``), must hold this case
    (``case_toml`` and ``seed`` attributes) and, record by record, the bytes the run wrote
    before the checkpoint (``Progress.field_digest``). ``CheckpointError`` names the file."""
    import netCDF4

    from spraysolver.analysis.outputs import set_paths
    from spraysolver.output import FIELDS_FILE, PARCELS_FILE

    files = [(FIELDS_FILE, progress.field_records, progress.field_digest, progress.field_variables)]
    if progress.parcel_records:
        files.append(
            (
                PARCELS_FILE,
                progress.parcel_records,
                progress.parcel_digest,
                progress.parcel_variables,
            )
        )
    for name, records, digest, names in files:
        path = Path(out_dir) / name
        got, left = "", records
        try:
            for part in set_paths(path) or [path]:  # fields.nc, fields_000001.nc, ...
                with netCDF4.Dataset(part, "r") as ds:
                    attrs = {key: ds.getncattr(key) for key in ds.ncattrs()}
                    if attrs.get("case_toml") != case_toml or int(attrs.get("seed", -1)) != seed:
                        raise CheckpointError(
                            f"{part}: belongs to another run (its case_toml or seed differ "
                            "from the checkpoint's); it cannot be continued"
                        )
                    take = min(left, len(ds.dimensions["time"]))
                    for one in record_digests(ds, 0, take, names):
                        got = chain(got, one)
                    left -= take
                if left == 0:
                    break
            if left:
                have = records - left
                raise ValueError(f"holds {have} outputs, the checkpoint expects {records}")
        except (OSError, RuntimeError, KeyError, IndexError, ValueError, AttributeError) as err:
            if isinstance(err, CheckpointError):
                raise
            raise CheckpointError(f"{path}: cannot be continued ({err})") from None
        if got != digest:
            raise CheckpointError(
                f"{path}: its first {records} outputs differ from what the run wrote "
                "(damaged file: their SHA-256 does not match the checkpoint's)"
            )


def chain(previous: str, record: str) -> str:
    """The digest of the records so far: ``sha256(previous + record)`` (hex digests; the
    empty string before the first record)."""
    return hashlib.sha256(bytes.fromhex(previous) + bytes.fromhex(record)).hexdigest()


def record_digest(values: dict[str, Any]) -> str:
    """SHA-256 of one output record: its variables in name order, each as the bytes of its
    float64 values. The run computes it from what it hands to the writer; ``--resume``
    from what the file holds (``record_digests``), so it does not depend on the layout."""
    h = hashlib.sha256()
    for name in sorted(values):
        h.update(name.encode() + b"\0")
        h.update(np.ascontiguousarray(values[name], dtype=np.float64).tobytes())
    return h.hexdigest()


BLOCK_BYTES = 64 * 2**20
"""Data read at a time when checking the records of a file on resume."""


def record_digests(ds: Any, first: int, last: int, names: list[str]) -> list[str]:
    """``record_digest`` of records ``first .. last - 1`` of an open ``fields.nc`` or
    ``parcels.nc``, over the variables ``names``: along ``time``, record ``k``; along the
    ragged ``parcel`` dimension, the rows of snapshot ``k`` (``row_size``)."""
    ds.set_auto_mask(False)
    ragged = [v for v in names if ds[v].dimensions[:1] == ("parcel",)]
    along_time = [v for v in names if v not in ragged]
    starts = None
    if ragged:
        starts = np.concatenate([[0], np.cumsum(np.asarray(ds["row_size"][:last], np.int64))])
    per_record = sum(ds[v][0:1].nbytes for v in along_time) if last > first else 0
    step = max(1, BLOCK_BYTES // max(per_record, 1))
    out = []
    for a in range(first, last, step):
        b = min(a + step, last)
        block = {v: np.asarray(ds[v][a:b]) for v in along_time}
        for k in range(a, b):
            values = {v: block[v][k - a] for v in along_time}
            values.update({v: ds[v][starts[k] : starts[k + 1]] for v in ragged})
            out.append(record_digest(values))
    return out
