"""The small Python API a notebook user calls; the CLI is a thin layer over it.

>>> import ddwmr_twin as dt
>>> sc = dt.load_scenario("circle")
>>> result = dt.run(sc)                       # the MuJoCo twin
>>> dt.scenario_metrics(sc, result)["rrmse_percent"]
"""

from __future__ import annotations

from typing import Any

from ddwmr_twin.metrics import agreement, metrics
from ddwmr_twin.result import SimulationResult
from ddwmr_twin.scenario import Scenario
from ddwmr_twin.simulation import run

__all__ = ["scenario_metrics", "compare_plants"]


def scenario_metrics(scenario: Scenario, result: SimulationResult) -> dict[str, Any]:
    """All metrics of ``result`` with the scenario's metric settings (JSON-ready)."""
    m = metrics(result, settling_time_s=scenario.metrics.settling_time_s,
                settle_band_m=scenario.metrics.settle_band_m)
    if result.events:
        from ddwmr_twin.faults import fault_metrics

        m["faults"] = fault_metrics(result, band_m=scenario.metrics.settle_band_m)
    return m


def compare_plants(scenario: Scenario) -> tuple[SimulationResult, SimulationResult,
                                                  dict[str, float]]:
    """Run ``scenario`` on the MuJoCo twin and on the analytic model.

    Returns (twin result, analytic result, their agreement: position RMS/max [m], heading
    RMS/max [rad], ν and ω RMS differences).
    """
    twin = run(scenario, plant="mujoco")
    analytic = run(scenario, plant="analytic")
    return twin, analytic, agreement(twin, analytic)
