"""Calibration: fit the twin's parameters to a robot's log, with intervals and the
combinations the log determines (``fit``), and replay a log against the twin (``replay``).

``parameters`` (what may be fitted, the ``[parameters]`` layout, ``--fix``), ``model`` (the
analytic model's prediction of a log), ``simulate`` (fast exact simulation),
``identifiability`` (structural degeneracies, held parameters, combinations), ``intervals``
(sandwich covariance), ``fit`` (least squares), ``refine`` (the fit refined on the MuJoCo
twin by indirect inference), ``report`` (JSON and TOML layout),
``logs`` (a run as a log, the checks of a log), ``replay`` (the twin driven by a log),
``trials`` (robots drawn off nominal, for checking a fit).

May import: ``sim`` and below (beside ``studies``). Never the sinks or the CLI.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.calibration.fit import FitResult as FitResult
    from ddwmr_twin.calibration.fit import fit_log as fit_log
    from ddwmr_twin.calibration.logs import check_for_fit as check_for_fit
    from ddwmr_twin.calibration.logs import log_from_result as log_from_result
    from ddwmr_twin.calibration.parameters import FIT_NAMES as FIT_NAMES
    from ddwmr_twin.calibration.parameters import parameters_table as parameters_table
    from ddwmr_twin.calibration.parameters import parse_fix as parse_fix
    from ddwmr_twin.calibration.refine import fit_twin as fit_twin
    from ddwmr_twin.calibration.refine import refine_on_twin as refine_on_twin
    from ddwmr_twin.calibration.replay import ReplayResult as ReplayResult
    from ddwmr_twin.calibration.replay import replay_log as replay_log
    from ddwmr_twin.calibration.report import fit_json as fit_json
    from ddwmr_twin.calibration.trials import drawn_robot as drawn_robot
    from ddwmr_twin.calibration.trials import fit_target as fit_target

__all__, __getattr__, __dir__ = exports(__name__, {
    "fit": ("FitResult", "fit_log"),
    "logs": ("log_from_result", "check_for_fit"),
    "parameters": ("FIT_NAMES", "parameters_table", "parse_fix"),
    "refine": ("fit_twin", "refine_on_twin"),
    "replay": ("ReplayResult", "replay_log"),
    "report": ("fit_json",),
    "trials": ("drawn_robot", "fit_target"),
})
