"""Generate ``docs/campaign-reference.md`` from the campaign schema.

    python -m spraysolver.campaign.docs                                    # print it
    python -m spraysolver.campaign.docs --path docs/campaign-reference.md  # (re)write a file
    python -m spraysolver.campaign.docs --check                            # exit 1 if stale

The key tables come from the pydantic models of ``spraysolver.campaign.schema`` through the
same helpers as the case reference (``spraysolver.case.docs``), so the words match the error
messages; a test compares the committed file with ``generate()``.
"""

from __future__ import annotations

from spraysolver.campaign.schema import (
    RULES,
    SET_ALLOWED,
    THREADS_ALLOWED,
    Campaign,
    Metric,
    ParcelRule,
    Reference,
)
from spraysolver.case.docs import key_table, model_doc, reference_main

DOC_NAME = "campaign-reference.md"

INTRO = """\
# Campaign file reference

<!-- Generated from spraysolver/campaign/schema.py by `python -m spraysolver.campaign.docs
--path FILE`; do not edit. -->

A campaign refines one case under several parcel-scaling rules, with an ensemble of seeds
per rule and level, and measures the error against a finer, better-sampled reference
(docs/theory.md). It is a [TOML](https://toml.io) file:

    spraysolver campaign run CAMPAIGN.toml [--out DIR] [--workers N] [--threads N|auto]
                             [--scheduler ADDRESS | --local-cluster]
    spraysolver campaign report DIR [--deterministic-order Q] [--half-width W]
    spraysolver campaign plan DIR --order P [--target-error E] [--at-nx NX] [--levels NX ...]

The file is checked like a case file before anything runs: unknown keys, wrong types and
out-of-range values, and every case the campaign implies (each rule at each level, and
the reference) is validated, so a campaign that would fail on bad input exits with
status 2 and one line naming the file, the dotted key and what is allowed, for example

    spraysolver: error: study/campaign.toml: reference.nx: must be an integer multiple of \
every level for exact cell averaging (1000 / 64 = 15.625)

## What runs, and where

Each run is the base case with, in this order, the campaign's `set`, the rule's
`[parcels]` keys and `set`, `mesh.nx` = the level (in 2D `mesh.ny` scaled by the same
factor) and `seed`. Runs go to `DIR/runs/<rule>/nx<NX>/seed<S>/` and the reference runs to
`DIR/reference/<name>/nx<NX>/seed<S>/` (`DIR` defaults to `output/` next to the campaign
file); each holds the usual `fields.nc` and `run.json`. Each run is a pure function of its
case and seed, so the results are bit-identical whatever executor and worker count.

- **Executors.** `--workers N` runs at a time, by default the cores the process may use
  (its CPU affinity mask, at most `NUMBA_NUM_THREADS`; with a fixed number of threads per
  run, those cores over the threads; on a machine shared with others, give a smaller `N`).
  With one worker the runs go in this process, one after the other; with more, a process
  pool of `N` `spawn` worker processes that die with the campaign process (even on
  `kill -9`). `--local-cluster` runs on a `dask.distributed` LocalCluster of `N`
  single-threaded workers, `--scheduler tcp://host:8786` on an existing dask cluster whose
  workers see the same file system. `DIR` is locked while the campaign runs: a second
  campaign or `spraysolver run` there is refused (exit status 2).
- **Order.** Before anything runs, each pending run's cost is estimated from its case: the
  steps (`time.end` over the fixed `time.dt` or the CFL step of the initial gas state),
  the cells and the parcels in flight (the parcel rule's number for every cloud, an
  injector's as it releases them), at seconds per step, cell-step and parcel-step fitted
  to the campaign's runs completed before (as `campaign plan` does), or at default
  figures before any. The runs start most expensive first (longest processing time), with
  every executor (dask is given them in that order, with decreasing priority).
- **Threads.** `threads` (below) or `--threads` sets the threads of each run's kernels.
  `"auto"` (the default) gives a run about to start `ceil(C e / R - 0.15)` threads, `C` the
  usable cores, `e` its estimated time and `R` that of every run not yet finished, at least
  one and at most the cores the running runs leave free: a run that would hold up the end of
  the campaign on one thread gets more, the tail of small runs one each. A run that takes
  the last idle worker (so, with one worker, every run), or is the last run, gets every free
  core. The threads of the running runs never exceed the usable cores (or `--workers`, if
  larger); a run waits for cores to free up. On dask, `"auto"` means one thread per run. A
  number gives every run that many threads. The threads are not part of a run's case: a
  campaign run again with other threads or workers skips the completed runs, and the
  results are the same bit for bit.
- **Resuming.** A run whose `run.json` says `completed` and whose `fields.nc` opens and holds
  the case the campaign asks for (its `case_toml` attribute) is not run again: a killed
  campaign resumes, and an edited campaign reruns exactly the runs it changed.
- **Interrupting.** Ctrl-C (SIGINT) or SIGTERM stops the campaign with every executor: the
  running runs checkpoint and stop, no new run starts, and the exit status is 130 or 143;
  completed runs stay valid and the same command continues.
- **Failures.** A failed run is recorded (its `run.json` says `failed` with the reason, and
  `campaign.nc` lists it in `failed_runs`); the other runs go on, and the exit status is 1
  at the end. Its metrics are NaN. A pool worker that dies (killed by the OS or a user)
  costs only the run it was running one of its 3 attempts. A metric that is NaN in every
  completed run is reported by `campaign run` (a warning) and refused by `campaign report`.
- **Progress.** A bar on an interactive terminal, else a first line with the number of
  runs and one line per finished run; both show the runs done of the total (from the
  start) and the estimated time left (the estimates of the runs not
  finished over the runs at a time, corrected by the measured wall times of the finished
  ones).

## What `campaign.nc` holds

Dimensions `rule`, `nx`, `seed`; coordinate `dx(nx)` (m). For each metric `M`:
`M(rule, nx, seed)` the error norm of each run against the reference; `M_bias(rule, nx)`
the norm of (ensemble mean - reference); `M_cell_std(rule, nx)` the norm of the per-cell
standard deviation over seeds; `M_functional(rule, nx, seed)` the domain (or time) mean
of the field (series), and `M_reference_functional`. Per run `completed`, `steps`,
`n_parcels_end`; per rule `exponent_b`, per rule and level `planned` and
`n_parcels_target`; per level `n_cells`. Attributes say the norm, its definition, the
restriction and which reference runs were averaged.

- **Reference.** The mean of the reference seeds' fields, restricted to each level by exact
  cell averaging (the reference `nx` must be an integer multiple of every level; other
  ratios are refused). Its own noise is that of `reference.seeds` runs at `reference.nx`
  cells: it enters every bias, so give the reference many parcels (a high exponent) and
  seeds. At `nx = nx_ref` rules that differ only in their exponent ask for the same
  parcels, so their runs of a seed are the same run (common random numbers).
- **Norms.** Volume averages in the field's units: `L1 = sum |e| dV / V`,
  `L2 = sqrt(sum e^2 dV / V)`, `Linf = max |e|`; for a series the same over the common
  output times.

## `campaign report` and `campaign plan`

`report` runs `spraysolver.analysis.convergence` (which reads `campaign.nc` only): per rule and
level the mean error with its 95 % interval (`mean -+ t(n-1) s / sqrt(n)`), bias, spread
over seeds and per-cell spread; the observed order (least squares on log-log) and the
spread order, each with a 95 % studentized jackknife interval over seeds (the seeds are
the only independent samples, however correlated the cells of one run are; the levels'
variances combine with Welch-Satterthwaite degrees of freedom); the fit
`E^2 = A dx^(2q) + B dx^(1+b)` split into a deterministic and a statistical part;
Richardson extrapolation and the GCI (Roache 1998) of the ensemble-mean functional on the
three finest levels where they converge monotonically. Replicated synthetic campaigns put
the intervals' coverage at 0.94-0.96 for 4, 8 and 16 seeds. `--half-width W` adds, per
rule, the seeds per level each order's interval needs to be `+-W`. The theory column is
the order the rule is built for: a `target-order` or `adaptive` rule's `order`, a `power`
rule's `expected_order` (which `plan` writes), else the paper's `(1+b)/2`, capped at `q`;
the report says which. It prints the table and writes `DIR/convergence.nc`,
`DIR/convergence.csv` and `DIR/convergence_<metric>.png` (with the theoretical slopes).

An **adaptive** rule (`rule = "adaptive"`, `order = P` or `error = E`, `metric = "NAME"`,
`n_ref`, `nx_ref`) decides its parcels level by level. Its levels run one after the
other: the first gets `n_ref` parcels per source at `nx_ref`'s parcels per cell; when all
seeds of a level have completed, the campaign measures the spread of `metric` there,
refits `sigma^2 = C dx^alpha / ppc` to the rule's own levels measured so far (`alpha = 1`
assumed while only one is; along one rule's levels `gamma` below cannot be told from
`alpha`, and the effective `alpha` is what the next level on the same line needs), and
gives the next level the parcels that keep the least-squares spread order at `P` (or that
reach the spread `E` at the finest level). With `pilot = "NAME"`, a non-adaptive rule run
on all of its levels (a cheap `fixed-per-cell` rule), the next level is predicted from the
pilot's own step to that mesh instead of the fit, `sigma' = sigma (sigma_p'/sigma_p)
(ppc_p'/ppc_p)^(1/2) (ppc/ppc')^(1/2)`: a spread law that changes between the last measured
mesh and the next is then seen before the parcels are chosen (the fit cannot see it), at the
price of the pilot's scatter in each decision. It prints its plan and each
decision; `campaign.nc` records the parcels of every level (`n_parcels_target`) and the `b`
they amount to. The decisions depend on the run files
only, so a resumed campaign decides the same on any executor and reuses what completed.
The other rules run alongside the first level. A level whose spread is round-off against
the metric's mean (a case that samples nothing, so every seed gives the same fields) stops
the rule with a note: no parcel number steers it.

`plan` fits the spread model `sigma^2 = C dx^alpha / ppc^gamma` to the measured per-cell
spread of the finest three levels of the rules named by `--fit` (default: all; leave out
rules of another sampling, whose spread follows another law). Coarser levels are left out, and
the fit says how many: the law bends under refinement (on the 1D injected spray `alpha` rises
from 0.07-0.36 on 16-64 cells to 0.69-0.89 on 64-256), and they would pull the prediction of
the next level towards the coarse meshes' law. `gamma = 1` is the variance of a mean
of independent parcels; `alpha = 1` is the transient regime of the paper, where the parcels
cross many cells relative to the gas during their life and the noise of successive steps
averages out; `alpha = 0` is a spray that moves with the gas, whose noise does not average
in time, and a negative `alpha` one whose noise grows under refinement. Both are fitted by
least squares on `log sigma^2`; what the pilot cannot determine is assumed and said in a
warning: `gamma = 1` when the fitted rules' levels lie on one line `ppc ∝ dx^-b` (a single
`power` rule) or when the fitted `gamma` is not positive beyond two standard errors, and
`alpha = 1` with a single cell size. For a target order `p` (and a target spread at one
level, by default the one measured at the finest level of `--rule`) it prints for each
level the planned spread with its 95 % prediction band (Student's t on the fit's residual
variance, or on the measured spreads' own variance over the seeds, their jackknife, where
that is larger: a fit of few levels can lie closer to a line than its seeds allow; none when
neither is known), the parcels per cell, the total parcels and the
wall time per run, and the `[parcels]` rule that gives them (`power` with `b = (2p - alpha)
/ gamma`, and `expected_order = p`); a level that would get fewer than one
parcel per cell is named in a warning. The wall time comes from seconds per step, per
cell-step and per parcel-step fitted by non-negative least squares to the runs' `run.json` (`steps`,
`cell_steps`, `parcel_steps`, and `wall_time_s` less `startup_s`, the compilation and
first output, which are added back once per run). A level whose time the pilot cannot
determine (its runs too small for the parcels' cost to show, or a single rule that moves
cells and parcels in proportion) is marked `(?)` with a warning saying why, never given a
cost of zero.

## Example

A five-level study of the four named rules on `cases/evaporating-cloud-1d` (the file in a
directory next to the case). The reference is sampled on a lattice, so its own parcel
noise is far below that of any level. The `b3` rule multiplies the parcels per cell by 8
per level, so it stops at 128 cells: on the 2-core development VM (about 0.21 us per
parcel-step on one core) its 256-cell level alone would cost about 310 s of one core per
seed (1.5e9 parcel-steps), while the whole study below takes about 220 s of one core.
Check the cost with `campaign plan` after a small pilot.

```toml
description = "Parcel-scaling rules on the evaporating cloud"
case = "../evaporating-cloud-1d"
levels = [16, 32, 64, 128, 256]
seeds = 8
set = { "time.end" = 2.0e-4, "output.interval" = 5.0e-5 }

[[rule]]
name = "fixed-total"
rule = "fixed-total"
n_ref = 1024
nx_ref = 16

[[rule]]
name = "b0"
rule = "fixed-per-cell"
n_ref = 64
nx_ref = 16

[[rule]]
name = "b1"
rule = "power"
exponent = 1.0
n_ref = 64
nx_ref = 16

[[rule]]
name = "b3"
rule = "target-order"
order = 2.0
n_ref = 16
nx_ref = 16
levels = [16, 32, 64, 128]

[reference]
nx = 512
rule = "power"
exponent = 1.0
n_ref = 64
nx_ref = 16
seeds = 1
sampling = "lattice"

[[metric]]
name = "Yv_L2"
field = "Y_vapor"
norm = "L2"

[[metric]]
name = "T_L1"
field = "T"
norm = "L1"
time = 1.0e-4
```
"""

SECTIONS = (
    (Campaign, "## Top level"),
    (ParcelRule, "## `[[rule]]`"),
    (Reference, "## `[reference]`"),
    (Metric, "## `[[metric]]`"),
)


def generate() -> str:
    """The whole text of ``docs/campaign-reference.md``."""
    parts = [INTRO.rstrip()]
    for model, heading in SECTIONS:
        rows = [
            row.replace("dict[str, typing.Any]", SET_ALLOWED).replace("typing.Any", THREADS_ALLOWED)
            for row in key_table(model)
        ]
        parts.append("\n".join([heading, "", model_doc(model), "", *rows]))
    rules = "\n".join(f"- {rule}" for rule in RULES)
    parts.append(f"## Rules that involve several keys\n\n{rules}")
    return "\n\n".join(parts) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print, write or check the campaign reference (``case.docs.reference_main``)."""
    return reference_main("python -m spraysolver.campaign.docs", DOC_NAME, generate(), argv)


if __name__ == "__main__":
    raise SystemExit(main())
