"""One simulation: the scenario (what to run), the loop (controller → actuator → plant, with
the sensor chain and faults between them), the result, and its metrics.

May import: ``model``, ``plants``, ``controllers``, ``io``, ``errors``, ``validation``. Never
the studies, the sinks or the CLI.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.sim.loop import make_plant as make_plant
    from ddwmr_twin.sim.loop import reference_series as reference_series
    from ddwmr_twin.sim.loop import run as run
    from ddwmr_twin.sim.metrics import agreement as agreement
    from ddwmr_twin.sim.metrics import rrmse_percent as rrmse_percent
    from ddwmr_twin.sim.metrics import scenario_metrics as scenario_metrics
    from ddwmr_twin.sim.result import Event as Event
    from ddwmr_twin.sim.result import SimulationResult as SimulationResult
    from ddwmr_twin.sim.scenario import Scenario as Scenario
    from ddwmr_twin.sim.scenario import builtin_scenarios as builtin_scenarios
    from ddwmr_twin.sim.scenario import load_scenario as load_scenario
    from ddwmr_twin.sim.scenario import scenario_from_dict as scenario_from_dict
    from ddwmr_twin.sim.sensors import SensorChain as SensorChain
    from ddwmr_twin.sim.sensors import SensorConfig as SensorConfig
    from ddwmr_twin.sim.voltage import ExcitationSpec as ExcitationSpec
    from ddwmr_twin.sim.voltage import VoltageSeries as VoltageSeries

__all__, __getattr__, __dir__ = exports(__name__, {
    "scenario": ("Scenario", "load_scenario", "scenario_from_dict", "builtin_scenarios"),
    "loop": ("run", "make_plant", "reference_series"),
    "result": ("SimulationResult", "Event"),
    "metrics": ("scenario_metrics", "rrmse_percent", "agreement"),
    "sensors": ("SensorConfig", "SensorChain"),
    "voltage": ("VoltageSeries", "ExcitationSpec"),
})
