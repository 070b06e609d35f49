"""The small Python API a notebook user calls; the CLI is a thin layer over it.

>>> import ddwmr_twin as dt
>>> sc = dt.load_scenario("circle")
>>> result = dt.run(sc)                       # the MuJoCo twin
>>> dt.scenario_metrics(sc, result)["rrmse_percent"]
"""

from __future__ import annotations

from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.metrics import agreement, scenario_metrics
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario

__all__ = ["scenario_metrics", "compare_plants"]


def compare_plants(scenario: Scenario, *, capture_rate_hz: float | None = None
                   ) -> tuple[SimulationResult, SimulationResult, dict[str, float]]:
    """Run ``scenario`` on the MuJoCo twin and on the analytic model.

    ``capture_rate_hz``: keep the twin's own MuJoCo state at this rate (``run``), so a
    recording of the pair shows the simulated robot (give the recording's log rate).

    Returns (twin result, analytic result, their agreement: position RMS/max [m], heading
    RMS/max [rad], ν and ω RMS differences).
    """
    twin = run(scenario, plant="mujoco", capture_rate_hz=capture_rate_hz)
    analytic = run(scenario, plant="analytic")
    return twin, analytic, agreement(twin, analytic)
