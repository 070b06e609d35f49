"""Held-out runs: the fitted twin's prediction of runs it was not fitted to, beside the
kS/kV/kA baseline fitted to the same training runs.

Per held-out run the twin is replayed exactly as ``replay`` does
(:func:`~ddwmr_twin.calibration.replay.replay_scenario`, the fitted parameters, from the run's
first row) and compared with the log as ``replay`` compares
(:func:`~ddwmr_twin.calibration.replay.differences`: per signal RMS and max, the wheel speeds
also in % of their peak); the baseline is simulated from the run's voltages and first speeds
(:func:`~ddwmr_twin.calibration.baseline.simulate_baseline`) and compared the same way on the
wheel speeds. ``wheel_speed_rms_ratio`` is the twin's wheel-speed RMS (both sides pooled) over
the baseline's: below 1, the twin predicts the run better.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ddwmr_twin.calibration.baseline import simulate_baseline
from ddwmr_twin.calibration.fit import FitResult
from ddwmr_twin.errors import LogError
from ddwmr_twin.io.robot_log import RobotLog

__all__ = ["validate_runs", "check_validation_runs"]

_SPEEDS = ("wheel_speed_right_rad_s", "wheel_speed_left_rad_s")


def check_validation_runs(training: Sequence[RobotLog], held_out: Sequence[RobotLog]) -> None:
    """LogError naming a held-out run that lacks a signal the training runs were fitted to."""
    need = set(training[0].columns())
    for log in held_out:
        lack = sorted(need - set(log.columns()))
        if lack:
            raise LogError(f"held-out run {log.source or 'a run'!r} lacks {', '.join(lack)}, "
                           "which the training runs were fitted to: it cannot be compared")


def _pooled(diffs: dict[str, dict[str, float]]) -> float:
    return float(math.sqrt(np.mean([diffs[s]["rms"] ** 2 for s in _SPEEDS])))


def validate_runs(fit: FitResult, held_out: Sequence[RobotLog], *,
                  plant: str = "mujoco", robot: Any = None) -> list[dict[str, Any]]:
    """Per held-out run: the twin's differences (as ``replay``'s), the baseline's, and the
    ratio of their wheel-speed RMS (module docstring). JSON-ready. ``robot``: a user's robot
    (its own MJCF file; ``None``: the paper's)."""
    from ddwmr_twin.calibration.replay import differences, replay_scenario
    from ddwmr_twin.sim.loop import run

    out = []
    b = fit.baseline
    for log in held_out:
        result = run(replay_scenario(log, fit.params, plant=plant, robot=robot))
        twin = differences(log, result)
        row: dict[str, Any] = {"run": log.source, "samples": log.n_samples,
                               "duration_s": log.duration_s, "plant": plant, "twin": twin}
        if b is not None:
            sim = simulate_baseline(b.ks_v, b.kv_vs_per_rad, b.ka_vs2_per_rad, log)
            base = {}
            for k, s in enumerate(_SPEEDS):
                d = sim[:, k] - log.wheel_speed_rad_s[:, k]
                peak = float(np.max(np.abs(log.wheel_speed_rad_s[:, k])))
                rms = float(np.sqrt(np.mean(d**2)))
                base[s] = {"rms": rms, "max": float(np.max(np.abs(d))),
                           "rms_percent_of_peak": 100.0 * rms / peak if peak > 0 else math.nan}
            row["baseline"] = base
            row["wheel_speed_rms_ratio"] = _pooled(twin) / max(_pooled(base), 1e-300)
        out.append(row)
    return out
