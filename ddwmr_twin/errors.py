"""Exceptions of ddwmr-twin: one base class, specific subclasses.

Every message is one line that names the culprit and, where it applies, the accepted values.
"""

from __future__ import annotations


class TwinError(Exception):
    """Base class of every error raised on purpose by ddwmr-twin."""


class ParameterError(TwinError, ValueError):
    """A physical parameter is missing, not finite or outside its accepted range."""


class ScenarioError(TwinError, ValueError):
    """A scenario (file, dictionary or CLI option) is malformed or names something unknown."""


class RobotFileError(ScenarioError):
    """A user's robot MJCF (``[robot]``, ``--robot``) cannot be the twin: MuJoCo cannot read
    it, it names an unknown body or joint, or its shape is not a differential drive (wheels
    not hinges, axes not parallel or level, no floor, a massless chassis…)."""


class ModelError(TwinError):
    """The MuJoCo model lacks a named element the twin relies on, or does not compile."""


class PluginUnavailable(TwinError):
    """The DC-motor actuator plugin cannot be built or loaded here (the message says why, one
    line). Also importable from :mod:`ddwmr_twin.plants.mujoco.plugin.build`, its old home."""


class TwinWarning(UserWarning):
    """Base class of the warnings ddwmr-twin emits (through :func:`warnings.warn`; the command
    line prints each as one line ``ddwmr-twin: …`` on stderr)."""


class PluginWarning(TwinWarning):
    """The DC-motor plugin path: the plugin is unavailable and the Python layer (the same
    model) runs instead, or the library named by ``DDWMR_TWIN_PLUGIN_LIBRARY`` was refused and
    the plugin is built instead."""


class SimulationError(TwinError, RuntimeError):
    """The simulation diverged: a non-finite or runaway state.

    Attributes:
        time_s: simulated time at which the divergence was detected [s].
        state: name of the offending state (e.g. ``"wheel speed right"``).
    """

    def __init__(self, message: str, *, time_s: float, state: str) -> None:
        super().__init__(message)
        self.time_s = time_s
        self.state = state


class OutputError(TwinError, OSError):
    """An output path (JSON, recording, plots) cannot be written."""


class JournalError(TwinError, ValueError):
    """A study journal cannot be used: it belongs to another study, is malformed, is in use
    by another running study, or is missing (``--resume``) or already there (a new study)."""


class StudyError(TwinError, RuntimeError):
    """A study cannot go on: its worker processes keep dying, or its executor broke and
    cannot be replaced. The finished samples are kept in the journal, if any."""


class LogError(TwinError, ValueError):
    """A robot log (CSV or ROS 2 bag) is malformed, or unusable for what was asked of it
    (a missing column, time not increasing, NaN, a voltage beyond the supply, too short, no
    excitation)."""


class ControllerError(TwinError, RuntimeError):
    """A controller failed during a run: it raised, or returned voltages that are not two
    finite numbers. Not a divergence of the plant: a study stops on it (exit 1).

    Attributes:
        controller: the controller's ``type`` as the scenario names it.
        time_s: simulated time of the failing update [s] (``None``: at construction).
    """

    def __init__(self, message: str, *, controller: str, time_s: float | None) -> None:
        super().__init__(message)
        self.controller = controller
        self.time_s = time_s

    def __reduce__(self) -> tuple:  # keyword-only attributes survive a worker's pickling
        return (_controller_error, (str(self), self.controller, self.time_s))


def _controller_error(message: str, controller: str, time_s: float | None) -> ControllerError:
    return ControllerError(message, controller=controller, time_s=time_s)


class CalibrationError(TwinError, RuntimeError):
    """A fit that cannot be trusted and is refused (e.g. its replay of a training run runs
    away); nothing is written (exit code 1)."""
