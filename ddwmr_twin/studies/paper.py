"""The paper's own set-ups and the figures it reports for them (Tran & Vu 2024, §4).

A study shows the paper's numbers beside its own only when it ran one of these set-ups: the
same path, start, duration and robot as the paper (its numbers say nothing about an eight of
0.3 m run for 4 s). :func:`paper_setup` decides from what the scenario *does* (the reference
evaluated over the run, the start pose, the parameters), not from its name or file.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.sim.scenario import Scenario

__all__ = ["PaperTracking", "PAPER_TRACKING", "PAPER_STEP", "PATH_TOLERANCE_M",
           "STEP_SETTLE_TIME_CONSTANTS", "paper_setup"]

_W = 2.0 * math.pi / 30.0


@dataclass(frozen=True)
class PaperTracking:
    """One tracking case study of §4.1.

    Attributes:
        label: where it is in the paper.
        path: X_ref(t), Y_ref(t) [m] of the paper's equation, for t [s].
        start_m: the robot's start position [m]; it starts at rest heading along +x
            (θ0 = 0: the circle's stated initial heading error of 1.57 rad = θ_ref(0) − 0).
        duration_s: simulated time [s].
        rrmse_percent: the paper's nominal RRMSE X, Y, θ [%].
    """

    label: str
    path: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
    start_m: tuple[float, float]
    duration_s: float
    rrmse_percent: dict[str, float]


PAPER_TRACKING: dict[str, PaperTracking] = {
    "circle": PaperTracking(
        "§4.1 case study 1 (eq. 24)",
        lambda t: (0.5 + 0.7 * np.cos(_W * t), 0.3 + 0.7 * np.sin(_W * t)),
        (0.8, 0.0), 30.0, {"x": 7.2, "y": 7.46, "theta": 3.61}),
    "eight": PaperTracking(
        "§4.1 case study 2 (eq. 26)",
        lambda t: (0.5 + 0.7 * np.sin(_W * t), 0.3 + 0.7 * np.sin(2.0 * _W * t)),
        (0.2, 0.0), 30.0, {"x": 5.25, "y": 8.19, "theta": 2.83}),
}
"""The paper's tracking set-ups by name."""

PAPER_STEP: dict[str, dict[str, float]] = {
    "v": {"nominal": 0.0317, "min": 0.0271, "max": 0.0372},
    "omega": {"nominal": 0.159, "min": 0.138, "max": 0.186},
}
"""The paper's Fig. 12 family: ν [m/s per V] and ω [rad/s per V] from u_aR, nominal and range
over the uncertain samples (§4.2)."""

PATH_TOLERANCE_M = 1e-9
"""Largest difference between a scenario's reference and the paper's path, over the run,
for it to count as the paper's path [m] (both are closed-form: only rounding differs)."""

STEP_SETTLE_TIME_CONSTANTS = 5.0
"""An open-loop step counts as the paper's Fig. 12 if it lasts at least this many of the
plant's slowest time constants (the final values are then within e⁻⁵ ≈ 0.7 % of steady)."""


def _plain(scenario: Scenario) -> bool:
    """Ideal sensors and no faults, as in the paper."""
    sensors = scenario.extra.get("sensors")
    return not scenario.extra.get("faults") and (sensors is None or sensors.is_ideal)


def paper_setup(scenario: Scenario) -> dict[str, Any] | None:
    """The paper's figures for ``scenario`` if it is one of the paper's set-ups, else None.

    Tracking: the reference equals eq. (24) or (26) within :data:`PATH_TOLERANCE_M` over the
    whole run, the robot starts at the paper's position with θ0 = 0, the run lasts 30 s, the
    robot is Table 2 (:data:`PAPER_PARAMS`), sensors ideal, no faults. Open loop: a single
    constant step on the right motor alone (left at 0 V), Table 2, lasting at least
    :data:`STEP_SETTLE_TIME_CONSTANTS` slowest time constants of the plant (eq. 1–4), no
    faults. The controller's settings are not part of the set-up: they are what is compared.
    """
    if scenario.params != PAPER_PARAMS or not _plain(scenario):
        return None
    if scenario.mode == "tracking":
        ref = scenario.reference
        if ref is None:
            return None
        for name, case in PAPER_TRACKING.items():
            if abs(scenario.duration_s - case.duration_s) > 1e-9:
                continue
            p = scenario.initial_pose
            if (abs(p.x_m - case.start_m[0]) > 1e-9 or abs(p.y_m - case.start_m[1]) > 1e-9
                    or abs(p.theta_rad) > 1e-9):
                continue
            t = np.linspace(0.0, case.duration_s, 601)
            x, y, *_ = ref.evaluate(t)
            px, py = case.path(t)
            if max(np.abs(np.asarray(x) - px).max(), np.abs(np.asarray(y) - py).max()) \
                    <= PATH_TOLERANCE_M:
                return {"reference": name, "setup": case.label,
                        "rrmse_percent": dict(case.rrmse_percent)}
        return None
    prof = scenario.voltage_profile
    if not isinstance(prof, tuple):
        return None   # a voltage series (excitation, replay) is no step
    if len(prof) != 1 or prof[0].voltage_v[0] == 0.0 or prof[0].voltage_v[1] != 0.0:
        return None
    if prof[0].until_s < scenario.duration_s - 1e-9:
        return None   # the step ends before the run does
    a, _, _ = state_matrices(scenario.params)
    slowest = 1.0 / float(np.min(np.abs(np.linalg.eigvals(a).real)))
    if scenario.duration_s < STEP_SETTLE_TIME_CONSTANTS * slowest:
        return None
    return {"figure": "Fig. 12 (u_aR step)", "step_response": PAPER_STEP}
