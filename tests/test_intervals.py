"""The sandwich covariance's long-run sum: its filtered form is the Bartlett-weighted sum over
lags of the score autocovariances, term for term (the definition, written out)."""

from __future__ import annotations

import numpy as np
import pytest

from ddwmr_twin.calibration.intervals import _long_run, sandwich_covariance


def _by_lags(scores: np.ndarray, lag: int) -> np.ndarray:
    s = scores.T @ scores
    for k in range(1, lag + 1):
        gk = scores[k:].T @ scores[:-k]
        s += (1.0 - k / (lag + 1.0)) * (gk + gk.T)
    return s


@pytest.mark.parametrize("n, lag", [(2000, 0), (2000, 1), (2000, 37), (9, 2)])
def test_long_run_sum_is_the_bartlett_sum_over_lags(n, lag):
    """Correlated scores (a random walk plus noise): equal to 1e-13 of the largest entry
    (measured 4e-16: the same sums in another order)."""
    rng = np.random.default_rng(n + lag)
    scores = np.cumsum(rng.normal(size=(n, 5)), axis=0) * 0.05 + rng.normal(size=(n, 5))
    ref = _by_lags(scores, lag)
    got = _long_run(scores, lag)
    assert np.max(np.abs(got - ref)) <= 1e-13 * np.max(np.abs(ref))


def test_scores_sum_the_residuals_of_each_log_row():
    """Three signals per row: the covariance of the per-row scores equals the one of
    residuals summed by hand into rows (independent residuals, lag 0: (JᵀJ)⁻¹ S (JᵀJ)⁻¹)."""
    rng = np.random.default_rng(3)
    rows = np.repeat(np.arange(400), 3)
    jac = rng.normal(size=(rows.size, 2))
    resid = rng.normal(size=rows.size)
    cov, lag, _ = sandwich_covariance(jac, resid, rows, 400)
    scores = np.zeros((400, 2))
    for r, g in zip(rows, jac * resid[:, None], strict=True):
        scores[r] += g
    h = np.linalg.inv(jac.T @ jac)
    want = h @ _by_lags(scores, lag) @ h
    assert cov == pytest.approx(want, rel=1e-9)
