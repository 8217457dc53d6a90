"""The adaptive rule's decisions on a synthetic spread law, with no solver run.

The synthetic spread of a level with ``ppc`` parcels per cell is ``sigma = sqrt(C dx^alpha
ppc^-gamma) (1 + eps z)``: a known law plus the scatter of a spread measured over a few seeds
(``eps = 0.1`` is about 8 seeds). ``campaign.adaptive.decide`` is run level by level as the
campaign runs it, and the spread order it reaches is the least-squares slope over the levels.
A law whose ``alpha`` changes between two meshes (as the 1D injected spray's does, 0.15 on
16-64 cells and 0.65 on 64-128) is where the rule needs a pilot's step to the next mesh.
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


def kinked(alphas: list[float], dx: np.ndarray, ppc: float) -> np.ndarray:
    """The spread law ``sigma^2 = C(dx) / ppc`` whose local ``alpha`` from level ``k - 1`` to
    ``k`` is ``alphas[k]`` (``alphas[0]`` sets the first level)."""
    log_c = np.log(2e-3) + alphas[0] * np.log(dx[0])
    log_c = log_c + np.concatenate([[0.0], np.cumsum(np.array(alphas[1:]) * np.diff(np.log(dx)))])
    return np.sqrt(np.exp(log_c) / ppc)


def achieved_with(alphas: list[float], eps: float, rng, use_pilot: bool) -> float:
    """The spread order reached on ``kinked(alphas)``, deciding each level from the fit or
    from a fixed-per-cell pilot's step (the pilot's first level is the same runs as the
    rule's, so it shares their scatter)."""
    dx = 1.0 / np.array(NX, float)
    z_own, z_pilot = rng.standard_normal(len(NX)), rng.standard_normal(len(NX))
    z_pilot[0] = z_own[0]
    law = kinked(alphas, dx, 4.0) * (1 + eps * z_pilot)
    pilot = [Measured(h, 4.0, s) for h, s in zip(dx, law, strict=True)]
    ppc, measured = 4.0, []
    for k, h in enumerate(dx):
        sigma = kinked(alphas, dx, ppc)[k] * (1 + eps * z_own[k])
        measured.append(Measured(h, ppc, sigma))
        if k + 1 < len(dx):
            step = (pilot[k], pilot[k + 1]) if use_pilot else None
            ppc = decide(measured, 1.0, list(dx), steer=True, pilot=step).ppc
    return np.polyfit(np.log(dx), np.log([m.sigma for m in measured]), 1)[0]


JUMP = [0.15, 0.15, 0.15, 0.65]
"""The 1D injected spray's law: alpha 0.15 up to 64 cells, 0.65 from 64 to 128."""


@pytest.mark.parametrize("alphas", [JUMP, [1.0, 1.0, 1.0, 0.3], [0.6] * 4, [-0.2, 0.4, 1.0, 0.2]])
def test_a_pilots_step_reaches_the_order_exactly_on_a_law_that_changes(alphas):
    # noise-free, gamma = 1: the pilot's step is the law's, so every level lands on the
    # (unsteered) line and the order is the target to round-off
    slope = achieved_with(alphas, 0.0, np.random.default_rng(0), use_pilot=True)
    assert slope == pytest.approx(1.0, abs=1e-9)


def test_the_fit_misses_the_order_on_the_jump_and_the_pilots_step_does_not():
    # the cause of the 1D injected spray's order 1.11: without the pilot the fit of levels
    # 16-64 cannot see the jump and the finest level comes out below its aim (noise-free
    # 1.075); 7 % scatter per level is what 12 seeds gave there (jackknife 0.06-0.11)
    assert achieved_with(JUMP, 0.0, np.random.default_rng(0), use_pilot=False) > 1.05
    rng = np.random.default_rng(7)
    fit = np.array([achieved_with(JUMP, 0.07, rng, use_pilot=False) for _ in range(1000)])
    step = np.array([achieved_with(JUMP, 0.07, rng, use_pilot=True) for _ in range(1000)])
    # 1000 campaigns give each mean to +-0.004 (sd 0.06-0.09 / sqrt(1000), 2 se): the fit is
    # biased by the jump (measured 1.075), the pilot's step is not (1.003)
    assert fit.mean() > 1.05 and abs(step.mean() - 1.0) < 0.01
    # within +-0.1 of the target: measured 0.67 for the fit and 0.90 for the pilot's step
    assert np.mean(np.abs(step - 1) <= 0.1) >= 0.85 > np.mean(np.abs(fit - 1) <= 0.1)
