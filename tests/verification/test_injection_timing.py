"""Time order of an injected spray at a fixed mesh: parcels enter when they are due.

``cases/injected-spray-1d`` on 16 cells with ``lattice`` parcels (no randomness), the
injection starting at 20 us so that release times fall inside steps, run at acoustic CFL
0.5, 0.25 and 0.125 on the same mesh. The L2 norms of the successive differences of the gas
``Y_vapor``, ``T`` and ``u`` at the end give the time order ``log2(D1 / D2)``.

Each parcel due at ``t_k`` inside a step is advanced by the rest of the step only
(``Spray.inject``, ``coupling.parcel_step``). When every parcel instead entered at the start
of its step, the differences fell at first order (measured 1.04, 1.03, 1.08 for ``Y_vapor``,
``T``, ``u`` on 32 cells with linear deposition).

Two properties of the numerics also show at a fixed mesh, and the first test removes them:

* the ``nearest`` kernel is discontinuous: the step in which a parcel crosses a cell face puts
  all of that step's exchange in one cell, a misplacement of ``O(dt)`` with a sign that
  differs from crossing to crossing, so its sum over the ``~N`` crossings is ``O(dt /
  sqrt(N))`` (the second test checks the ``N^-1/2``). ``linear`` deposition is continuous;
* the MC limiter switches on the cell-scale structure the parcels deposit: with
  ``reconstruction = "mc"`` the ``u`` order was 0.76-1.83 depending on the steps and the
  parcels, against 2.0 for the smooth density wave (no spray) with the same limiter, so the
  first test uses the unlimited first-order reconstruction, whose operator is smooth.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from helpers import CASES

from spraysolver.case.load import load_case
from spraysolver.simulation import Simulation

START = 2.0e-5  # s: first release inside a step, not at t = 0
END = 5.0e-4  # s: halfway through the injection, the vapour and the slip well developed


def injected_case_dir(tmp: Path) -> Path:
    """``cases/injected-spray-1d`` with its injection running from ``START`` to 1 ms."""
    text = (CASES / "injected-spray-1d" / "case.toml").read_text()
    text = text.replace("duration = 1.0e-3", f"start = {START}\nduration = {1e-3 - START}")
    assert f"start = {START}" in text
    out = tmp / "injected-spray-1d"
    out.mkdir()
    (out / "case.toml").write_text(text)
    return out


def solution(case_dir: Path, cfl: float, *overrides: str) -> dict[str, np.ndarray]:
    """Gas ``Y_vapor``, ``T`` (K) and ``u`` (m s-1) at ``END`` on 16 cells."""
    case = load_case(
        case_dir,
        [
            "mesh.nx=16",
            f"time.end={END}",
            f"time.cfl={cfl}",
            'parcels.sampling="lattice"',
            'parcels.rule="fixed-total"',
            *overrides,
        ],
    )
    sim = Simulation(case)
    sim.advance_to(END)
    W = sim.gas.interior(sim.gas.update_primitives())[:, 0]
    thermo = sim.gas.thermo
    T = W[3] / (W[0] * ((1.0 - W[4]) * thermo[0] + W[4] * thermo[2]))
    return {"Y_vapor": W[4], "T": T, "u": W[1]}


def differences(runs: list[dict[str, np.ndarray]]) -> dict[str, list[float]]:
    """L2 norms of the successive differences of each field."""
    return {
        name: [
            float(np.sqrt(np.mean((a[name] - b[name]) ** 2)))
            for a, b in zip(runs[:-1], runs[1:], strict=True)
        ]
        for name in runs[0]
    }


def test_injected_spray_is_second_order_in_time(tmp_path):
    case_dir = injected_case_dir(tmp_path)
    over = ("parcels.n_ref=1024", 'coupling.deposition="linear"',
            'gas.reconstruction="first-order"')  # fmt: skip
    runs = [solution(case_dir, cfl, *over) for cfl in (0.5, 0.25, 0.125)]
    found = {k: math.log2(d[0] / d[1]) for k, d in differences(runs).items()}
    # measured 1.98 (Y_vapor), 2.03 (T), 2.02 (u); the release at the start of the step
    # gave about 1.0 for all three: 1.8 separates them with room for the last digit
    assert min(found.values()) >= 1.8, found


def test_nearest_kernel_time_error_falls_with_the_parcel_number(tmp_path):
    """With ``nearest`` deposition the CFL 0.25 -> 0.125 difference is the crossing error of
    the module docstring: four times the parcels halve it (measured 1.95 for ``Y_vapor`` and
    2.0 for ``T``). A first-order error of the release or of the scheme would not depend on
    the parcel number (ratio 1)."""
    case_dir = injected_case_dir(tmp_path)
    ratio = {}
    for n in (1024, 4096):
        runs = [
            solution(case_dir, cfl, f"parcels.n_ref={n}", 'gas.reconstruction="first-order"')
            for cfl in (0.25, 0.125)
        ]
        ratio[n] = differences(runs)
    for name in ("Y_vapor", "T"):
        fall = ratio[1024][name][0] / ratio[4096][name][0]
        # between a parcel-number-free error (1) and N^-1/2 (2), nearer the latter
        assert fall >= 1.6, (name, fall)
