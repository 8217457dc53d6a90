"""The adaptive rule's decisions on a synthetic spread law, with no solver run.

The synthetic spread of a level with ``ppc`` parcels per cell is ``sigma = sqrt(C dx^alpha
ppc^-gamma) (1 + eps z)``: a known law plus the scatter of a spread measured over a few seeds
(``eps = 0.1`` is about 8 seeds). ``campaign.adaptive.decide`` is run level by level as the
campaign runs it, and the spread order it reaches is the least-squares slope over the levels.
"""

from __future__ import annotations

import numpy as np
import pytest

from spraysolver.campaign.adaptive import Measured, decide

NX = [16, 32, 64, 128]


def achieved(alpha: float, gamma: float, order: float, eps: float, rng) -> tuple[float, float]:
    """The spread order an adaptive campaign reaches on the law, and its b (ppc ~ dx^-b)."""
    dx = 1.0 / np.array(NX, float)
    ppc = 4.0
    measured = []
    for k, h in enumerate(dx):
        sigma = np.sqrt(2e-3 * h**alpha * ppc**-gamma) * (1 + eps * rng.standard_normal())
        measured.append(Measured(h, ppc, sigma))
        if k + 1 < len(dx):
            ppc = decide(measured, order, list(dx), steer=True).ppc
    x = np.log(dx)
    slope = np.polyfit(x, np.log([m.sigma for m in measured]), 1)[0]
    b = -np.polyfit(x, np.log([m.ppc for m in measured]), 1)[0]
    return slope, b


@pytest.mark.parametrize("alpha", [-0.2, 0.0, 0.6, 1.0])
@pytest.mark.parametrize("order", [1.0, 2.0])
def test_noise_free_law_reaches_the_target_order_exactly(alpha, order):
    # with gamma = 1 the model is the law: the second level misses the line when alpha is
    # not the assumed 1, the fit from two levels is then exact, and the last two levels are
    # aimed off the line to make up for it: the least-squares slope is the target to
    # round-off
    slope, b = achieved(alpha, 1.0, order, 0.0, np.random.default_rng(0))
    assert slope == pytest.approx(order, abs=1e-9)
    # and the parcels grow about like b = 2p - alpha (the first step assumes alpha = 1)
    assert b == pytest.approx(2 * order - alpha, abs=0.5 * abs(1 - alpha) + 1e-9)


def oracle(alpha: float, gamma: float, order: float, eps: float, rng) -> float:
    """The spread order of the fixed rule a user who knew the law would choose,
    ``ppc ~ dx^-(2p - alpha)/gamma``: what the scatter alone leaves."""
    dx = 1.0 / np.array(NX, float)
    ppc = 4.0 * (dx / dx[0]) ** (-(2 * order - alpha) / gamma)
    sigma = np.sqrt(2e-3 * dx**alpha * ppc**-gamma) * (1 + eps * rng.standard_normal(len(NX)))
    return np.polyfit(np.log(dx), np.log(sigma), 1)[0]


@pytest.mark.parametrize("alpha", [-0.2, 0.6])
@pytest.mark.parametrize("gamma", [1.0, 0.8])
def test_measured_spreads_reach_the_order_within_a_tenth(alpha, gamma):
    # a ppc exponent the model assumes to be 1 (0.8: the spread falls more slowly than
    # ppc^-1/2, as in the 2D injected spray) and alpha unknown to the rule.
    rng = np.random.default_rng(int(10 * (alpha + 1) + 100 * gamma))
    # 5 % scatter per level (about 16 seeds of a 1D spread): within +-0.1 of the target in
    # at least 90 % of 400 campaigns (measured 0.93-0.98; binomial sd 1.5 %)
    slopes = np.array([achieved(alpha, gamma, 1.0, 0.05, rng)[0] for _ in range(400)])
    assert np.mean(np.abs(slopes - 1.0) <= 0.1) >= 0.9
    # 10 % scatter: the scatter alone puts a rule that knew alpha and gamma within +-0.1 in
    # only 89 % of campaigns (slope sd 0.065); the adaptive rule's rms miss stays within
    # 1.5x that floor (measured 1.32-1.45x; 400 campaigns give each rms to 3.5 %)
    slopes = np.array([achieved(alpha, gamma, 1.0, 0.1, rng)[0] for _ in range(400)])
    floor = np.array([oracle(alpha, gamma, 1.0, 0.1, rng) for _ in range(400)])
    assert np.sqrt(np.mean((slopes - 1) ** 2)) <= 1.5 * np.sqrt(np.mean((floor - 1) ** 2))
