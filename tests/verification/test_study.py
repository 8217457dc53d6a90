"""The paper's three regimes on a reduced campaign of the real coupled solver (``-m slow``).

A reduced version of ``cases/campaigns/evaporating-cloud-1d`` (levels 16-128, 6 seeds, a
lattice reference at 256 cells, 0.2 ms of the evaporating cloud): the observed order of
the L2 error of ``Y_vapor`` per rule, from ``postprocess/convergence.py`` on the
``campaign.nc`` the runner writes. Transient theory (docs/theory.md section 1): order
``(1 + b)/2`` capped by the scheme's 2, and no convergence for a fixed total. The bands
are the issue's; the full study (5 levels, 8 seeds) measured 0.44, 0.98, 1.86 and -0.06.

The 2D initial cloud (``cases/campaigns/evaporating-cloud-2d``, levels 16^2-64^2, 4 seeds,
reference at 128^2) checks the same regimes in 2D, where a fixed total's parcels per cell
fall like ``dx^2`` and its order is ``(1 + b)/2 = -0.5``; the full study (16^2-128^2, 8
seeds) measured 0.60, 1.05, 2.00 and -0.35.

The injected spray's slip variants (``cases/campaigns/injected-spray-1d-slip``) check the
spread order on each side of the boundary between the two regimes of
``docs/convergence-study.md`` ("Injected sprays"); the full variants measured 0.07 and 0.42.
"""

from __future__ import annotations

import tomllib

import pytest
import tomli_w
import xarray as xr
from helpers import CASES

from spraysolver.analysis import convergence
from spraysolver.campaign.runner import run_campaign
from spraysolver.campaign.schema import load_campaign

STUDY = CASES / "campaigns" / "evaporating-cloud-1d"


def run_and_analyse(tmp_path, raw: dict) -> xr.Dataset:
    """Run the campaign table ``raw`` on 2 workers in ``tmp_path`` and return the observed
    orders of its ``campaign.nc`` (``spraysolver.analysis.convergence.analyse``)."""
    path = tmp_path / "campaign.toml"
    path.write_text(tomli_w.dumps(raw))
    campaign, case_dir = load_campaign(path)
    results = run_campaign(campaign, case_dir, tmp_path / "out", path.read_text(), workers=2)
    assert all(r.status == "completed" for r in results)
    with xr.open_dataset(tmp_path / "out" / "campaign.nc") as ds:
        return convergence.analyse(ds.load())


def assert_paper_bands(order: xr.DataArray) -> None:
    """The issue's bands for the paper's regime: b = 0 within 0.5 +- 0.15, b = 1 within
    1.0 +- 0.2, b = 3 at least 1.6 (wider than the 95 % intervals of the full studies, which
    the reduced ones have fewer levels and seeds to match)."""
    assert abs(float(order.sel(rule="b0")) - 0.5) <= 0.15
    assert abs(float(order.sel(rule="b1")) - 1.0) <= 0.2
    assert float(order.sel(rule="b3")) >= 1.6


def reduced_study() -> dict:
    """The shipped study with fewer levels (16-128, b = 3 to 64), 6 seeds and the
    reference at 256 cells."""
    raw = tomllib.loads((STUDY / "campaign.toml").read_text())
    raw["case"] = str(STUDY / raw["case"])
    raw["levels"], raw["seeds"] = [16, 32, 64, 128], 6
    raw["set"]["output.interval"] = 1.0e-4
    for rule in raw["rule"]:
        if "levels" in rule:
            rule["levels"] = [16, 32, 64]
    raw["reference"]["nx"] = 256
    raw["metric"] = [m for m in raw["metric"] if m["name"] == "Yv_L2"]
    return raw


@pytest.mark.slow
def test_reduced_study_shows_the_three_regimes(tmp_path):
    orders = run_and_analyse(tmp_path, reduced_study())
    order = orders["observed_order"].sel(metric="Yv_L2")
    assert_paper_bands(order)
    # a fixed total: the error does not fall under refinement (order ~0, measured -0.06)
    assert abs(float(order.sel(rule="fixed-total"))) <= 0.2


CLOUD_2D = STUDY.parent / "evaporating-cloud-2d"


def reduced_2d_study() -> dict:
    """The shipped 2D cloud study on levels 16^2-64^2 with 4 seeds and the reference at
    128^2."""
    raw = tomllib.loads((CLOUD_2D / "campaign.toml").read_text())
    raw["case"] = str(CLOUD_2D / raw["case"])
    raw["levels"], raw["seeds"] = [16, 32, 64], 4
    for rule in raw["rule"]:
        rule.pop("levels", None)
    raw["reference"]["nx"] = 128
    raw["metric"] = [m for m in raw["metric"] if m["name"] == "Yv_L2"]
    return raw


@pytest.mark.slow
def test_reduced_2d_study_shows_the_regimes(tmp_path):
    orders = run_and_analyse(tmp_path, reduced_2d_study())
    order = orders["observed_order"].sel(metric="Yv_L2")
    assert_paper_bands(order)
    # a fixed total diverges in 2D (theory -0.5); the issue asks for below 0.25
    assert float(order.sel(rule="fixed-total")) < 0.25


SLIP = STUDY.parent / "injected-spray-1d-slip"


def reduced_slip_study(variant: str) -> dict:
    """A slip variant of the injected spray (``cases/campaigns/injected-spray-1d-slip``) on
    levels 32-128 with 6 seeds and the reference at 256 cells."""
    raw = tomllib.loads((SLIP / f"{variant}.toml").read_text())
    raw["case"] = str(SLIP / raw["case"])
    raw["levels"], raw["seeds"] = [32, 64, 128], 6
    raw["reference"]["nx"] = 256
    raw["metric"] = [m for m in raw["metric"] if m["name"] == "Yv_L2"]
    return raw


@pytest.mark.slow
@pytest.mark.parametrize(
    ("variant", "spread_order"),
    [
        # no relative motion (still gas, droplets at rest): a gas element keeps the parcels
        # released into it, the variance is 1/ppc whatever dx, so b = 0 gives order b/2 = 0
        ("still-gas", 0.0),
        # 20 um droplets slip about 1 cm through the gas (5-20 cells here): each gas element
        # averages over the parcels along that path, variance dx / ppc: order (1 + b)/2
        ("large-droplets", 0.5),
    ],
)
def test_injected_spray_on_each_side_of_the_regime_boundary(tmp_path, variant, spread_order):
    orders = run_and_analyse(tmp_path, reduced_slip_study(variant))
    order = float(orders["spread_order"].sel(metric="Yv_L2", rule="b0"))
    assert abs(order - spread_order) <= 0.15, order  # the band for b = 0
