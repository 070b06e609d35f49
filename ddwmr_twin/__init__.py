"""ddwmr-twin: a digital twin of a differential-drive wheeled mobile robot.

The MuJoCo robot with our DC-motor layer, the paper's analytic model as its oracle, the
dual-loop tracking controller of Tran & Vu (JAEC 2024), metrics, Rerun recordings and Monte
Carlo studies. Start with :func:`load_scenario` and :func:`run`.
"""

from ddwmr_twin.api import compare_plants, scenario_metrics
from ddwmr_twin.controller import CascadedController, ControllerConfig
from ddwmr_twin.errors import (
    ModelError,
    OutputError,
    ParameterError,
    ScenarioError,
    SimulationError,
    TwinError,
)
from ddwmr_twin.metrics import metrics, rrmse_percent
from ddwmr_twin.montecarlo import run_study
from ddwmr_twin.params import PAPER_PARAMS, ContactParams, DriveParams, RobotParams
from ddwmr_twin.plant import Pose
from ddwmr_twin.result import SimulationResult
from ddwmr_twin.scenario import Scenario, load_scenario, scenario_from_dict
from ddwmr_twin.simulation import run
from ddwmr_twin.uncertainty import UncertaintySpec

__version__ = "0.1.0"

__all__ = [
    "PAPER_PARAMS", "CascadedController", "ContactParams", "ControllerConfig", "DriveParams",
    "ModelError", "OutputError", "ParameterError", "Pose", "RobotParams", "Scenario",
    "ScenarioError", "SimulationError", "SimulationResult", "TwinError", "UncertaintySpec",
    "compare_plants", "run_study",
    "load_scenario", "metrics", "rrmse_percent", "run", "scenario_from_dict",
    "scenario_metrics",
]
