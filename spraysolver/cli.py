"""Command line: ``spraysolver run | validate | campaign | bench`` (``docs/theory.md``).

Exit status: 0 success; 2 bad input (one line naming file, key and what is allowed; nothing
written); 1 a run that failed (the reason is printed and recorded in ``run.json``);
128 + signal number for a run stopped by SIGINT (130) or SIGTERM (143; SIGHUP is treated
like SIGTERM) after writing a checkpoint (``run --resume`` continues it), or while starting
(``spraysolver.startup``: nothing to resume).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from contextlib import suppress
from pathlib import Path

from spraysolver import __version__, startup

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2

DESCRIPTION = (
    "Coupled 1D/2D Lagrangian-Eulerian spray mini-solver: run a case, a refinement "
    "campaign or a benchmark (the theory and the file formats: docs/theory.md)."
)
"""The text of ``spraysolver --help`` (plain text: the help shows it as it is)."""

BENCH_WORKLOADS_HELP = """workloads:
  gas       2D gas step (HLLC, MUSCL-MC, SSP-RK2) in cell-updates/s, and the ratio to the
            plain-NumPy version of the same scheme
  gas-laminar the same gas step with laminar transport (viscosity, conduction, vapour
            diffusion), against the inviscid step in the same run
  coupled   the whole coupled step of the spray-jet-2d case with 1e6 parcels, against the
            gas and parcel steps alone
  parcels   the block parcel step with the full droplet models in parcel-steps/s, and
            the ratio to its plain-NumPy version
  startup   wall time of a small spraysolver run (sod-shock-tube) in a fresh interpreter
  campaign  a small fixed campaign run end to end by the scheduler, against the sum of
            its runs' single-thread times"""
"""The workloads of ``spraysolver.bench.workloads.WORKLOADS`` for ``bench --help`` (written
out here so that the command line does not import the benchmarks; ``tests/system/test_package.py``
checks that every workload is named)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse exits 2 as well; keep it one line
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every verb."""
    parser = _Parser(prog="spraysolver", description=DESCRIPTION)
    parser.add_argument("--version", action="version", version=f"spraysolver {__version__}")
    verbs = parser.add_subparsers(dest="verb", required=True, parser_class=_Parser)

    run = verbs.add_parser("run", help="run a case directory")
    run.add_argument("case_dir", type=Path, metavar="CASE_DIR")
    run.add_argument("--out", type=Path, help="output directory (default CASE_DIR/output)")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a case key by its dotted path, value parsed as TOML (repeatable)",
    )
    run.add_argument("--overwrite", action="store_true", help="replace an existing output")
    run.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in the output directory from its last checkpoint",
    )
    run.add_argument(
        "--trust-checkpoint",
        action="store_true",
        help="with --resume: accept a checkpoint signed with another user's key or on another "
        "machine (its values are still checked)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    run.add_argument(
        "--threads",
        type=_positive_int,
        metavar="N",
        help="threads of the run's kernels (default: the cores this process may use; "
        "results are identical for every N)",
    )

    validate = verbs.add_parser("validate", help="check a case directory without running it")
    validate.add_argument("case_dir", type=Path, metavar="CASE_DIR")
    validate.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE"
    )

    example = verbs.add_parser(
        "example",
        help="copy an example case to start from (without NAME: list them)",
        description="Copy the example case NAME (one of those listed without arguments) "
        "into the new directory DIR.",
    )
    example.add_argument("name", nargs="?", metavar="NAME")
    example.add_argument("dest", nargs="?", type=Path, metavar="DIR")

    _campaign_parsers(verbs)

    bench = verbs.add_parser(
        "bench",
        help="measure throughput of the numerical kernels",
        description="Measure throughput; each workload prints one line (see docs/performance.md).",
        epilog=BENCH_WORKLOADS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    bench.add_argument(
        "workloads",
        nargs="*",
        metavar="WORKLOAD",
        help="one of the workloads below (default: all of them)",
    )
    bench.add_argument("--json", action="store_true", help="one JSON object per line")
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1 (got {text!r})")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0 (got {text!r})")
    return value


def _threads(text: str) -> str | int:
    if text == "auto":
        return text
    try:
        return _positive_int(text)
    except argparse.ArgumentTypeError:
        message = f'must be "auto" or an integer >= 1 (got {text!r})'
        raise argparse.ArgumentTypeError(message) from None


def _campaign_parsers(verbs: argparse._SubParsersAction) -> None:
    """``campaign run | report | plan``."""
    campaign = verbs.add_parser("campaign", help="refinement campaigns (many runs of a case)")
    sub = campaign.add_subparsers(dest="campaign_verb", required=True, parser_class=_Parser)
    run = sub.add_parser("run", help="run (or resume) a campaign and write DIR/campaign.nc")
    run.add_argument("campaign_file", type=Path, metavar="CAMPAIGN.toml")
    run.add_argument(
        "--out", type=Path, help="output directory DIR (default: next to the file, output/)"
    )
    run.add_argument(
        "--workers",
        type=_positive_int,
        metavar="N",
        help="runs at a time (default: the cores this process may use, over --threads if "
        "that is a number)",
    )
    run.add_argument(
        "--threads",
        type=_threads,
        metavar="N",
        help='threads of each run, or "auto" (more for the runs that dominate the work); '
        "default: the campaign file's threads",
    )
    where = run.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="run on this dask.distributed cluster"
    )
    where.add_argument(
        "--local-cluster", action="store_true", help="run on a dask LocalCluster of N workers"
    )
    report = sub.add_parser("report", help="error table, observed orders and plots of DIR")
    report.add_argument("dir", type=Path, metavar="DIR")
    report.add_argument(
        "--deterministic-order",
        type=float,
        default=2.0,
        metavar="Q",
        help="order q of the deterministic error in the fit E^2 = A dx^2q + B dx^(1+b)",
    )
    report.add_argument(
        "--half-width",
        type=_positive_float,
        metavar="W",
        help="also say how many seeds per level each order's 95 %% interval needs for +-W",
    )
    plan = sub.add_parser("plan", help="parcels and cost per level for a target order")
    plan.add_argument("dir", type=Path, metavar="DIR", help="a campaign output directory")
    plan.add_argument("--order", type=float, required=True, metavar="P", help="target order p")
    plan.add_argument(
        "--target-error",
        type=float,
        metavar="E",
        help="statistical error wanted at --at-nx (default: the one measured there)",
    )
    plan.add_argument("--at-nx", type=_positive_int, metavar="NX", help="default: finest level")
    plan.add_argument(
        "--levels", type=_positive_int, nargs="+", metavar="NX", help="default: the campaign's"
    )
    plan.add_argument("--metric", help="metric whose spread is measured (default: the first)")
    plan.add_argument(
        "--rule", help="rule whose measured spread sets the target (default: the first)"
    )
    plan.add_argument(
        "--fit",
        nargs="+",
        metavar="RULE",
        help="rules the spread model is fitted to (default: all; leave out rules of another"
        " sampling, whose spread follows another law)",
    )
    plan.add_argument("--seeds", type=_positive_int, help="seeds per level (default: measured)")


def _campaign(args: argparse.Namespace) -> int:
    if args.campaign_verb == "run":
        return _campaign_run(args)
    if args.campaign_verb == "report":
        from spraysolver.campaign.report import report

        return report(args.dir, args.deterministic_order, args.half_width)
    from spraysolver.campaign.plan import plan

    return plan(args)


def _campaign_run(args: argparse.Namespace) -> int:
    import time

    from spraysolver import outdir
    from spraysolver.campaign.jobs import CAMPAIGN_NC
    from spraysolver.campaign.runner import (
        CampaignInterrupted,
        Progress,
        default_workers,
        run_campaign,
    )
    from spraysolver.campaign.schema import load_campaign, run_count
    from spraysolver.case.errors import BadInput
    from spraysolver.threads import thread_limit, thread_limit_source

    campaign, case_dir = load_campaign(args.campaign_file)
    path = args.campaign_file
    path = path / "campaign.toml" if path.is_dir() else path
    out = args.out if args.out is not None else path.parent / "output"
    outdir.check_out_path(out, "--out")
    threads = args.threads if args.threads is not None else campaign.threads
    if threads != "auto" and threads > thread_limit():
        where = ("--threads", "") if args.threads is not None else (path, "threads")
        raise BadInput(
            *where,
            f"must be at most {thread_limit()}, the threads numba may "
            f"start here ({thread_limit_source()}) (got {threads})",
        )
    outdir.check_writable(out)  # a file, a link to nothing or no way to create it: one line
    threads = None if threads == "auto" else threads
    workers = args.workers or default_workers(threads)
    t0 = time.perf_counter()
    progress = Progress(run_count(campaign))  # an adaptive rule's levels included
    try:
        results = run_campaign(
            campaign,
            case_dir,
            out,
            path.read_text(encoding="utf-8"),
            workers,
            args.scheduler,
            args.local_cluster,
            progress,
            threads or "auto",
            progress.note,
        )
    except CampaignInterrupted as stop:
        print(
            f"spraysolver: campaign interrupted: {stop}; completed runs are kept, run "
            "the same command again to continue",
            file=sys.stderr,
        )
        return startup.exit_status(stop.signal)
    finally:
        progress.close()
    from spraysolver.campaign.gather import undefined_metrics

    for problem in undefined_metrics(out / CAMPAIGN_NC):
        print(f"spraysolver: warning: {out / CAMPAIGN_NC}: metric {problem}", file=sys.stderr)
    counts = {k: sum(r.status == k for r in results) for k in ("completed", "skipped", "failed")}
    _summary(
        f"campaign: {len(results)} runs ({counts['completed']} run, {counts['skipped']} done "
        f"before, {counts['failed']} failed) in {time.perf_counter() - t0:.1f} s; "
        f"{out / CAMPAIGN_NC}"
    )
    if counts["failed"]:
        print(
            f"spraysolver: {counts['failed']} run(s) failed; see campaign.nc failed_runs "
            "and each run.json",
            file=sys.stderr,
        )
        return EXIT_FAILED
    return EXIT_OK


def _run(args: argparse.Namespace) -> int:
    from spraysolver import outdir
    from spraysolver.case.errors import BadInput
    from spraysolver.case.load import load_case
    from spraysolver.dirlock import DirectoryLock
    from spraysolver.run.display import compile_notice
    from spraysolver.threads import set_threads

    startup.stage("case")
    case = load_case(args.case_dir, args.overrides)
    try:
        set_threads(args.threads)
    except ValueError as err:
        raise BadInput("--threads", "", str(err)) from None
    out_dir = args.out if args.out is not None else args.case_dir / "output"
    outdir.check_out_path(out_dir, "--out")
    if args.resume and args.overwrite:
        raise BadInput("--resume", "", "continues a run; it cannot be used with --overwrite")
    outdir.claim(out_dir, case)
    with DirectoryLock(out_dir), compile_notice(case, enabled=not args.quiet):
        outdir.recover_replaced_run(out_dir, args.overwrite)
        if args.resume:
            return _resume(args, case, out_dir)
        return _fresh_run(args, case, out_dir, outdir.previous_run(out_dir, args.overwrite))


def _fresh_run(args: argparse.Namespace, case, out_dir: Path, existing: list[str]) -> int:
    from spraysolver import outdir
    from spraysolver.simulation import Simulation

    simulation = Simulation(case)
    backup = outdir.set_aside(out_dir, existing)
    try:
        code = _execute(args, simulation, out_dir, resume=False)
    except startup.StartupSignal:
        outdir.restore_unless_continuable(out_dir, backup)
        raise
    except BaseException:
        outdir.restore_if_nothing_written(out_dir, backup)
        raise
    if code == EXIT_FAILED:
        outdir.restore_if_nothing_written(out_dir, backup)
    if backup is not None:
        outdir.discard_replaced_run(out_dir)
    return code


def _resume(args: argparse.Namespace, case, out_dir: Path) -> int:
    from spraysolver import outdir
    from spraysolver.case.errors import BadInput
    from spraysolver.checkpoint import CHECKPOINT_FILE
    from spraysolver.simulation import Simulation

    if not (out_dir / CHECKPOINT_FILE).is_file():
        raise BadInput(out_dir, "", f"has no {CHECKPOINT_FILE} to resume from")
    if outdir.completed(out_dir, case):
        outdir.verify_completed(out_dir, case, args.trust_checkpoint)
        _summary(
            f"spraysolver: nothing to do: the run in {out_dir} already completed "
            f"(t = {case.time.end:.6g} s); use --overwrite to run it again"
        )
        return EXIT_OK
    code = _execute(args, Simulation(case), out_dir, resume=True)
    if code == EXIT_OK:
        outdir.discard_replaced_run(out_dir)  # the replacing run is complete now
    return code


def _execute(args: argparse.Namespace, simulation, out_dir: Path, resume: bool) -> int:
    """Run ``simulation`` in ``out_dir`` and turn how it ended into the exit status."""
    from spraysolver.case.errors import BadInput
    from spraysolver.checkpoint import CheckpointError
    from spraysolver.run.driver import run_simulation
    from spraysolver.run.handler import Interrupted
    from spraysolver.simulation import RunFailure

    try:
        result = run_simulation(
            simulation,
            out_dir,
            progress=not args.quiet,
            case_dir=args.case_dir,
            resume=resume,
            trust_checkpoint=args.trust_checkpoint,
        )
    except CheckpointError as err:
        raise BadInput(out_dir, "", str(err).removeprefix(f"{out_dir}/")) from None
    except RunFailure as failure:
        print(f"spraysolver: run failed: {failure}", file=sys.stderr)
        return EXIT_FAILED
    except Interrupted as stop:
        print(
            f"spraysolver: interrupted: {stop}; checkpoint written, continue with --resume",
            file=sys.stderr,
        )
        return startup.exit_status(stop.signal)
    if not args.quiet:
        _summary(
            f"completed t = {result.time:.6g} s in {result.steps} steps, "
            f"{result.wall_time:.2f} s wall; output in {out_dir}"
        )
    return EXIT_OK


def _summary(line: str) -> None:
    """Print the last line of a command that did its work. Standard output that cannot take
    it (a full device, a pipe whose reader has gone: ``> /dev/full``, ``| true``) changes
    nothing of that work, so the exit status stays 0: the reason goes to stderr in one
    line, and stdout is pointed at ``/dev/null`` so that the flush at exit fails no more."""
    try:
        print(line, flush=True)
    except OSError as err:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
        with suppress(OSError):  # stderr may be the same closed pipe
            print(
                f"spraysolver: note: standard output cannot be written "
                f"({err.strerror or err}); the command's work is done: "
                f"{line.removeprefix('spraysolver: ')}",
                file=sys.stderr,
            )


def _validate(args: argparse.Namespace) -> int:
    from spraysolver.case.load import load_case

    case = load_case(args.case_dir, args.overrides)
    cells = case.mesh.nx * (case.mesh.ny or 1)
    _summary(f"{args.case_dir / 'case.toml'}: valid ({case.mesh.dim}D, {cells} cells)")
    return EXIT_OK


def _example(args: argparse.Namespace) -> int:
    from spraysolver import example, outdir
    from spraysolver.case.errors import BadInput

    if args.name is None:
        print(example.example_list())
        return EXIT_OK
    if args.dest is None:
        raise BadInput("DIR", "", "required: the new directory to copy the case into")
    outdir.check_out_path(args.dest, "DIR")
    target = example.copy_example(args.name, args.dest)
    print(f"{target}: copied; run it with: spraysolver run {args.dest}")
    return EXIT_OK


def _bench(args: argparse.Namespace) -> int:
    from spraysolver.bench.workloads import run_benchmarks

    return run_benchmarks(args.workloads, as_json=args.json)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``spraysolver`` console script."""
    with startup.handlers():  # a second signal while this reports the first is recorded only
        try:
            return _main(argv)
        except startup.StartupSignal as stop:
            name = signal.Signals(stop.signal).name
            print(
                f"spraysolver: interrupted by {name} while starting; nothing to resume",
                file=sys.stderr,
            )
            code = startup.exit_status(stop.signal)
            if startup.compiling():  # an abandoned first step: do not wait for its compilation
                sys.stdout.flush()
                sys.stderr.flush()
                os._exit(code)
            return code


def _check_numba_threads() -> None:
    """Refuse a ``NUMBA_NUM_THREADS`` of 0 or less, on which importing numba fails (one
    that is not an integer numba ignores, with a warning)."""
    from spraysolver.case.errors import BadInput

    text = os.environ.get("NUMBA_NUM_THREADS", "")
    try:
        value = int(text)
    except ValueError:
        return
    if value < 1:
        raise BadInput(
            "NUMBA_NUM_THREADS",
            "",
            f"must be an integer >= 1, the most threads the kernels may use (got {text!r}); "
            "unset it to use the cores of this process's CPU affinity mask",
        )


def _main(argv: list[str] | None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and all("=" in text for text in getattr(args, "overrides", [])):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    # else ``--set mesh.nx 64``: the case loader refuses the "--set mesh.nx" in one line
    try:
        from spraysolver.case.errors import BadInput

        if args.verb not in ("validate", "example"):  # these need no kernel
            _check_numba_threads()
            startup.stage("imports")
            import spraysolver.case.build  # noqa: F401 - imports numba and llvmlite
    except BadInput as err:
        print(f"spraysolver: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (ImportError, OSError, MemoryError) as err:
        if startup.received() is not None:  # the signal broke the import, not the memory
            raise startup.StartupSignal(startup.received()) from None
        reason = f"{type(err).__name__}: {err}".split(". ")[0]
        print(
            f"spraysolver: error: cannot load the numerical kernels (numba/llvmlite: "
            f"{reason}); under a memory limit (ulimit -v) it needs about 600 MB",
            file=sys.stderr,
        )
        return EXIT_BAD_INPUT
    handlers = {
        "run": _run,
        "validate": _validate,
        "bench": _bench,
        "campaign": _campaign,
        "example": _example,
    }
    try:
        return handlers[args.verb](args)
    except BadInput as err:
        print(f"spraysolver: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except MemoryError:
        print(
            "spraysolver: out of memory (see ulimit -v and the machine's memory)", file=sys.stderr
        )
        return EXIT_FAILED
