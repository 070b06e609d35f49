"""What tuning minimises: a score per plant sample, and one figure over the samples.

Every run of a candidate's study is reduced to its figures (:func:`run_figures`: RRMSE X, Y,
θ [%], position and heading RMSE, electrical energy, final error, stable or not). The
objectives (``--objective``):

- ``rrmse``: the mean over the samples of (RRMSE X + RRMSE Y)/2 [%] (eq. 25, the paper's
  figures of merit);
- ``p95``: the 95th percentile over the samples of the same score [%] (the robust
  objective: the bad samples count, not the average);
- ``rmse``: the mean over the samples of the position RMSE [mm];
- ``energy-weighted``: the mean over the samples of (1 − w)·e/e₀ + w·E/E₀ [-], e the
  sample's (RRMSE X + RRMSE Y)/2 and E its electrical energy ∫u·i dt, e₀ and E₀ those of the
  starting gains on the nominal plant, w = ``energy_weight`` (default 0.5): tracking traded
  against the energy it costs.

A sample that is not stable (diverged, ended farther off than the stability threshold, a
non-finite RRMSE, or could not finish) scores :data:`UNSTABLE_SCORE`, far above any real
score: the optimiser ranks candidates (CMA-ES uses ranks only), so the size only has to be
larger than any stable score.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.studies.sample import SampleOutcome

__all__ = ["OBJECTIVES", "UNSTABLE_SCORE", "Objective", "run_figures", "DEFAULT_ENERGY_WEIGHT",
           "summary_of"]

OBJECTIVES = ("rrmse", "p95", "rmse", "energy-weighted")
UNSTABLE_SCORE = 1e6
"""Score of a sample that is not stable [the objective's unit]."""
DEFAULT_ENERGY_WEIGHT = 0.5
"""w of the ``energy-weighted`` objective [-]."""
_UNITS = {"rrmse": "%", "p95": "%", "rmse": "mm", "energy-weighted": "-"}


def _finite(v: Any) -> float | None:
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) \
        and math.isfinite(v) else None


def run_figures(outcome: SampleOutcome) -> dict[str, Any]:
    """The figures of one run a score needs (and reports show), JSON-ready: ``stable``,
    ``diverged``, ``failed``, ``error``, ``rrmse_x``, ``rrmse_y``, ``rrmse_theta`` [%],
    ``position_rmse_m`` [m], ``theta_rmse_rad`` [rad], ``energy_j`` [J],
    ``final_error_m`` [m], ``max_abs_voltage_v`` [V] (``None`` where not known)."""
    m = outcome.metrics or {}
    r = m.get("rrmse_percent") or {}
    rm = m.get("rmse") or {}
    return {"stable": bool(outcome.stable), "diverged": bool(outcome.diverged),
            "failed": bool(outcome.failed), "error": outcome.error,
            "rrmse_x": _finite(r.get("x")), "rrmse_y": _finite(r.get("y")),
            "rrmse_theta": _finite(r.get("theta")),
            "position_rmse_m": _finite(rm.get("position_m")),
            "theta_rmse_rad": _finite(rm.get("theta_rad")),
            "energy_j": _finite(m.get("electrical_energy_j")),
            "final_error_m": _finite((m.get("final_error") or {}).get("position_m")),
            "max_abs_voltage_v": _finite(m.get("max_abs_voltage_v"))}


def _xy(fig: dict[str, Any]) -> float | None:
    x, y = fig.get("rrmse_x"), fig.get("rrmse_y")
    return None if x is None or y is None else 0.5 * (x + y)


@dataclass(frozen=True)
class Objective:
    """One of :data:`OBJECTIVES`.

    Attributes:
        name: the objective's name.
        energy_weight: w of ``energy-weighted`` (in [0, 1]).
        reference: the starting gains' nominal run (its figures), for ``energy-weighted``'s
            normalisation; ``None`` for the others.
    """

    name: str
    energy_weight: float = DEFAULT_ENERGY_WEIGHT
    reference: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        if self.name not in OBJECTIVES:
            raise ParameterError(f"objective {self.name!r} is unknown; accepted: "
                                 f"{', '.join(OBJECTIVES)}")
        w = self.energy_weight
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not 0.0 <= w <= 1.0:
            raise ParameterError(f"the energy weight must be within [0, 1], got {w!r}")

    @property
    def unit(self) -> str:
        """The unit of the scores and of the aggregate."""
        return _UNITS[self.name]

    @property
    def needs_reference(self) -> bool:
        """Whether :meth:`with_reference` must be called before scoring."""
        return self.name == "energy-weighted"

    def with_reference(self, nominal: dict[str, Any]) -> Objective:
        """This objective normalised by the starting gains' nominal run figures ``nominal``.

        Raises:
            ParameterError: the nominal run is not stable or its RRMSE or energy is not
                positive (nothing to normalise by).
        """
        if not self.needs_reference:
            return self
        e0, en0 = _xy(nominal), nominal.get("energy_j")
        if not nominal.get("stable") or not e0 or e0 <= 0.0 or en0 is None or en0 <= 0.0:
            raise ParameterError("the energy-weighted objective needs the starting gains to "
                                 "track the nominal plant with a positive RRMSE and energy "
                                 f"(RRMSE {e0}, energy {en0} J); choose another objective")
        return Objective(self.name, self.energy_weight, dict(nominal))

    def score(self, fig: dict[str, Any]) -> float:
        """The score of one run's figures (:data:`UNSTABLE_SCORE` if it is not stable)."""
        if not fig.get("stable"):
            return UNSTABLE_SCORE
        if self.name == "rmse":
            v = fig.get("position_rmse_m")
            return UNSTABLE_SCORE if v is None else 1e3 * v
        e = _xy(fig)
        if e is None:
            return UNSTABLE_SCORE
        if self.name != "energy-weighted":
            return e
        if self.reference is None:
            raise ParameterError("energy-weighted objective without its reference run")
        energy = fig.get("energy_j")
        if energy is None:
            return UNSTABLE_SCORE
        w = self.energy_weight
        return (1.0 - w) * e / _xy(self.reference) + w * energy / self.reference["energy_j"]

    def scores(self, figs: Sequence[dict[str, Any]]) -> np.ndarray:
        """The score of every run, shape (n,)."""
        return np.array([self.score(f) for f in figs], dtype=float)

    def aggregate(self, figs: Sequence[dict[str, Any]]) -> float:
        """The objective over the samples' figures (module doc)."""
        s = self.scores(figs)
        if s.size == 0:
            raise ParameterError("an objective needs at least one sample")
        return float(np.percentile(s, 95.0)) if self.name == "p95" else float(s.mean())

    def describe(self) -> str:
        """One line for people."""
        if self.name == "rrmse":
            return "mean over the samples of (RRMSE X + RRMSE Y)/2 [%]"
        if self.name == "p95":
            return "95th percentile over the samples of (RRMSE X + RRMSE Y)/2 [%]"
        if self.name == "rmse":
            return "mean over the samples of the position RMSE [mm]"
        w = self.energy_weight
        return (f"mean over the samples of {1 - w:g}·e/e0 + {w:g}·E/E0 (e = (RRMSE X + "
                "RRMSE Y)/2, E = electrical energy; e0, E0 of the starting gains, nominal)")


def summary_of(objective: Objective, figs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Figures over the samples ``figs`` for reports: the objective, the score's mean, p95
    and worst, the stable count, and mean / p95 / max of RRMSE X, Y, θ [%], position RMSE
    [m] and energy [J] over the stable samples."""
    s = objective.scores(figs)
    stable = [f for f in figs if f.get("stable")]
    out: dict[str, Any] = {
        "objective": objective.aggregate(figs), "samples": len(figs),
        "stable": len(stable), "unstable_samples": [i for i, f in enumerate(figs)
                                                    if not f.get("stable")],
        "score": {"mean": float(s.mean()), "p95": float(np.percentile(s, 95.0)),
                  "worst": float(s.max())}}
    for key in ("rrmse_x", "rrmse_y", "rrmse_theta", "position_rmse_m", "energy_j"):
        vals = np.array([f[key] for f in stable if f.get(key) is not None], dtype=float)
        out[key] = None if vals.size == 0 else {
            "mean": float(vals.mean()), "p95": float(np.percentile(vals, 95.0)),
            "max": float(vals.max())}
    return out
