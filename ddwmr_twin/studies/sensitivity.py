"""Which uncertain parameters drive a study's outcome: rank correlations with p-values, and
no ranking at all below the sample count that can support one.

For each output (an RRMSE axis, or a step figure) and each parameter that varied, Spearman's
ρ between the parameter's factor and the output across the finished samples
(``scipy.stats.spearmanr``), with a two-sided permutation p-value and the Bonferroni
adjustment over the P parameters tested (a ranking of P parameters is P tests). The
t approximation behind ``spearmanr``'s own p-value is only accurate for hundreds of samples
(its documentation says so and points to a permutation test). The permutation test is the
one of ``scipy.stats.permutation_test(permutation_type="pairings")``: the output's ranks are
shuffled :data:`N_RESAMPLES` times (seeded) and p = (1 + #{|ρ*| ≥ |ρ|}) / (1 + N_RESAMPLES)
(Phipson & Smyth 2010); here one set of shuffles serves all P parameters as one matrix
product, 60 times faster than P calls of ``permutation_test`` (Bonferroni holds whatever the
dependence between the P tests).

**Minimum sample count.** A ranking is shown only from N_min samples on, the number needed to
detect a rank correlation of |ρ| = :data:`MIN_EFFECT_RHO` (half the rank variance explained
… a strong effect) with power :data:`POWER` at the adjusted level α / P, by the Fisher-z
approximation for Spearman's ρ (variance 1.06 / (N − 3), Fieller, Hartley & Pearson 1957)::

    N_min = 3 + 1.06 · ((z(1 − α / 2P) + z(power)) / atanh(ρ_min))²

For the paper's 16 dimensions (8 parameters per side) that is 54 samples; for 8 it is 48.
Below it, even a strong driver would be missed more often than one time in five, and what
tops the list is mostly noise: with 8 samples of 16 unrelated parameters the largest |ρ| is
0.74 in the median (200 simulated null studies).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

__all__ = ["ALPHA", "POWER", "MIN_EFFECT_RHO", "N_RESAMPLES", "min_samples",
           "rank_correlations"]

ALPHA = 0.05
"""Family-wise significance level of a ranking (Bonferroni over its parameters)."""
POWER = 0.8
"""Power the minimum sample count gives for an effect of :data:`MIN_EFFECT_RHO`."""
MIN_EFFECT_RHO = 0.5
"""Rank correlation a ranking must be able to detect [-]."""
N_RESAMPLES = 9999
"""Permutations of each p-value (its resolution is 1 / (N_RESAMPLES + 1))."""


def min_samples(parameters: int) -> int:
    """N_min of the module docstring for ``parameters`` tests (at least 1)."""
    m = max(1, int(parameters))
    z = stats.norm.ppf(1.0 - ALPHA / (2.0 * m)) + stats.norm.ppf(POWER)
    return math.ceil(3.0 + 1.06 * (z / math.atanh(MIN_EFFECT_RHO)) ** 2)


def rank_correlations(names: Sequence[str], factors: np.ndarray, values: np.ndarray, *,
                      seed: int = 0) -> dict[str, Any]:
    """Spearman ρ of each factor column with ``values`` across samples.

    Args:
        names: the P parameter names (columns of ``factors``).
        factors: the samples' factors, shape (N, P).
        values: the output per sample, shape (N,) (non-finite entries are left out).
        seed: seed of the permutations (same inputs, same p-values).

    Returns:
        ``{"samples", "parameters", "min_samples", "ranked", "note", "rows"}``: ``rows`` (only
        when ``ranked``) are ``{"parameter", "rho", "p_value", "p_adjusted", "significant"}``
        for every parameter that varied, strongest |ρ| first; ``p_adjusted`` = min(1, P·p),
        ``significant`` = ``p_adjusted < ALPHA``.
    """
    values = np.asarray(values, float)
    ok = np.isfinite(values)
    y = values[ok]
    f = np.asarray(factors, float)[ok]
    varied = [j for j in range(f.shape[1]) if f.shape[0] and np.ptp(f[:, j]) > 0.0]
    p = len(varied)
    need = min_samples(p)
    out: dict[str, Any] = {"samples": int(y.size), "parameters": p, "min_samples": need,
                           "ranked": False, "rows": []}
    if p == 0:
        out["note"] = "no parameter varied"
        return out
    if y.size < need:
        out["note"] = (f"held back: {y.size} samples < {need}, the count that detects "
                       f"|ρ| ≥ {MIN_EFFECT_RHO:g} with {POWER:.0%} power at the "
                       f"Bonferroni-adjusted {ALPHA:g} level over {p} parameters")
        return out
    if np.ptp(y) == 0.0:
        out["note"] = "the output did not vary across the samples"
        return out
    xr = stats.rankdata(f[:, varied], axis=0)
    xc = (xr - xr.mean(axis=0)) / np.linalg.norm(xr - xr.mean(axis=0), axis=0)
    yr = stats.rankdata(y)
    yc = (yr - yr.mean()) / np.linalg.norm(yr - yr.mean())
    rng = np.random.default_rng(seed)
    shuffled = rng.permuted(np.tile(yc, (N_RESAMPLES, 1)), axis=1)          # (R, N)
    null = np.abs(shuffled @ xc)                                             # (R, P)
    rows = []
    for col, j in enumerate(varied):
        rho = float(stats.spearmanr(f[:, j], y).statistic)
        exceed = int(np.count_nonzero(null[:, col] >= abs(rho) * (1.0 - 1e-12)))
        pv = (1.0 + exceed) / (1.0 + N_RESAMPLES)
        padj = min(1.0, p * pv)
        rows.append({"parameter": names[j], "rho": rho, "p_value": pv, "p_adjusted": padj,
                     "significant": padj < ALPHA})
    rows.sort(key=lambda r: -abs(r["rho"]))
    out.update(ranked=True, rows=rows,
               note=f"{sum(r['significant'] for r in rows)} of {p} parameters significant "
                    f"(Bonferroni-adjusted p < {ALPHA:g})")
    return out
