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

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "fit": ("FitResult", "fit_log"),
    "logs": ("log_from_result", "check_for_fit"),
    "parameters": ("FIT_NAMES", "parameters_table", "parse_fix"),
    "refine": ("fit_twin", "refine_on_twin"),
    "replay": ("ReplayResult", "replay_log"),
    "report": ("fit_json",),
    "trials": ("drawn_robot", "fit_target"),
})
