"""The fit's simulation of a log with dry friction on the motor shafts and an input delay.

The model is the linear one of :mod:`ddwmr_twin.calibration.simulate` (x = [i_R, ω_R, i_L,
ω_L, φ_R, φ_L]) with two more inputs: the friction torques e on the motor shafts, and the
logged voltage acting ``delay`` late.

- **Delay** d = N·h + δ (h the sample interval): over [t_k, t_k+1) the motors see u_{k−N−1}
  for the first δ and u_{k−N} for the rest, so x_{k+1} = Φ x_k + Γ_a u_{k−N−1} + Γ_b u_{k−N}
  with Γ_a, Γ_b from the matrix exponential over δ and h − δ: exact, for any fraction of a
  sample. Before the first sample the motors see the *pre-history* ``u_before`` (0 V for a
  log that starts at rest, the first voltage for one that starts moving).
- **Dry friction** per sample (time-stepping in the manner of Moreau): the torque e_k is held
  over the sample and chosen so that at its end each shaft either turns with e_s = −τ_s sgn
  ω_s, or is at rest with |e_s| ≤ τ_s (a 2-D complementarity problem, solved exactly: the
  shafts' mutual response is a P-matrix). A shaft comes to rest, or breaks away, at a sample
  boundary; between such events the recursion is affine in a fixed *mode* (each side sliding
  forward, backward, or stuck), so it is lifted into blocks exactly as the linear one, and a
  block is cut at the first sample where its mode stops being consistent, which is then solved
  on its own.

Uniform sampling is required here; a jittered log is taken at its mean interval
(:func:`uniform_interval`), and one with gaps (a sample more than half an interval off the
uniform grid) takes the plain per-sample recursion.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import scipy.linalg

from ddwmr_twin.calibration.native_sim import kernel, run_kernel
from ddwmr_twin.calibration.simulate import BLOCK

__all__ = ["simulate_dry", "simulate_dry_stepwise", "uniform_interval", "delay_inputs"]

_MODES = tuple(itertools.product((1, -1, 0), repeat=2))


def uniform_interval(time_s: np.ndarray) -> float | None:
    """The mean sample interval [s] if every sample is within half of it of the uniform grid
    from the first sample at that interval; ``None`` otherwise (a log with gaps)."""
    n = time_s.size - 1
    h = float(time_s[-1] - time_s[0]) / n
    grid = time_s[0] + h * np.arange(n + 1)
    return h if float(np.max(np.abs(time_s - grid))) <= 0.5 * h else None


def _expm_parts(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = scipy.linalg.expm(big * dt)
    return e[:n, :n], e[:n, n:]


def delay_inputs(u: np.ndarray, h: float, delay_s: float,
                 u_before: np.ndarray) -> tuple[np.ndarray, float]:
    """The inputs of each sample interval under the delay: (U, δ) with U (N, 4) = [u_{k−N−1},
    u_{k−N}] (the pre-history before the first sample) and δ the fraction [s]."""
    whole = math.floor(delay_s / h + 1e-12)
    frac = delay_s - whole * h
    if frac < 1e-12 * h:
        frac = 0.0
    n = u.shape[0]
    pad = np.vstack([np.tile(u_before, (whole + 1, 1)), u])
    first = pad[0:n]                 # u_{k−N−1}
    second = pad[1:n + 1]            # u_{k−N}
    return np.hstack([first, second]), frac


def _discrete(a: np.ndarray, b: np.ndarray, f: np.ndarray, h: float,
              frac: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Φ, Γ (for [u_{k−N−1}, u_{k−N}]), Γ_e (friction held over the sample)."""
    n = a.shape[0]
    phi, gf = _expm_parts(a, np.hstack([b, f]), h)
    gam_e = gf[:, b.shape[1]:]
    if frac > 0.0:
        phi_rest, g_rest = _expm_parts(a, b, h - frac)
        _, g_first = _expm_parts(a, b, frac)
        gam = np.hstack([phi_rest @ g_first, g_rest])
    else:
        gam = np.hstack([np.zeros((n, b.shape[1])), gf[:, :b.shape[1]]])
    return phi, gam, gam_e


class _Modes:
    """The affine recursion of each friction mode, built on first use."""

    def __init__(self, phi: np.ndarray, gam: np.ndarray, gam_e: np.ndarray,
                 rows: tuple[int, int], tau: np.ndarray) -> None:
        self.phi, self.gam, self.gam_e, self.rows, self.tau = phi, gam, gam_e, rows, tau
        self.g = gam_e[list(rows)]                      # (2, 2): ω_{k+1} per friction torque
        self._law: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}
        self._toe: dict[tuple[int, int], tuple[np.ndarray, ...]] = {}

    def law(self, mode: tuple[int, int]) -> tuple[np.ndarray, ...]:
        """(Φ_m, Γ_m for [u; 1], K_e, L_e): x⁺ = Φ_m x + Γ_m [u; 1]; the stuck sides' torques
        e = K_e x + L_e [u; 1] (rows of both sides; sliding ones constant)."""
        hit = self._law.get(mode)
        if hit is not None:
            return hit
        phi, gam, gam_e, rows = self.phi, self.gam, self.gam_e, list(self.rows)
        n, m = gam.shape
        e_sl = np.array([-self.tau[k] * mode[k] for k in range(2)], float)
        ke = np.zeros((2, n))
        le = np.zeros((2, m + 1))
        le[:, m] = e_sl
        stuck = [k for k in range(2) if mode[k] == 0]
        if stuck:
            gss_inv = np.linalg.inv(self.g[np.ix_(stuck, stuck)])
            srows = [rows[k] for k in stuck]
            free_phi = phi[srows]
            free_gam = np.hstack([gam[srows], (gam_e[srows] @ e_sl)[:, None]])
            ke[stuck] = -gss_inv @ free_phi
            le[stuck] = -gss_inv @ free_gam
        phi_m = phi + gam_e @ ke
        gam_m = np.hstack([gam, np.zeros((n, 1))]) + gam_e @ le
        out = (phi_m, gam_m, ke, le)
        self._law[mode] = out
        return out

    def toeplitz(self, mode: tuple[int, int]) -> tuple[np.ndarray, ...]:
        """The lifted block of ``mode`` (powers of Φ_m and the Toeplitz of Φ_m^j Γ_m)."""
        hit = self._toe.get(mode)
        if hit is not None:
            return hit
        phi_m, gam_m, _, _ = self.law(mode)
        n, m = gam_m.shape
        blk = BLOCK
        powers = np.empty((blk + 1, n, n))
        powers[0] = np.eye(n)
        for j in range(1, blk + 1):
            powers[j] = phi_m @ powers[j - 1]
        imp = powers[:blk] @ gam_m
        j_idx = np.arange(blk)
        lag = j_idx[:, None] - j_idx[None, :]
        toe = np.where((lag >= 0)[:, :, None, None], imp[np.clip(lag, 0, None)], 0.0)
        toe = np.ascontiguousarray(toe.transpose(1, 3, 0, 2).reshape(blk * m, blk * n))
        free = np.ascontiguousarray(powers[1:].transpose(2, 0, 1).reshape(n, blk * n))
        out = (toe, free)
        self._toe[mode] = out
        return out

    def block(self, mode: tuple[int, int], x0: np.ndarray, w: np.ndarray) -> np.ndarray:
        """States x_1 … x_L (L = len(w) ≤ BLOCK) from x0 under ``mode``, inputs w (L, m+1)."""
        toe, free = self.toeplitz(mode)
        length, m = w.shape
        n = x0.size
        forced = w.reshape(1, -1) @ toe[: length * m, : length * n]
        return (x0 @ free[:, : length * n] + forced).reshape(length, n)

    def consistent(self, mode: tuple[int, int], x_prev: np.ndarray, w: np.ndarray,
                   x_next: np.ndarray) -> np.ndarray:
        """Per step (rows), whether ``mode`` holds: a sliding shaft ends turning its way (or
        at rest), a stuck one needs at most ±τ."""
        ok = np.ones(x_next.shape[0], bool)
        _, _, ke, le = self.law(mode)
        for k in range(2):
            if mode[k] != 0:
                ok &= x_next[:, self.rows[k]] * mode[k] >= 0.0
            else:
                e = x_prev @ ke[k] + w @ le[k]
                ok &= np.abs(e) <= self.tau[k] * (1.0 + 1e-9)
        return ok

    def solve_step(self, x: np.ndarray, w: np.ndarray,
                   hint: tuple[int, int]) -> tuple[tuple[int, int], np.ndarray]:
        """The one consistent mode of one step from x (the hint first), and the next state."""
        order = (hint, *[m for m in _MODES if m != hint])
        best = None
        for mode in order:
            phi_m, gam_m, _, _ = self.law(mode)
            nxt = phi_m @ x + gam_m @ w
            if self.consistent(mode, x[None], w[None], nxt[None])[0]:
                return mode, _stuck_zero(mode, nxt, self.rows)
            if best is None and all(mode[k] == 0 for k in range(2)):
                best = (mode, nxt)
        assert best is not None   # on the edge of two modes (rounding): hold both
        return best[0], _stuck_zero(best[0], best[1], self.rows)


def _stuck_zero(mode: tuple[int, int], x: np.ndarray, rows: tuple[int, int]) -> np.ndarray:
    x = x.copy()
    for k in range(2):
        if mode[k] == 0:
            x[rows[k]] = 0.0
    return x


def simulate_dry(a: np.ndarray, b: np.ndarray, f: np.ndarray, rows: tuple[int, int],
                 tau: np.ndarray, h: float, u: np.ndarray, x0: np.ndarray, *,
                 delay_s: float = 0.0, u_before: np.ndarray | None = None) -> np.ndarray:
    """States at every sample, shape (N, n), of a uniformly sampled log (module docstring).

    Args:
        a, b: the linear model (n × n, n × 2).
        f: the response to 1 N·m on each motor shaft (n × 2).
        rows: the rows of x holding the (right, left) motor speeds.
        tau: friction levels (2,) [N·m] (0: none on that side).
        h: the sample interval [s].
        u: logged voltages (N, 2) [V]; x0: the first state.
        delay_s: input delay [s] ≥ 0; u_before: the voltages before the first sample.
    """
    big_n = u.shape[0]
    pre = np.zeros(2) if u_before is None else np.asarray(u_before, float)
    inputs, frac = delay_inputs(u, h, delay_s, pre)
    phi, gam, gam_e = _discrete(a, b, f, h, frac)
    if not np.any(np.asarray(tau) > 0.0):          # a delay alone: the linear lifted path
        from ddwmr_twin.calibration.simulate import lifted

        out = np.empty((big_n, a.shape[0]))
        out[0] = x0
        out[1:] = lifted(phi, gam, inputs[:-1], np.asarray(x0, float))
        return out
    w = np.hstack([inputs[:-1], np.ones((big_n - 1, 1))])
    fn = kernel()
    if fn is not None:                              # the same recursion, in C
        return run_kernel(fn, phi, np.hstack([gam, np.zeros((gam.shape[0], 1))]), gam_e, w,
                          rows, np.asarray(tau, float), np.asarray(x0, float))
    modes = _Modes(phi, gam, gam_e, rows, np.asarray(tau, float))
    x = np.empty((big_n, a.shape[0]))
    x[0] = x0
    k = 0
    mode, _ = modes.solve_step(x[0], w[0], (0, 0))
    while k < big_n - 1:
        length = min(BLOCK, big_n - 1 - k)
        seg = modes.block(mode, x[k], w[k:k + length])
        prev = np.vstack([x[k][None], seg[:-1]])
        ok = modes.consistent(mode, prev, w[k:k + length], seg)
        bad = np.flatnonzero(~ok)
        good = length if bad.size == 0 else int(bad[0])
        if good:
            x[k + 1:k + 1 + good] = seg[:good]
            for s in range(2):
                if mode[s] == 0:
                    x[k + 1:k + 1 + good, rows[s]] = 0.0
            k += good
        if good < length:
            mode, x[k + 1] = modes.solve_step(x[k], w[k], mode)
            k += 1
    return x


def simulate_dry_stepwise(a: np.ndarray, b: np.ndarray, f: np.ndarray, rows: tuple[int, int],
                          tau: np.ndarray, time_s: np.ndarray, u: np.ndarray, x0: np.ndarray,
                          *, delay_s: float = 0.0,
                          u_before: np.ndarray | None = None) -> np.ndarray:
    """:func:`simulate_dry` for any sampling (a log with gaps): one sample at a time, each
    interval discretised on its own (slow: a Python step per sample). The delay is taken in
    whole samples of the median interval plus a fraction of each interval."""
    big_n = u.shape[0]
    dts = np.diff(time_s)
    h0 = float(np.median(dts))
    pre = np.zeros(2) if u_before is None else np.asarray(u_before, float)
    inputs, frac0 = delay_inputs(u, h0, delay_s, pre)
    tau = np.asarray(tau, float)
    cache: dict[tuple[float, float], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
    mats = []
    for k in range(big_n - 1):
        h = float(dts[k])
        key = (h, min(frac0, h))
        if key not in cache:
            cache[key] = _discrete(a, b, f, *key)
        mats.append(cache[key])
    phis = np.array([m[0] for m in mats])
    gams = np.array([m[1] for m in mats])
    gam_es = np.array([m[2] for m in mats])
    w = np.hstack([inputs[:-1], np.ones((big_n - 1, 1))])
    fn = kernel()
    if fn is not None:
        gams1 = np.concatenate([gams, np.zeros((big_n - 1, gams.shape[1], 1))], axis=2)
        return run_kernel(fn, phis, gams1, gam_es, w, rows, tau, np.asarray(x0, float))
    x = np.empty((big_n, a.shape[0]))
    x[0] = x0
    mode = (0, 0)
    for k in range(big_n - 1):
        modes = _Modes(phis[k], gams[k], gam_es[k], rows, tau)
        mode, x[k + 1] = modes.solve_step(x[k], w[k], mode)
    return x
