"""Checkpoints trusted only when signed with the user's key and sensible whatever the
signature: edits with a recomputed SHA-256, checkpoints signed elsewhere (accepted with
``--trust-checkpoint``), and values that make no sense (``spraysolver.restore_checks``).

Each case is an interrupted tiny run of ``cases/evaporating-cloud-1d`` resumed with
``spraysolver run --resume`` in a subprocess, as a user would."""

from __future__ import annotations

import json
import os
import shutil
import signal
import stat
from pathlib import Path

import numpy as np
import pytest
import xarray as xr
from helpers import shipped_case
from test_reliability import CASE, INJECTOR, TINY, one_line_exit_2, sets, spraysolver, status

from spraysolver import checkpoint, signing
from spraysolver.run.driver import run_simulation
from spraysolver.run.handler import Interrupted
from spraysolver.simulation import Simulation

CASE_SETS = [*TINY, *INJECTOR]
"""A tiny run with an injector (parcels released during the run, so counts can disagree)."""


@pytest.fixture(scope="module")
def stopped(tmp_path_factory) -> Path:
    """A run interrupted by SIGINT after its fifth output (mid-injection)."""
    out = tmp_path_factory.mktemp("stopped")
    calls = []

    def interrupt(sim):
        calls.append(sim.time)
        if len(calls) == 5:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted):
        sim = Simulation(shipped_case("evaporating-cloud-1d", *CASE_SETS))
        run_simulation(sim, out, on_output=interrupt)
    assert status(out)["status"] == "interrupted"
    return out


@pytest.fixture(scope="module")
def whole(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("whole")
    run_simulation(Simulation(shipped_case("evaporating-cloud-1d", *CASE_SETS)), out)
    return out


def rewrite(path: Path, edit, sign: str | None = "own", meta_edit=None) -> None:
    """Edit the arrays of a checkpoint and recompute its SHA-256 with the module's own
    function; ``sign``: ``"own"`` re-signs with the suite's key, a directory with the key
    there (another user), ``None`` keeps the old signature."""
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    signer, signature = arrays.pop("signed_by"), arrays.pop("signature")
    arrays.pop("sha256")
    edit(arrays)
    if meta_edit is not None:
        meta = json.loads(str(arrays["meta"]))
        meta_edit(meta)
        arrays["meta"] = np.array(json.dumps(meta))
    arrays["sha256"] = np.array(checkpoint._digest(arrays))
    if sign is not None:
        before = os.environ[signing.CONFIG_ENV]
        if sign != "own":
            os.environ[signing.CONFIG_ENV] = sign
        try:
            signer, signature = signing.sign(str(arrays["sha256"]))
        finally:
            os.environ[signing.CONFIG_ENV] = before
    arrays["signed_by"], arrays["signature"] = np.array(signer), np.array(signature)
    np.savez(path, **arrays)


def resume(out: Path, *extra: str):
    return spraysolver(
        "run", str(CASE), "--out", str(out), "--quiet", "--resume", *sets(CASE_SETS), *extra
    )


def copy(stopped: Path, tmp_path: Path) -> Path:
    out = tmp_path / "run"
    shutil.copytree(stopped, out)
    return out


def _energy(a):  # one interior cell's energy x 1.001: plausible, caught by the signature only
    a["state/U"] = a["state/U"].copy()
    a["state/U"][3, 0, 5] *= 1.001


def _half_the_parcels(a):
    n = int(a["state/spray/parcels/n"])
    a["state/spray/parcels/n"] = np.array(n // 2)
    for name in list(a):  # every per-parcel array: the first half of the parcels
        if name.startswith("state/spray/parcels/") and a[name].shape == (n,):
            a[name] = a[name][: n // 2]


def _time(value):
    def edit(a):
        a["state/time"] = np.array(value)

    return edit


def _next_output(a):
    meta = json.loads(str(a["meta"]))
    meta["progress"]["next_output"] = 10**6
    a["meta"] = np.array(json.dumps(meta))


EDITS = {
    "energy x1.001": _energy,
    "half the parcels": _half_the_parcels,
    "time = NaN": _time(np.nan),
    "time = 2 end": _time(4e-4),
    "next_output = 1e6": _next_output,
}


@pytest.mark.parametrize("what", list(EDITS))
def test_an_edited_checkpoint_with_a_recomputed_sha256_is_refused(stopped, tmp_path, what):
    out = copy(stopped, tmp_path)
    rewrite(out / "checkpoint.npz", EDITS[what], sign=None)
    before = (out / "fields.nc").read_bytes()
    one_line_exit_2(resume(out), "checkpoint.npz", "edited after it was written")
    assert status(out)["status"] == "interrupted"  # nothing touched
    assert (out / "fields.nc").read_bytes() == before


SENSE = {  # what the sense checks name, whatever the signature
    "half the parcels": "spray/parcels/n must be",
    "time = NaN": "time must be finite",
    "time = 2 end": "time must be between 0 and time.end",
    "next_output = 1e6": "progress.next_output must be",
}


@pytest.mark.parametrize("what", list(SENSE))
def test_a_re_signed_checkpoint_whose_values_make_no_sense_is_refused(stopped, tmp_path, what):
    out = copy(stopped, tmp_path)
    rewrite(out / "checkpoint.npz", EDITS[what], sign="own")
    one_line_exit_2(resume(out), "checkpoint.npz", SENSE[what])
    assert status(out)["status"] == "interrupted"


@pytest.mark.parametrize(
    ("what", "meta_edit", "words"),
    [
        ("no case_toml", lambda m: m.pop("case_toml"), "case_toml must be"),
        ("unknown progress key", lambda m: m["progress"].update(x=1), "progress must hold"),
    ],
)
def test_a_re_signed_checkpoint_with_a_bad_record_is_one_line(
    stopped, tmp_path, what, meta_edit, words
):
    out = copy(stopped, tmp_path)
    rewrite(out / "checkpoint.npz", lambda a: None, sign="own", meta_edit=meta_edit)
    one_line_exit_2(resume(out), "checkpoint.npz", words)
    assert status(out)["status"] == "interrupted", what


def test_a_checkpoint_signed_elsewhere_needs_trust_and_then_resumes_identically(
    stopped, whole, tmp_path
):
    out = copy(stopped, tmp_path)
    elsewhere = tmp_path / "other-user"
    rewrite(out / "checkpoint.npz", lambda a: None, sign=str(elsewhere))
    one_line_exit_2(resume(out), "signed with another key", "--trust-checkpoint")
    trusted = resume(out, "--trust-checkpoint")
    assert trusted.returncode == 0, trusted.stderr
    with xr.open_dataset(out / "fields.nc") as a, xr.open_dataset(whole / "fields.nc") as b:
        xr.testing.assert_identical(a.load(), b.load())


def test_trust_does_not_skip_the_sense_checks(stopped, tmp_path):
    out = copy(stopped, tmp_path)
    rewrite(out / "checkpoint.npz", _time(np.nan), sign=str(tmp_path / "other-user"))
    one_line_exit_2(resume(out, "--trust-checkpoint"), "time must be finite")


def test_the_key_is_created_private_on_first_use(tmp_path, monkeypatch):
    where = tmp_path / "config"
    monkeypatch.setenv(signing.CONFIG_ENV, str(where))
    first = signing.sign("00")
    assert stat.S_IMODE((where / signing.KEY_FILE).stat().st_mode) == 0o600
    assert stat.S_IMODE(where.stat().st_mode) == 0o700
    assert signing.sign("00") == first  # the same key from then on
    monkeypatch.setenv(signing.CONFIG_ENV, str(tmp_path / "elsewhere"))
    assert signing.sign("00")[0] != first[0]
    assert signing.check("00", *first) == "elsewhere"
