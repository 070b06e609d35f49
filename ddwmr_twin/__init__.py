"""ddwmr-twin: a digital twin of a differential-drive wheeled mobile robot.

The MuJoCo robot with our DC-motor layer, the paper's analytic model as its oracle, the
dual-loop tracking controller of Tran & Vu (JAEC 2024), metrics, Rerun recordings and Monte
Carlo studies. Start with :func:`load_scenario` and :func:`run`.

The layers (docs/architecture.md): ``model`` → ``plants`` and ``controllers`` → ``sim`` →
``studies`` → ``sinks`` → ``cli``; each imports only from the layers before it. The names
below are loaded when first used, so ``import ddwmr_twin`` is cheap.
"""

from ddwmr_twin._lazy import exports

__version__ = "0.1.0"

__all__, __getattr__, __dir__ = exports(__name__, {
    "api": ("compare_plants",),
    "calibration.fit": ("fit_log", "FitResult"),
    "calibration.logs": ("log_from_result",),
    "calibration.replay": ("replay_log",),
    "io.log_files": ("read_log",),
    "io.robot_log": ("RobotLog",),
    "controllers.cascaded": ("CascadedController",),
    "controllers.config": ("ControllerConfig",),
    "errors": ("ControllerError", "JournalError", "LogError", "ModelError", "OutputError",
               "ParameterError", "ScenarioError", "SimulationError", "StudyError",
               "TwinError"),
    "model.params": ("PAPER_PARAMS", "ContactParams", "DriveParams", "RobotParams"),
    "plants.base": ("Pose",),
    "sim.loop": ("run",),
    "sim.metrics": ("metrics", "rrmse_percent", "scenario_metrics"),
    "sim.result": ("SimulationResult",),
    "sim.scenario": ("Scenario", "load_scenario", "scenario_from_dict"),
    "studies.runner": ("run_study",),
    "studies.compare": ("compare_controllers",),
    "model.uncertainty": ("UncertaintySpec",),
})
