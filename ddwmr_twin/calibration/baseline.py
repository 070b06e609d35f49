"""The kS/kV/kA baseline: WPILib SysId's first-order model of each drive side, fitted to the
same training runs as the twin, to judge the twin's held-out prediction against.

Per side, with ω the wheel speed [rad/s] and V the logged voltage [V]:

    kA ω̇ = V − kS sgn ω − kV ω

(kS [V], kV [V·s/rad], kA [V·s²/rad]), with stiction at kS: a wheel at rest stays at rest
while |V| ≤ kS. It is *simulated* from the voltages (exactly per sample: the same stick-slip
recursion as the twin's fit, :mod:`ddwmr_twin.calibration.dry_sim`), each run from its own
first logged speed, and fitted by least squares on the simulation error over every training
run (not by one-step regression of voltage on speed and acceleration, which SysId uses and
which we only use as the starting point).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits

from ddwmr_twin.calibration.dry_sim import simulate_dry, simulate_dry_stepwise, uniform_interval
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.names import SIDES

__all__ = ["Baseline", "fit_baseline", "simulate_baseline", "one_step_regression"]


@dataclass(frozen=True)
class Baseline:
    """The first-order model of each side (module docstring).

    Attributes:
        ks_v, kv_vs_per_rad, ka_vs2_per_rad: (right, left) kS [V], kV [V·s/rad],
            kA [V·s²/rad] per wheel rad/s.
        residual_rms_rad_s: (right, left) RMS of simulated − logged wheel speed over the
            training runs [rad/s].
    """

    ks_v: tuple[float, float]
    kv_vs_per_rad: tuple[float, float]
    ka_vs2_per_rad: tuple[float, float]
    residual_rms_rad_s: tuple[float, float]

    def as_json(self) -> dict[str, object]:
        return {side: {"ks_v": self.ks_v[k], "kv_vs_per_rad": self.kv_vs_per_rad[k],
                       "ka_vs2_per_rad": self.ka_vs2_per_rad[k],
                       "training_residual_rms_rad_s": self.residual_rms_rad_s[k]}
                for k, side in enumerate(SIDES)}


def simulate_baseline(ks: Sequence[float], kv: Sequence[float], ka: Sequence[float],
                      log: RobotLog) -> np.ndarray:
    """Wheel speeds (N, 2) [rad/s] of the first-order model driven by ``log``'s voltages
    from its first logged speeds."""
    kv_a = np.array(kv, float)
    ka_a = np.array(ka, float)
    a = np.diag(-kv_a / ka_a)
    b = np.diag(1.0 / ka_a)
    x0 = np.array(log.wheel_speed_rad_s[0], float)
    h = uniform_interval(log.time_s)
    tau = np.array(ks, float)
    if h is None:
        return simulate_dry_stepwise(a, b, b, (0, 1), tau, log.time_s, log.voltage_v, x0)
    return simulate_dry(a, b, b, (0, 1), tau, h, log.voltage_v, x0)


def one_step_regression(logs: Sequence[RobotLog]) -> np.ndarray:
    """(kS, kV, kA) per side, (2, 3), by least squares of V = kS sgn ω + kV ω + kA ω̇ over the
    samples in motion (ω̇ by central differences): SysId's estimate, our starting point."""
    out = np.zeros((2, 3))
    for k in range(2):
        rows = []
        rhs = []
        for log in logs:
            t, w, u = log.time_s, log.wheel_speed_rad_s[:, k], log.voltage_v[:, k]
            if w.size < 3:
                continue
            acc = (w[2:] - w[:-2]) / (t[2:] - t[:-2])
            wm, um = w[1:-1], u[1:-1]
            moving = np.abs(wm) > 1e-3 * max(float(np.max(np.abs(w))), 1e-12)
            rows.append(np.column_stack([np.sign(wm), wm, acc])[moving])
            rhs.append(um[moving])
        if rows and sum(r.shape[0] for r in rows) >= 3:
            est, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
            out[k] = est
    return out


def fit_baseline(logs: Sequence[RobotLog]) -> Baseline:
    """The baseline fitted to ``logs`` (module docstring); a side that never moves keeps the
    regression's values (and a residual of its speeds)."""
    with threadpool_limits(limits=1, user_api="blas"):
        start = one_step_regression(logs)
        scale = []
        for k in range(2):
            peak_v = max(float(np.max(np.abs(log.voltage_v[:, k]))) for log in logs)
            peak_w = max(float(np.max(np.abs(log.wheel_speed_rad_s[:, k]))) for log in logs)
            kv0 = start[k, 1] if start[k, 1] > 0 else max(peak_v, 1e-6) / max(peak_w, 1e-6)
            ka0 = start[k, 2] if start[k, 2] > 0 else 0.1 * kv0
            ks0 = min(max(start[k, 0], 0.0), 0.5 * peak_v)
            scale.append((max(ks0, 0.01 * max(peak_v, 1e-3)), kv0, ka0))
        sc = np.array(scale)                                      # (2, 3)
        theta0 = np.concatenate([[min(max(start[k, 0], 0.0), 0.5 * max(
            float(np.max(np.abs(log.voltage_v[:, k]))) for log in logs)) / sc[k, 0],
            1.0, 1.0] for k in range(2)])

        def unpack(th: np.ndarray) -> np.ndarray:
            return th.reshape(2, 3) * sc

        def resid(th: np.ndarray) -> np.ndarray:
            p = unpack(th)
            out = []
            for log in logs:
                sim = simulate_baseline(p[:, 0], p[:, 1], p[:, 2], log)
                out.append((sim - log.wheel_speed_rad_s).ravel())
            return np.concatenate(out)

        lo = np.tile([0.0, 1e-6, 1e-6], 2)
        hi = np.tile([np.inf, np.inf, np.inf], 2)
        res = least_squares(resid, np.clip(theta0, lo, hi), bounds=(lo, hi), x_scale="jac",
                            method="trf", max_nfev=200 * theta0.size)
        p = unpack(res.x)
        r = res.fun.reshape(-1, 2)
        rms = np.sqrt(np.mean(r**2, axis=0))
    return Baseline(ks_v=(float(p[0, 0]), float(p[1, 0])),
                    kv_vs_per_rad=(float(p[0, 1]), float(p[1, 1])),
                    ka_vs2_per_rad=(float(p[0, 2]), float(p[1, 2])),
                    residual_rms_rad_s=(float(rms[0]), float(rms[1])))
