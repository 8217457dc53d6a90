"""Reliability under hostile conditions (issue 16): a second process on an output directory,
forged and damaged checkpoints, files of another run, signals to campaigns, orphaned
workers, input that would exhaust memory or disk, and the error paths of the command line.

Every test drives the product as a user would: ``spraysolver`` subprocesses, real signals,
real file damage. Cases are tiny 1D runs of ``cases/evaporating-cloud-1d`` (a few hundredths
of a second of stepping once numba's cache is warm)."""

from __future__ import annotations

import io
import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import xarray as xr
from helpers import CASES, shipped_case
from test_campaign import CAMPAIGN, RUNS, edit

CASE = CASES / "evaporating-cloud-1d"
TINY = ["mesh.nx=16", "parcels.n_ref=64", "parcels.nx_ref=16", "time.end=2e-4",
        "output.interval=2e-5"]  # fmt: skip
INJECTOR = [
    "spray.cloud=[]",
    'parcels.sampling="sobol"',
    'spray.injector=[{type="cone", position=[0.01], direction=[1.0], half_angle=0.2, '
    "speed=10.0, mass_flow_rate=1.0, start=2e-5, duration=1e-4, T=300.0, "
    'size={type="rosin-rammler", x_char=20e-6, q=3.0, d_min=5e-6, d_max=40e-6}}]',
]
"""A 1D injector that starts after the first output (so t = 0 has no liquid)."""


def sets(overrides: list[str]) -> list[str]:
    return [arg for item in overrides for arg in ("--set", item)]


def spraysolver(*args: str, **kwargs) -> subprocess.CompletedProcess:
    kwargs.setdefault("timeout", 600)
    return subprocess.run(
        [sys.executable, "-m", "spraysolver", *args], capture_output=True, text=True, **kwargs
    )


def start(*args: str, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "spraysolver", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def one_line_exit_2(result: subprocess.CompletedProcess, *words: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr and len(result.stderr.splitlines()) == 1, result.stderr
    for word in words:
        assert word in result.stderr, result.stderr


def run_tiny(out: Path, *extra: str) -> None:
    result = spraysolver("run", str(CASE), "--out", str(out), "--quiet", *sets(TINY), *extra)
    assert result.returncode == 0, result.stderr


def wait_for(predicate, process: subprocess.Popen | None = None, timeout: float = 300) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        if process is not None and process.poll() is not None:
            raise AssertionError(f"process ended first: {process.communicate()}")
        time.sleep(0.01)
    raise AssertionError("timed out")


def status(out: Path) -> dict:
    try:
        return json.loads((out / "run.json").read_text())
    except (OSError, ValueError):
        return {}


# ------------------------------------------------------------------ 1: one process per directory
def test_a_second_run_or_overwrite_on_a_running_directory_is_refused(tmp_path):
    # 1 s of simulated time at 32 cells: minutes of stepping, stopped below by SIGINT
    longer = ["mesh.nx=32", "parcels.n_ref=2048", "parcels.nx_ref=32", "time.end=1.0",
              "output.interval=1e-3"]  # fmt: skip
    first = start("run", str(CASE), "--out", str(tmp_path), "--quiet", *sets(longer))
    wait_for(lambda: status(tmp_path).get("time_s", 0) > 0, first)
    for extra in (["--overwrite", "--set", "seed=2"], ["--resume"], []):
        second = spraysolver(
            "run", str(CASE), "--out", str(tmp_path), "--quiet", *sets(longer), *extra
        )
        one_line_exit_2(second, "in use by another spraysolver run")
    campaign = tmp_path.parent / f"{tmp_path.name}.toml"
    campaign.write_text(CAMPAIGN)
    other = spraysolver("campaign", "run", str(campaign), "--out", str(tmp_path), "--workers", "1")
    one_line_exit_2(other, "in use by another spraysolver run")
    assert first.poll() is None  # still running: the refusals did not disturb it
    first.send_signal(signal.SIGINT)
    assert first.wait(timeout=120) == 130, first.communicate()
    with xr.open_dataset(tmp_path / "fields.nc") as ds:  # one run's outputs, seed 1 only
        assert ds.attrs["seed"] == 1 and ds.sizes["time"] >= 1
        assert np.isfinite(ds["rho"].values).all()
        assert np.allclose(np.diff(ds["time"].values), 1e-3, rtol=1e-9, atol=0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["checkpoint.npz", "fields.nc", "run.json"]


def test_a_second_campaign_on_a_busy_directory_is_refused(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(edit(('"time.end" = 1e-4', '"time.end" = 1e-3')))
    out = tmp_path / "out"
    first = start("campaign", "run", str(path), "--out", str(out), "--workers", "1")
    wait_for(lambda: any(out.rglob("run.json")), first)
    second = spraysolver("campaign", "run", str(path), "--out", str(out), "--workers", "1")
    one_line_exit_2(second, "in use by another spraysolver run or campaign")
    assert first.wait(timeout=600) == 0, first.communicate()
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert bool(ds["completed"].all()) and ds.attrs["n_failed_runs"] == 0


# ------------------------------------------------------------------ 2: bounded campaign sizes
def _limit_memory(limit: int):
    def apply() -> None:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return apply


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("seeds = 2\nset", "seeds = 1000000000\nset", "seeds"),
        ("nx_ref = 16\nseeds = 2", "nx_ref = 16\nseeds = 2000000", "reference.seeds"),
    ],
)
def test_a_campaign_of_a_billion_seeds_is_refused_before_anything_is_allocated(
    tmp_path, old, new, key
):
    path = tmp_path / "campaign.toml"
    path.write_text(edit((old, new)))
    # 3 GiB of address space: numba needs about 0.6; list(range(1e9)) would need 36
    result = spraysolver(
        "campaign",
        "run",
        str(path),
        "--out",
        str(tmp_path / "out"),
        preexec_fn=_limit_memory(3 * 2**30),
    )
    one_line_exit_2(result, key, "at most 100000", "130 kB")
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ 3, 4: checkpoint format
class _Payload:
    """Unpickling this creates the file ``marker``: what a forged pickle could do."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_a_forged_checkpoint_cannot_run_code(tmp_path):
    run_tiny(tmp_path)
    marker = tmp_path.parent / f"{tmp_path.name}-pwned"
    forged = pickle.dumps({"format": 1, "payload": _Payload(marker)})
    (tmp_path / "checkpoint.pkl").write_bytes(forged)  # the old, pickled format
    member = io.BytesIO()  # an .npy member holding a pickled object array
    np.save(member, np.array([_Payload(marker)], dtype=object), allow_pickle=True)
    with zipfile.ZipFile(tmp_path / "checkpoint.npz", "w") as archive:
        archive.writestr("meta.npy", member.getvalue())
    result = spraysolver("run", str(CASE), "--out", str(tmp_path), "--resume", *sets(TINY))
    one_line_exit_2(result, "checkpoint.npz", "damaged")
    assert not marker.exists()


def _flip_bit(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x10
    path.write_bytes(bytes(data))


def test_a_damaged_checkpoint_is_refused_in_one_line(tmp_path):
    run_tiny(tmp_path)
    reference = tmp_path / "good.npz"
    shutil.copy(tmp_path / "checkpoint.npz", reference)
    size = reference.stat().st_size
    damages = {
        "flipped bit": lambda p: _flip_bit(p, size // 2),
        "truncated": lambda p: p.write_bytes(reference.read_bytes()[: size // 3]),
        "garbage": lambda p: p.write_bytes(os.urandom(size)),
    }
    for what, damage in damages.items():
        shutil.copy(reference, tmp_path / "checkpoint.npz")
        damage(tmp_path / "checkpoint.npz")
        result = spraysolver("run", str(CASE), "--out", str(tmp_path), "--resume", *sets(TINY))
        one_line_exit_2(result, "damaged checkpoint")
        assert "nan" not in result.stderr, what


def test_a_rewritten_checkpoint_with_valid_zip_crcs_fails_its_sha256(tmp_path):
    run_tiny(tmp_path)
    path = tmp_path / "checkpoint.npz"
    with np.load(path) as archive:
        arrays = {name: archive[name] for name in archive.files}
    arrays["state/U"] = arrays["state/U"] * (1 + 1e-15)  # a plausible but wrong state
    np.savez(path, **arrays)  # zip CRCs are right; the stored SHA-256 is the old one
    result = spraysolver("run", str(CASE), "--out", str(tmp_path), "--resume", *sets(TINY))
    one_line_exit_2(result, "SHA-256")


def test_a_damaged_output_record_is_found_on_resume(tmp_path):
    run_tiny(tmp_path)
    with netCDF4.Dataset(tmp_path / "fields.nc", "a") as ds:
        ds["rho"][3, 5] = ds["rho"][3, 5] * (1 + 1e-12)
    result = spraysolver("run", str(CASE), "--out", str(tmp_path), "--resume", *sets(TINY))
    one_line_exit_2(result, "fields.nc", "differ from what the run wrote")


def test_an_interrupted_injector_run_resumes_bit_for_bit(tmp_path):
    """The checkpoint carries each injector's random stream, Sobol' engine and count."""
    from spraysolver.run.driver import run_simulation
    from spraysolver.run.handler import Interrupted
    from spraysolver.simulation import Simulation

    case = [*TINY, *INJECTOR, "output.parcels=true", "time.end=3e-4"]
    whole = tmp_path / "whole"
    run_simulation(Simulation(shipped_case("evaporating-cloud-1d", *case)), whole)
    calls = []

    def interrupt(sim):
        calls.append(sim.time)
        if len(calls) == 4:  # mid-injection
            os.kill(os.getpid(), signal.SIGINT)

    part = tmp_path / "part"
    with pytest.raises(Interrupted):
        case_ = shipped_case("evaporating-cloud-1d", *case)
        run_simulation(Simulation(case_), part, on_output=interrupt)
    run_simulation(Simulation(shipped_case("evaporating-cloud-1d", *case)), part, resume=True)
    for name in ("fields.nc", "parcels.nc"):
        with xr.open_dataset(whole / name) as a, xr.open_dataset(part / name) as b:
            xr.testing.assert_identical(a.load(), b.load())


# ------------------------------------------------------------------ 5: files of another run
def test_resume_refuses_output_files_of_another_run(tmp_path):
    mine, other, foreign = tmp_path / "mine", tmp_path / "seed2", tmp_path / "case"
    run_tiny(mine)
    run_tiny(other, "--set", "seed=2")
    run_tiny(foreign, "--set", "mesh.nx=20")
    for source, name in ((other, "fields.nc"), (foreign, "fields.nc")):
        shutil.copy(source / name, mine / name)
        before = (mine / name).read_bytes()
        result = spraysolver("run", str(CASE), "--out", str(mine), "--resume", *sets(TINY))
        one_line_exit_2(result, "fields.nc", "belongs to another run")
        assert (mine / name).read_bytes() == before  # not modified


# ------------------------------------------------------------------ 6, 7, 8: campaign signals
def _campaign(tmp_path: Path, end: str = "1e-3") -> Path:
    path = tmp_path / "campaign.toml"
    path.write_text(edit(('"time.end" = 1e-4', f'"time.end" = {end}')))
    return path


def _completed(out: Path) -> int:
    return sum(status(p.parent).get("status") == "completed" for p in out.rglob("run.json"))


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                stat = Path(f"/proc/{entry}/stat").read_text()
            except OSError:
                continue
            if int(stat.rsplit(")", 1)[1].split()[1]) == pid:
                found.append(int(entry))
    return found


def _workers(pid: int) -> list[int]:
    """The spawned worker processes of ``pid``."""
    found = []
    for child in _children(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                found.append(child)
        except OSError:
            pass
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize(
    ("workers", "sig"),
    [("1", signal.SIGINT), ("1", signal.SIGTERM), ("2", signal.SIGINT), ("2", signal.SIGTERM)],
)
def test_a_signal_stops_a_campaign_and_a_rerun_continues(tmp_path, workers, sig):
    path, out = _campaign(tmp_path), tmp_path / "out"
    cmd = ["campaign", "run", str(path), "--out", str(out), "--workers", workers]
    # its own process group, as a shell job: SIGINT goes to the driver only here (a
    # terminal's Ctrl-C would also reach the workers, which then checkpoint by themselves)
    proc = start(*cmd, start_new_session=True)
    wait_for(lambda: _completed(out) >= 2, proc)
    workers_before = _children(proc.pid)
    # a failure here, not below, if the campaign ended before the signal could reach it
    # (Popen.send_signal does nothing to a process that has exited)
    assert proc.poll() is None, f"the campaign ended first: {_completed(out)} runs completed"
    proc.send_signal(sig)
    # the running runs stop within a step (milliseconds here) and the workers exit: far
    # under the 120 s after which an interrupted pool kills its workers
    out_text, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, (out_text, err)
    assert "campaign interrupted" in err and "Traceback" not in err, err
    stopped = _completed(out)
    assert stopped < RUNS and not (out / "campaign.nc").exists()
    wait_for(lambda: not any(_alive(p) for p in workers_before), timeout=30)
    again = spraysolver(*cmd)
    assert again.returncode == 0, again.stderr
    assert f"{stopped} done before" in again.stdout
    with xr.open_dataset(out / "campaign.nc") as ds:
        assert bool(ds["completed"].all())


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_pool_workers_die_with_their_driver(tmp_path, sig):
    path, out = _campaign(tmp_path, "3e-3"), tmp_path / "out"
    proc = start("campaign", "run", str(path), "--out", str(out), "--workers", "2")
    wait_for(lambda: len(_workers(proc.pid)) == 2 and any(out.rglob("run.json")), proc)
    workers = _workers(proc.pid)
    os.kill(proc.pid, sig)
    proc.wait(timeout=180)
    # SIGTERM lets a busy worker finish its step and checkpoint: well under 30 s
    wait_for(lambda: not any(_alive(p) for p in workers), timeout=30)


@pytest.mark.slow
def test_killing_one_worker_charges_only_its_runs(tmp_path):
    import threading

    from spraysolver.campaign.runner import run_campaign
    from spraysolver.campaign.schema import load_campaign

    path, out = _campaign(tmp_path, "2e-3"), tmp_path / "out"
    campaign, case_dir = load_campaign(path)
    results = []
    thread = threading.Thread(
        target=lambda: results.extend(run_campaign(campaign, case_dir, out, path.read_text(), 2))
    )
    thread.start()
    killed = []
    for _ in range(3):  # three kills of a worker in the middle of a run

        def busy_worker():
            running = [
                p for p in out.rglob("run.json") if status(p.parent).get("status") == "running"
            ]
            pids = [p for p in _workers(os.getpid()) if p not in killed]
            return running and pids and pids[0]

        wait_for(busy_worker, timeout=300)
        killed.append(busy_worker())
        os.kill(killed[-1], signal.SIGKILL)
        time.sleep(0.3)
    thread.join(timeout=600)
    failed = [r for r in results if r.status == "failed"]
    # every kill costs one attempt of one run; a run fails only after 3 attempts, so at most
    # one run (killed all three times) fails, and every other run completes
    assert len(results) == RUNS and len(failed) <= 1, results
    assert all("worker lost" in r.reason for r in failed)


# ------------------------------------------------------------------ 9: Sauter diameter at t = 0
def test_sauter_diameter_is_defined_without_liquid_and_says_so(tmp_path):
    run_tiny(tmp_path, *sets(INJECTOR))
    with xr.open_dataset(tmp_path / "fields.nc") as ds:
        d32 = ds["sauter_mean_diameter"]
        assert np.isfinite(d32.values).all()
        assert d32.values[0] == 0.0 and ds["liquid_mass"].values[0] == 0.0
        assert 5e-6 < d32.values[-1] < 40e-6  # inside the injected size range
        assert "0 when there is no liquid" in d32.attrs["long_name"]


def test_campaign_report_refuses_a_metric_that_is_nan_everywhere(tmp_path):
    path = tmp_path / "campaign.toml"
    path.write_text(CAMPAIGN)
    out = tmp_path / "out"
    assert spraysolver("campaign", "run", str(path), "--out", str(out)).returncode == 0
    with netCDF4.Dataset(out / "campaign.nc", "a") as ds:  # what NaN in every run gives
        ds["Yv_L1"][:] = np.nan
    result = spraysolver("campaign", "report", str(out))
    one_line_exit_2(result, "Yv_L1", "NaN in all 8 completed runs")  # 2 x 2 x 2 runs


# ------------------------------------------------------------------ 10, 14: command-line errors
@pytest.mark.parametrize(
    ("name", "text", "words"),
    [
        ("nested", "[deep]\nx = " + "[" * 50000 + "]" * 50000 + "\n", ("nested too deeply",)),
        ("nested-tables", "[deep]\nx = " + "{a = " * 40 + "1" + "}" * 40 + "\n", ("nested 17",)),
        ("huge-int", "[deep]\nx = 1" + "0" * 5000 + "\n", ("4300 digits",)),
    ],
)
def test_resource_exhausting_case_files_are_refused(tmp_path, name, text, words):
    case = tmp_path / name
    case.mkdir()
    (case / "case.toml").write_text((CASE / "case.toml").read_text() + text)
    one_line_exit_2(spraysolver("validate", str(case)), "case.toml", *words)


def test_bad_bytes_and_long_paths_on_the_command_line(tmp_path):
    bad = os.fsencode(tmp_path) + b"/out\xff"
    cmd = [sys.executable, "-m", "spraysolver", "run", str(CASE), "--quiet", *sets(TINY)]
    for extra in (
        [b"--out", bad],
        [b"--out", os.fsencode(tmp_path / "o"), b"--set", b'description="\xff"'],
    ):
        result = subprocess.run(
            [*map(os.fsencode, cmd), *extra], capture_output=True, text=True, timeout=600
        )
        one_line_exit_2(result, "not UTF-8")
    one_line_exit_2(
        spraysolver("validate", str(CASE), "--set", "time.end=1" + "0" * 5000), "4300 digits"
    )
    long = tmp_path / ("a" * 300)
    one_line_exit_2(spraysolver("run", str(CASE), "--out", str(long), *sets(TINY)), "too long")
    deep = tmp_path.joinpath(*["b" * 200] * 21)
    one_line_exit_2(spraysolver("run", str(CASE), "--out", str(deep), *sets(TINY)), "too long")
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing written, no run.json


def test_a_case_toml_that_is_a_directory_is_named_so(tmp_path):
    (tmp_path / "case.toml").mkdir()
    one_line_exit_2(spraysolver("validate", str(tmp_path)), "is a directory")


def test_a_memory_limit_too_small_for_the_kernels_is_one_line(tmp_path):
    # 300 MB of address space: too little to map llvmlite's library
    result = spraysolver(
        "run",
        str(CASE),
        "--out",
        str(tmp_path / "o"),
        *sets(TINY),
        preexec_fn=_limit_memory(300 * 2**20),
    )
    one_line_exit_2(result, "numba/llvmlite", "ulimit -v")
    assert not (tmp_path / "o").exists()


def _at_stage(tmp_path: Path, stage: str, *extra: str) -> tuple[subprocess.Popen, Path]:
    """A run started with an empty numba cache (so its first step compiles), once it has
    reached ``stage`` (``spraysolver.startup.stage``: ``imports``, ``case``, ``compile``)."""
    out, stages = tmp_path / "out", tmp_path / "stages"
    env = {
        **os.environ,
        "SPRAYSOLVER_STAGE_FILE": str(stages),
        "NUMBA_CACHE_DIR": str(tmp_path / "empty-cache"),
    }
    proc = start("run", str(CASE), "--out", str(out), "--quiet", *sets(TINY), *extra, env=env)
    reached = lambda: stages.is_file() and stage in stages.read_text().split()  # noqa: E731
    wait_for(reached, proc)
    return proc, out


ANSWER_S = 5.0
"""How soon a signal at start-up must end the process. Within the 0.05 s the main thread
waits between looks (0.1 s measured on an idle machine, under 1 s with the other cores
busy); 5 s leaves room for a loaded CI machine, while a signal that waits for numba's
compilation to end takes tens of seconds with an empty cache."""


@pytest.mark.parametrize(
    ("stage", "sig"),
    [
        (stage, sig)
        for stage in ("imports", "case", "compile")
        for sig in (signal.SIGINT, signal.SIGTERM)
    ]
    + [("compile", signal.SIGHUP)],
)
def test_a_signal_at_each_stage_of_start_up_is_one_line_and_prompt(tmp_path, stage, sig):
    proc, out = _at_stage(tmp_path, stage)
    sent = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=300)
    answered = time.monotonic() - sent
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), (err, proc.returncode)
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert f"interrupted by {signal.Signals(sig).name} while starting" in err, err
    assert answered < ANSWER_S, answered
    assert status(out).get("status", "interrupted") == "interrupted"  # never left "running"
    assert not (out / "checkpoint.npz").exists()  # nothing to resume


def test_a_signal_while_compiling_puts_an_overwritten_run_back(tmp_path):
    run_tiny(tmp_path / "out")
    before = (tmp_path / "out" / "fields.nc").read_bytes()
    proc, out = _at_stage(tmp_path, "compile", "--overwrite", "--set", "seed=2")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143 and len(err.splitlines()) == 1, err
    assert (out / "fields.nc").read_bytes() == before
    assert status(out)["status"] == "completed"


def test_resume_into_a_read_only_directory_is_refused(tmp_path):
    out, mount = tmp_path / "run", tmp_path / "ro"
    run_tiny(out)
    mount.mkdir()
    bind = subprocess.run(["mount", "--bind", str(out), str(mount)], capture_output=True)
    if bind.returncode:
        pytest.skip("no bind mount here (needs root in a mount namespace)")
    try:
        ro = subprocess.run(["mount", "-o", "remount,bind,ro", str(mount)], capture_output=True)
        assert ro.returncode == 0, ro.stderr
        result = spraysolver("run", str(CASE), "--out", str(mount), "--resume", *sets(TINY))
        one_line_exit_2(result, "cannot write the output here", "Read-only file system")
    finally:
        subprocess.run(["umount", str(mount)], check=True)


def test_a_write_error_of_the_checkpoint_names_the_file(tmp_path):
    import resource

    def limit_files() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (2_000_000, 2_000_000))

    # 16 cells (fields.nc grows by a few kB per output, and an output is refused when the
    # limit leaves less than a copy of the file and a margin) but 100000 parcels: the
    # checkpoint (~61 bytes per parcel, 6 MB) passes the 2 MB file-size limit first
    result = spraysolver(
        "run",
        str(CASE),
        "--out",
        str(tmp_path),
        "--quiet",
        *sets(TINY),
        "--set",
        "parcels.n_ref=100000",
        preexec_fn=limit_files,
    )
    assert result.returncode == 1 and len(result.stderr.splitlines()) == 1, result.stderr
    assert "checkpoint.npz" in result.stderr and "File too large" in result.stderr


# ------------------------------------------------------------------ 11: outputs and disk
def test_an_absurd_output_interval_is_refused_with_the_estimate(tmp_path):
    result = spraysolver("validate", str(CASE), "--set", "output.interval=1e-12")
    one_line_exit_2(result, "output.interval", "2e+09 outputs", "at most 100000")
    # 1e7 cells x 8 fields x 8 bytes x 50002 outputs = 32 TB: more than any test disk
    result = spraysolver(
        "run",
        str(CASE),
        "--out",
        str(tmp_path / "o"),
        "--set",
        "mesh.nx=10000000",
        "--set",
        "parcels.nx_ref=10000000",
        "--set",
        "time.end=1e-4",
        "--set",
        "output.interval=2e-9",
    )
    one_line_exit_2(result, "output.interval", "outputs need about", "GiB are free")
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------------------ 12: reference name
@pytest.mark.parametrize("name", ["..", "../../x", ".", "a/b", ""])
def test_reference_name_cannot_leave_the_output_tree(tmp_path, name):
    path = tmp_path / "campaign.toml"
    path.write_text(edit(("[reference]\n", f"[reference]\nname = {json.dumps(name)}\n")))
    result = spraysolver("campaign", "run", str(path), "--out", str(tmp_path / "out"))
    one_line_exit_2(result, "reference.name", "letters, digits")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["campaign.toml"]


# ------------------------------------------------------------------ 13: an interrupted --overwrite
def test_a_killed_overwrite_gives_the_previous_run_back_with_a_message(tmp_path):
    run_tiny(tmp_path)
    before = {n: (tmp_path / n).read_bytes() for n in ("fields.nc", "checkpoint.npz")}
    # the new run's first checkpoint comes after one 1.5 ms output interval of 64 cells
    slow = ["mesh.nx=64", "parcels.n_ref=4096", "parcels.nx_ref=64", "time.end=3e-3",
            "output.interval=1.5e-3", "seed=2"]  # fmt: skip
    proc = start("run", str(CASE), "--out", str(tmp_path), "--quiet", "--overwrite", *sets(slow))
    wait_for(
        lambda: (
            (tmp_path / ".replaced-run").is_dir() and status(tmp_path).get("status") == "running"
        ),
        proc,
    )
    proc.kill()
    proc.wait()
    assert not (tmp_path / "checkpoint.npz").exists()  # killed before its first checkpoint
    # the next command in the directory says what it found and puts the old run back
    again = spraysolver("run", str(CASE), "--out", str(tmp_path), "--quiet", *sets(TINY))
    assert again.returncode == 2 and "put back the previous run" in again.stderr, again.stderr
    assert "already holds a run" in again.stderr
    assert {n: (tmp_path / n).read_bytes() for n in before} == before
    assert not (tmp_path / ".replaced-run").exists()


def test_a_signal_after_the_last_step_reaches_the_handler_of_the_caller(tmp_path):
    # a campaign running its runs in-process stops between runs through its own SIGTERM
    # handler; a signal that lands after a run's last step (here: sent by the last output's
    # callback, after which the step loop never looks at it again) must still reach that
    # handler once the run has completed, not be dropped with the run's own handler
    from helpers import shipped_case

    from spraysolver.run.driver import run_simulation
    from spraysolver.simulation import Simulation

    received = []
    previous = signal.signal(signal.SIGTERM, lambda signum, _frame: received.append(signum))
    try:
        sim = Simulation(shipped_case("relaxation-box"))
        end = sim.case.time.end

        def on_output(s):
            if s.time >= end:
                os.kill(os.getpid(), signal.SIGTERM)

        run_simulation(sim, tmp_path, on_output=on_output)
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert status(tmp_path)["status"] == "completed"
    assert received == [signal.SIGTERM]
