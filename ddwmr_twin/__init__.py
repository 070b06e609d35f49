"""ddwmr-twin: a digital twin of a differential-drive wheeled mobile robot.

The MuJoCo robot with our DC-motor layer, the paper's analytic model as its oracle, the
dual-loop tracking controller of Tran & Vu (JAEC 2024), metrics, Rerun recordings and Monte
Carlo studies. Start with :func:`load_scenario` and :func:`run`.

The layers (docs/architecture.md): ``model`` → ``plants`` and ``controllers`` → ``sim`` →
``studies`` → ``sinks`` → ``cli``; each imports only from the layers before it. The names
below are loaded when first used, so ``import ddwmr_twin`` is cheap.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.api import compare_plants as compare_plants
    from ddwmr_twin.calibration.fit import FitResult as FitResult
    from ddwmr_twin.calibration.fit import fit_log as fit_log
    from ddwmr_twin.calibration.logs import log_from_result as log_from_result
    from ddwmr_twin.calibration.replay import replay_log as replay_log
    from ddwmr_twin.controllers.cascaded import CascadedController as CascadedController
    from ddwmr_twin.controllers.config import ControllerConfig as ControllerConfig
    from ddwmr_twin.errors import ControllerError as ControllerError
    from ddwmr_twin.errors import JournalError as JournalError
    from ddwmr_twin.errors import LogError as LogError
    from ddwmr_twin.errors import ModelError as ModelError
    from ddwmr_twin.errors import OutputError as OutputError
    from ddwmr_twin.errors import ParameterError as ParameterError
    from ddwmr_twin.errors import ScenarioError as ScenarioError
    from ddwmr_twin.errors import SimulationError as SimulationError
    from ddwmr_twin.errors import StudyError as StudyError
    from ddwmr_twin.errors import TwinError as TwinError
    from ddwmr_twin.io.log_files import read_log as read_log
    from ddwmr_twin.io.robot_log import RobotLog as RobotLog
    from ddwmr_twin.model.params import PAPER_PARAMS as PAPER_PARAMS
    from ddwmr_twin.model.params import ContactParams as ContactParams
    from ddwmr_twin.model.params import DriveParams as DriveParams
    from ddwmr_twin.model.params import RobotParams as RobotParams
    from ddwmr_twin.model.uncertainty import UncertaintySpec as UncertaintySpec
    from ddwmr_twin.plants.base import Pose as Pose
    from ddwmr_twin.sim.loop import run as run
    from ddwmr_twin.sim.metrics import metrics as metrics
    from ddwmr_twin.sim.metrics import rrmse_percent as rrmse_percent
    from ddwmr_twin.sim.metrics import scenario_metrics as scenario_metrics
    from ddwmr_twin.sim.result import SimulationResult as SimulationResult
    from ddwmr_twin.sim.scenario import Scenario as Scenario
    from ddwmr_twin.sim.scenario import load_scenario as load_scenario
    from ddwmr_twin.sim.scenario import scenario_from_dict as scenario_from_dict
    from ddwmr_twin.studies.compare import compare_controllers as compare_controllers
    from ddwmr_twin.studies.runner import run_study as run_study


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
