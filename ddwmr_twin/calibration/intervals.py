"""Uncertainty of a least-squares fit from its Jacobian, robust to correlated residuals.

The textbook covariance s²(JᵀJ)⁻¹ assumes independent residuals. A log's are not: encoder
speeds are count differences (neighbouring errors anti-correlated), pose fixes are held,
and any mismatch of the model is slow. So the covariance is the sandwich
(JᵀJ)⁻¹ S (JᵀJ)⁻¹ with S the long-run covariance of the per-sample scores
g_k = Σ_signals J_kᵀ r_k, estimated with the Bartlett kernel (Newey & West 1987) and the
bandwidth of Andrews (1991, AR(1) plug-in, the largest over the parameters). For
independent residuals of the right scale it reduces to (JᵀJ)⁻¹.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["sandwich_covariance", "andrews_bandwidth", "Z95", "UNSEEN_REL", "NULL_REL"]

Z95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""
UNSEEN_REL = 1e-6
"""A parameter whose doubling (a unit change of the fit's relative parameter) moves the
signals by less than this fraction of their RMS (RMS over the log): the log does not see
it (finite differences are good to about 1e-8)."""
NULL_REL = 1e-7
"""A singular value of the column-normalised Jacobian below this fraction of the largest:
the log does not see that combination of parameters."""


def andrews_bandwidth(scores: np.ndarray) -> int:
    """Bartlett-kernel bandwidth [samples] for the score series (N, p): the largest over the
    columns of 1.1447 (α N)^(1/3), α = 4ρ²/((1 − ρ)²(1 + ρ)²) from an AR(1) fit of the column
    (Andrews 1991, eq. 6.4, one column at a time: a parameter seen mostly through a slow
    residual, such as the pose's, gets the bandwidth it needs). At most N/4."""
    n = scores.shape[0]
    best = 0.0
    for col in scores.T:
        x0, x1 = col[:-1], col[1:]
        ss = float(x0 @ x0)
        if ss <= 0.0:
            continue
        rho = min(max(float(x0 @ x1) / ss, -0.97), 0.97)
        alpha = 4.0 * rho**2 / ((1.0 - rho) ** 2 * (1.0 + rho) ** 2)
        best = max(best, 1.1447 * (alpha * n) ** (1.0 / 3.0))
    return int(min(math.floor(best), n // 4))


def _long_run(scores: np.ndarray, lag: int) -> np.ndarray:
    """Σ_{|k| ≤ lag} (1 − |k|/(lag + 1)) Σ_t g_{t+k} g_tᵀ of the scores (N, p): each column
    filtered with the Bartlett weights (zeros beyond the ends), then one product: exactly the
    sum over lags, in O(N·p·lag) instead of O(N·p²·lag)."""
    if lag == 0 or scores.shape[1] == 0:
        return scores.T @ scores
    k = np.arange(-lag, lag + 1)
    weights = 1.0 - np.abs(k) / (lag + 1.0)
    n = scores.shape[0]
    filtered = np.column_stack([np.convolve(col, weights)[lag:lag + n] for col in scores.T])
    s = filtered.T @ scores
    return 0.5 * (s + s.T)


def sandwich_covariance(jac: np.ndarray, resid: np.ndarray, rows: np.ndarray,
                        n_rows: int, *, design: np.ndarray | None = None
                        ) -> tuple[np.ndarray, int, np.ndarray]:
    """Covariance of the parameters, the bandwidth used, and the singular values of the
    column-normalised Jacobian. The data's *design* decides what is seen, not the residual
    (a noiseless log has zero residuals and would otherwise give every parameter a zero
    variance): a parameter whose column of ``design`` is below :data:`UNSEEN_REL`, or that
    moves along a direction of the column-normalised Jacobian with a singular value below
    :data:`NULL_REL` of the largest, gets an infinite variance.

    Args:
        jac: Jacobian of the (weighted) residuals at the optimum, (M, p).
        resid: the residuals, (M,).
        rows: the log row of each residual, (M,) integers in [0, n_rows).
        n_rows: number of log rows.
        design: the Jacobian of residuals on a fixed scale (each signal over its own RMS),
            to judge what the log sees; default ``jac``.
    """
    p = jac.shape[1]
    g = jac * resid[:, None]
    scores = np.column_stack([np.bincount(rows, weights=g[:, j], minlength=n_rows)
                              for j in range(p)]) if p else np.zeros((n_rows, 0))
    lag = andrews_bandwidth(scores)
    s = _long_run(scores, lag)
    h = jac.T @ jac
    norms = np.sqrt(np.diag(h))
    norms[norms == 0.0] = 1.0
    d = jac if design is None else design
    dn = np.sqrt(np.mean(d**2, axis=0))               # RMS effect of a unit change
    unseen = ~(dn >= UNSEEN_REL)
    dn[unseen] = 1.0
    jn = d / dn
    jn[:, unseen] = 0.0
    # the singular values and right vectors of jn are those of its QR factor R (p × p): the
    # same numbers (LAPACK's SVD of a tall matrix starts with that QR), without the M × p U
    _, sv, vt = np.linalg.svd(np.linalg.qr(jn, mode="r"))
    # the inverse of the column-equilibrated JᵀJ: a pseudo-inverse of JᵀJ itself would cut a
    # parameter whose column is small in the fit's units (a tiny scale) as if it were a null
    # direction, giving it a variance of 0 instead of its own (the columns' scales are the
    # fit's choice, not the data's)
    hinv = np.linalg.pinv(h / np.outer(norms, norms), rcond=1e-15, hermitian=True) \
        / np.outer(norms, norms)
    cov = hinv @ s @ hinv
    cov = 0.5 * (cov + cov.T)
    seen_sv = sv[: p - int(unseen.sum())]
    null = np.zeros(sv.size, bool)
    if seen_sv.size:
        null[: seen_sv.size] = seen_sv < NULL_REL * seen_sv[0]
    unseen = unseen | (np.sum(vt[null] ** 2, axis=0) > 1e-2)
    cov[unseen, :] = np.inf
    cov[:, unseen] = np.inf
    return cov, lag, seen_sv
