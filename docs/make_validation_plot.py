"""Draw ``docs/images/validation-d2.png``: the single-droplet d^2(t) of the product's droplet
model against the experimental data in ``tests/data`` (the runs of
``tests/verification/test_validation_experiments.py``, which also holds the figures' sources).

    python docs/make_validation_plot.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from test_validation_experiments import AIR, FUELS, NITROGEN, evolve, load  # noqa: E402


def main() -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    ax = axes[0]
    data = load("nomura1996_n-heptane_741K_0.1MPa.csv")
    d0 = 0.70e-3
    t, y = evolve(FUELS["n-heptane"], NITROGEN, d0, 298.0, 741.0, 1.0e5, dt=1e-3)
    ax.plot(data[:, 0], data[:, 1], "ko", label="Nomura et al. 1996 (741 K, 0.1 MPa)")
    ax.plot(t / (d0 * 1e3) ** 2, y, "C0-", label="spraysolver (Spalding, film mixture rules)")
    ax.set_xlabel("t / d0^2 (s mm-2)")
    ax.set_ylabel("(d / d0)^2")
    ax.set_title("n-heptane in N2, d0 = 0.70 mm")
    ax.legend(fontsize=8)
    ax = axes[1]
    for fuel, name, d0, T0, colour in (
        ("n-heptane", "fds_kolaitis_n-heptane_367K.csv", 1.159e-3, 322.15, "C1"),
        ("n-decane", "fds_kolaitis_n-decane_367K.csv", 1.137e-3, 346.95, "C2"),
    ):
        data = load(name)
        t, y = evolve(FUELS[fuel], AIR, d0, T0, 367.15, 101325.0, dt=0.02)
        ax.plot(data[:, 0], data[:, 1], "o", color=colour, label=f"{fuel}, FDS set")
        ax.plot(t, y * (d0 * 1e3) ** 2, "-", color=colour, label=f"{fuel}, spraysolver")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("d^2 (mm2)")
    ax.set_title("still air at 367 K, 0.1 MPa")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = ROOT / "docs" / "images" / "validation-d2.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
