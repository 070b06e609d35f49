"""One simulation: the scenario (what to run), the loop (controller → actuator → plant, with
the sensor chain and faults between them), the result, and its metrics.

May import: ``model``, ``plants``, ``controllers``, ``io``, ``errors``, ``validation``. Never
the studies, the sinks or the CLI.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "scenario": ("Scenario", "load_scenario", "scenario_from_dict", "builtin_scenarios"),
    "loop": ("run", "make_plant", "reference_series"),
    "result": ("SimulationResult", "Event"),
    "metrics": ("metrics", "scenario_metrics", "rrmse_percent", "agreement"),
    "sensors": ("SensorConfig", "SensorChain"),
    "voltage": ("VoltageSeries", "ExcitationSpec"),
})
