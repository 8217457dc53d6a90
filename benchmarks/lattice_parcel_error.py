"""Noise-free runs of an injected case, to separate a lattice's parcel error from the mesh's.

Each ``run`` writes the gas ``Y_vapor``, ``T`` (K) and ``u`` (m s-1) at the case's end time
of one run with ``lattice`` parcels (a fixed total of ``N`` parcels) to ``OUT/TAG_nxNX_nN.npz``;
``diff`` prints the L2 norm of the difference of two such runs, the finer one restricted to
the coarser mesh by exact cell averaging (factor 2 per refinement, or none):

    python benchmarks/lattice_parcel_error.py run OUT injected-spray-2d 64 16384 base
    python benchmarks/lattice_parcel_error.py run OUT injected-spray-2d 64 65536 base
    python benchmarks/lattice_parcel_error.py diff OUT/base_nx64_n16384.npz OUT/base_nx64_n65536.npz

Extra ``KEY=VALUE`` arguments after the tag are case overrides (``--set`` syntax). These are
the runs behind the eliminations and the orders at a million parcels of
``docs/convergence-study.md`` (injected sprays).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from spraysolver.case.load import load_case
from spraysolver.simulation import Simulation

CASES = Path(__file__).resolve().parents[1] / "cases"


def run(out: Path, name: str, nx: int, n_parcels: int, tag: str, *overrides: str) -> Path:
    """One lattice run of ``cases/NAME`` on ``nx`` (x ``nx``) cells; returns the file."""
    case = load_case(CASES / name, [f"mesh.nx={nx}"])
    mesh = [f"mesh.nx={nx}"] + ([f"mesh.ny={nx}"] if case.mesh.dim == 2 else [])
    sets = [
        *mesh,
        'parcels.sampling="lattice"',
        'parcels.rule="fixed-total"',
        f"parcels.n_ref={n_parcels}",
        *overrides,
    ]
    case = load_case(CASES / name, sets)
    sim = Simulation(case)
    sim.advance_to(case.time.end)
    W = sim.gas.interior(sim.gas.update_primitives())
    thermo = sim.gas.thermo
    T = W[3] / (W[0] * ((1.0 - W[4]) * thermo[0] + W[4] * thermo[2]))
    path = out / f"{tag}_nx{nx}_n{n_parcels}.npz"
    out.mkdir(parents=True, exist_ok=True)
    np.savez(path, Y_vapor=W[4], T=T, u=W[1])
    return path


def restrict(values: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Exact cell averages of a field on a mesh ``2^k`` times coarser in each direction."""
    (ny, nx), (fy, fx) = shape, values.shape
    return values.reshape(ny, fy // ny, nx, fx // nx).mean(axis=(1, 3))


def diff(coarse: Path, fine: Path) -> dict[str, float]:
    """L2 norm of ``coarse - restrict(fine)`` per field."""
    a, b = np.load(coarse), np.load(fine)
    return {k: float(np.sqrt(np.mean((a[k] - restrict(b[k], a[k].shape)) ** 2))) for k in a}


if __name__ == "__main__":
    verb, *args = sys.argv[1:] or ["help"]
    if verb == "run" and len(args) >= 5:
        out, name, nx, n, tag, *overrides = args
        print(run(Path(out), name, int(nx), int(n), tag, *overrides))
    elif verb == "diff" and len(args) == 2:
        print({k: f"{v:.3e}" for k, v in diff(Path(args[0]), Path(args[1])).items()})
    else:
        sys.exit(__doc__)
