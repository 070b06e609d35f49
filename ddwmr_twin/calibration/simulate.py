"""Fast exact simulation of a linear model under zero-order-hold inputs: the engine of the
fit, which simulates the log hundreds of times.

x_{k+1} = Φ(h_k) x_k + Γ(h_k) u_k with Φ, Γ from the matrix exponential of [[A, B], [0, 0]]
over the sample interval h_k: exact for inputs held between samples. For a uniformly
sampled log the recursion is *lifted* into blocks of :data:`BLOCK` samples: within a block
the forced response is one matrix product (a block-Toeplitz matrix of Φ^j Γ), and only the
block boundaries are stepped one after another, so a 10 000-sample log costs a few
milliseconds instead of a Python loop of 10 000 steps. Non-uniform logs (jittered time
stamps) take the plain recursion; the exponential of an interval h = h₀ + δ near the median
h₀ is e^{M h₀} e^{M δ} with e^{M δ} from its Taylor series (|M δ| ≤ 0.05: error below
1e-12), others are computed exactly (and cached per interval).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

__all__ = ["discrete_zoh", "simulate_zoh", "BLOCK", "is_uniform", "lifted"]

BLOCK = 64
"""Samples per lifted block."""


def discrete_zoh(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Φ = e^{A h} and Γ = ∫₀ʰ e^{A s} ds B (inputs held over h [s])."""
    n = a.shape[0]
    e = scipy.linalg.expm(_augmented(a, b) * h)
    return e[:n, :n], e[:n, n:]


def is_uniform(time_s: np.ndarray, *, rtol: float = 1e-6) -> bool:
    """True if every sample interval equals the median within ``rtol``."""
    d = np.diff(time_s)
    h = float(np.median(d))
    return bool(np.all(np.abs(d - h) <= rtol * h))


def simulate_zoh(a: np.ndarray, b: np.ndarray, time_s: np.ndarray, u: np.ndarray,
                 x0: np.ndarray) -> np.ndarray:
    """States at every sample, shape (N, n), from x0 at time_s[0] with u[k] (N, m) held over
    [t_k, t_{k+1})."""
    n = a.shape[0]
    big_n = time_s.size
    x = np.empty((big_n, n))
    x[0] = x0
    if big_n == 1:
        return x
    if is_uniform(time_s):
        h = float(np.median(np.diff(time_s)))
        phi, gam = discrete_zoh(a, b, h)
        x[1:] = lifted(phi, gam, u[:-1], x0)
        return x
    dts = np.diff(time_s)
    phis, gams = _per_interval(a, b, dts)
    xk = np.asarray(x0, float)
    for k in range(big_n - 1):
        xk = phis[k] @ xk + gams[k] @ u[k]
        x[k + 1] = xk
    return x


def _augmented(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    return big


def _per_interval(a: np.ndarray, b: np.ndarray,
                  dts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Φ_k, Γ_k of every interval (see the module docstring)."""
    n = a.shape[0]
    big = _augmented(a, b)
    h0 = float(np.median(dts))
    e0 = scipy.linalg.expm(big * h0)
    delta = dts - h0
    norm = float(np.abs(big).sum(axis=1).max())
    near = np.abs(delta) * norm <= 0.05
    eye = np.eye(big.shape[0])
    m2 = big @ big
    m3 = m2 @ big
    m4 = m3 @ big
    m5 = m4 @ big
    d = delta[near][:, None, None]
    taylor = eye + d * big + d**2 / 2 * m2 + d**3 / 6 * m3 + d**4 / 24 * m4 + d**5 / 120 * m5
    out = np.empty((dts.size, *big.shape))
    out[near] = e0 @ taylor
    cache: dict[float, np.ndarray] = {}
    for k in np.flatnonzero(~near):
        key = float(dts[k])
        if key not in cache:
            cache[key] = scipy.linalg.expm(big * key)
        out[k] = cache[key]
    return out[:, :n, :n], out[:, :n, n:]


def lifted(phi: np.ndarray, gam: np.ndarray, u: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x_1 … x_S for inputs u_0 … u_{S−1} (S = len(u)), blocks of :data:`BLOCK`."""
    n, m = gam.shape
    steps = u.shape[0]
    blk = min(BLOCK, steps)
    nb = -(-steps // blk)
    powers = np.empty((blk + 1, n, n))
    powers[0] = np.eye(n)
    for j in range(1, blk + 1):
        powers[j] = phi @ powers[j - 1]
    imp = powers[:blk] @ gam                                   # Φ^j Γ, (blk, n, m)
    j_idx = np.arange(blk)
    lag = j_idx[:, None] - j_idx[None, :]                      # row j (state j+1), col i
    # toe[i*m + c, j*n + r] = (Φ^(j−i) Γ)[r, c] for i ≤ j: inputs of step i → state j+1
    toe = np.where((lag >= 0)[:, :, None, None], imp[np.clip(lag, 0, None)], 0.0)
    toe = np.ascontiguousarray(toe.transpose(1, 3, 0, 2).reshape(blk * m, blk * n))
    up = np.zeros((nb * blk, m))
    up[:steps] = u
    forced = (up.reshape(nb, blk * m) @ toe).reshape(nb, blk, n)
    starts = np.empty((nb, n))
    xb = np.asarray(x0, float)
    last = powers[blk]
    ends = forced[:, -1].tolist()
    for k in range(nb):
        starts[k] = xb
        xb = last @ xb + ends[k]
    free = starts @ np.ascontiguousarray(powers[1:].transpose(2, 0, 1).reshape(n, blk * n))
    return (free.reshape(nb, blk, n) + forced).reshape(nb * blk, n)[:steps]
