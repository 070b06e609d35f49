"""Settings of the controller, validated; no python-control needed to read them.

:class:`ControllerConfig` is what a scenario's ``[controller]`` table becomes: the control
rate, which controller runs (``type``, resolved by :mod:`ddwmr_twin.controllers.registry`) and
its ``[controller.options]``; the other keys are the settings of the paper's cascaded
controller (:mod:`ddwmr_twin.controllers.cascaded`), which designs its gains from them.
"""

from __future__ import annotations

import keyword
import math
from dataclasses import dataclass, field
from typing import Any

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.names import CONTROLLER_TYPES, INNER_DESIGNS, VELOCITY_FEEDBACKS

__all__ = ["ControllerConfig", "DESIGNS", "MAX_POLE_PERIOD_PRODUCT", "min_rate_hz", "check_rate",
           "ControllerType", "parse_controller_type"]

DESIGNS = INNER_DESIGNS

_TYPE_HELP = (f"accepted: {', '.join(CONTROLLER_TYPES)}, 'package.module:Class' or "
              "'file.py:Class' (a path relative to the scenario file; on the command line, to "
              "the current folder)")


@dataclass(frozen=True)
class ControllerType:
    """A parsed ``[controller] type``.

    Attributes:
        kind: ``"builtin"``, ``"module"`` or ``"file"``.
        target: the built-in name, the dotted module name, or the file path as written.
        attribute: the class name (``None`` for a built-in).
    """

    kind: str
    target: str
    attribute: str | None = None


def _identifier(text: str) -> bool:
    return text.isidentifier() and not keyword.iskeyword(text)


def parse_controller_type(value: Any, where: str = "controller.type") -> ControllerType:
    """Check the syntax of a controller type (nothing is imported) and split it.

    Raises:
        ParameterError: naming ``where`` and the accepted forms.
    """
    if not isinstance(value, str) or not value.strip():
        raise ParameterError(f"{where} must be a string; {_TYPE_HELP}; got {value!r}")
    if value in CONTROLLER_TYPES:
        return ControllerType("builtin", value)
    target, sep, attr = value.rpartition(":")
    if not sep or not target or not _identifier(attr):
        raise ParameterError(f"{where} {value!r} is unknown; {_TYPE_HELP}")
    if target.endswith(".py"):
        return ControllerType("file", target, attr)
    if not all(_identifier(part) for part in target.split(".")):
        raise ParameterError(f"{where} {value!r}: {target!r} is neither a module name nor a "
                             f".py file; {_TYPE_HELP}")
    return ControllerType("module", target, attr)


MAX_POLE_PERIOD_PRODUCT = math.pi
"""Largest |s|·T of a closed-loop pole s at control period T: the Nyquist bound |s| ≤ π/T,
i.e. a sampling rate of at least twice each closed-loop pole's frequency. A faster pole has
no sampled counterpart with its meaning: z = e^{sT} < e^{−π} ≈ 0.04 settles within one
period (dead-beat), the response between samples is the open-loop plant's, and the loop
leans on an exact model (docs/controller.md has the measured table)."""


def min_rate_hz(poles_rad_s: tuple[complex, ...] | list[complex]) -> float:
    """Lowest control rate [Hz] at which every pole s satisfies |s|·T ≤
    :data:`MAX_POLE_PERIOD_PRODUCT` (|s|/π for the fastest pole)."""
    return max(abs(p) for p in poles_rad_s) / MAX_POLE_PERIOD_PRODUCT


def check_rate(rate_hz: float, poles_rad_s: tuple[complex, ...] | list[complex], *,
               what: str = "poles") -> None:
    """Raise ParameterError naming the rate and the poles if ``rate_hz`` is below
    :func:`min_rate_hz` of ``poles_rad_s`` [rad/s]."""
    low = min_rate_hz(poles_rad_s)
    if rate_hz < low * (1.0 - 1e-12):
        shown = ", ".join(f"{complex(p).real:g}" if complex(p).imag == 0 else
                          f"{complex(p):.4g}" for p in poles_rad_s)
        fastest = max(abs(p) for p in poles_rad_s)
        raise ParameterError(
            f"controller.rate_hz = {rate_hz:g} Hz is too slow for the {what} [{shown}] "
            f"rad/s: the fastest ({fastest:g} rad/s) needs a rate of at least "
            f"{fastest:g}/pi = {low:.4g} Hz (twice its frequency, Nyquist)")


def _poles(name: str, values: tuple[float, ...], count: tuple[int, ...]) -> tuple[float, ...]:
    if not isinstance(values, (tuple, list)) or len(values) not in count:
        raise ParameterError(
            f"{name} must be a list of {' or '.join(map(str, count))} real poles [rad/s], "
            f"got {values!r}")
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or v >= 0:
            raise ParameterError(f"{name} must be finite and negative (stable) [rad/s], got {v!r}")
        out.append(float(v))
    return tuple(out)


def _positive(name: str, value: float, *, high: float = math.inf) -> float:
    return validation.number(value, name, low=0.0, high=high, low_open=True,
                             error=ParameterError)


@dataclass(frozen=True, kw_only=True)
class ControllerConfig:
    """Settings of the controller.

    Attributes:
        rate_hz: control rate [Hz]; the voltage is held between updates.
        type: which controller runs: ``"paper"`` (default: the cascaded controller of these
            settings), ``"kanayama"``, ``"mpc"``, ``"module:Class"`` or ``"file.py:Class"``
            (see docs/controllers.md).
        options: the ``[controller.options]`` table, given as a dict to the controller's
            constructor (the paper's controller takes none: its settings are the keys below).

    The remaining attributes are the settings of the paper's cascaded controller:

        outer_poles: closed-loop poles of the outer loop [rad/s]: 2 (the same for X and Y) or
            4 (X pair, then Y pair); real and negative.
        inner_poles: the 6 closed-loop poles of the augmented inner loop, eq. (21) [rad/s].
        inner_design: ``"place"`` (pole placement, the paper) or ``"lqr"``.
        lqr_q: diagonal state weights of the LQR design, 6 values for [e_ν, e_ω, i_R, ω_R,
            i_L, ω_L] (integrated-error and motor-state units).
        lqr_r: input weight of the LQR design (same for both voltages) [1/V²].
        nu_min_m_s: speed below which 1/ν is regularised [m/s].
        omega_max_rad_s: bound on the commanded yaw rate [rad/s].
        traction_fraction: share of the wheels' friction (and of the acceleration at which
            the caster would lift) the commanded ν̇, ω̇ may use, in (0, 1]
            (:mod:`ddwmr_twin.controllers.limits`).
        voltage_fraction: share of the supply voltage the commanded motion may need in
            steady state, in (0, 1]; the rest is the inner loop's headroom.
        accel_max_m_s2: optional further bound on |ν̇| [m/s²]; ``None``: only the derived
            bounds.
        yaw_accel_max_rad_s2: optional further bound on |ω̇| [rad/s²]; ``None``: only the
            derived bounds.
        speed_max_m_s: bound on the commanded forward speed ν [m/s] (the supply's own bound,
            ``voltage_fraction`` of the top speed, also applies).
        allow_reverse: let the outer loop command ν < 0 (drive backwards).
        stop_radius_m: when the reference is at rest (speed < 1 mm/s) and the robot is within
            this distance of it, the outer loop brings the robot to rest and turns it to the
            reference's last heading instead of chasing millimetres, which at ν ≈ 0 would
            mean turning on the spot (Brockett: no smooth static law stabilises a pose); it
            resumes tracking when the reference moves or the robot is pushed beyond twice
            this distance [m].
        goal_radius_m: when the reference has come to rest (after moving) and the robot is
            within this distance of it, the robot no longer steers toward it (which near
            ν = 0 is a turn on the spot, up to a full turn for a robot a centimetre past the
            goal): it moves straight along its heading toward the point of that line nearest
            the goal (backwards only with ``allow_reverse``; without it a robot past the goal
            stops), and turns only to the reference's last heading (or, with
            ``allow_reverse``, to whichever of it and its opposite is nearer) [m]. Outside
            twice this distance the tracking law resumes. Default 0.05 m; a scenario with a
            user's robot (``[robot]``) defaults to a quarter of its half-track.
        velocity_feedback: speed used for Ẋ = ν cos θ, Ẏ = ν sin θ in the outer loop:
            ``"model"`` (default: the dynamic-extension state ν passed through the nominal
            inner loop's dominant pole, i.e. the speed the robot is expected to have while
            the inner loop lags; independent of the plant's uncertain wheel radii),
            ``"command"`` (the dynamic-extension state itself, the paper's eq. 8) or
            ``"measured"`` (from the wheel speeds and the nominal radii).
    """

    rate_hz: float = 500.0
    outer_poles: tuple[float, ...] = (-5.0, -6.0)
    inner_poles: tuple[float, ...] = (-50.0, -52.0, -80.0, -84.0, -120.0, -124.0)
    inner_design: str = "place"
    lqr_q: tuple[float, ...] = (4.0e4, 1.0e4, 0.0, 1.0e-3, 0.0, 1.0e-3)
    lqr_r: float = 1.0e-2
    nu_min_m_s: float = 0.05
    omega_max_rad_s: float = 4.0
    traction_fraction: float = 0.8
    voltage_fraction: float = 0.9
    accel_max_m_s2: float | None = None
    yaw_accel_max_rad_s2: float | None = None
    speed_max_m_s: float = 1.2
    allow_reverse: bool = False
    stop_radius_m: float = 0.005
    goal_radius_m: float = 0.05
    velocity_feedback: str = "model"
    type: str = "paper"
    options: dict[str, Any] = field(default_factory=dict, hash=False)

    def __post_init__(self) -> None:
        _positive("controller.rate_hz", self.rate_hz, high=1e5)
        parse_controller_type(self.type)
        if not isinstance(self.options, dict):
            raise ParameterError(f"[controller.options] must be a table, got {self.options!r}")
        if self.type == "paper" and self.options:
            raise ParameterError(
                "[controller.options] is for the other controllers: the paper controller's "
                "settings are the [controller] keys (outer_poles, inner_poles, ...); got "
                f"options {', '.join(map(repr, self.options))}")
        object.__setattr__(self, "outer_poles",
                           _poles("controller.outer_poles", self.outer_poles, (2, 4)))
        object.__setattr__(self, "inner_poles",
                           _poles("controller.inner_poles", self.inner_poles, (6,)))
        if self.inner_design not in DESIGNS:
            raise ParameterError(f"controller.inner_design {self.inner_design!r} is unknown; "
                                 f"accepted: {', '.join(DESIGNS)}")
        if not isinstance(self.lqr_q, (tuple, list)) or len(self.lqr_q) != 6 or any(
                isinstance(q, bool) or not isinstance(q, (int, float)) or not math.isfinite(q)
                or q < 0 for q in self.lqr_q):
            raise ParameterError(
                f"controller.lqr_q must be 6 finite non-negative weights, got {self.lqr_q!r}")
        object.__setattr__(self, "lqr_q", tuple(float(q) for q in self.lqr_q))
        _positive("controller.lqr_r", self.lqr_r, high=1e12)
        _positive("controller.nu_min_m_s", self.nu_min_m_s, high=10.0)
        _positive("controller.omega_max_rad_s", self.omega_max_rad_s, high=1e3)
        validation.number(self.traction_fraction, "controller.traction_fraction", low=0.0,
                          high=1.0, low_open=True, error=ParameterError)
        validation.number(self.voltage_fraction, "controller.voltage_fraction", low=0.0,
                          high=1.0, low_open=True, error=ParameterError)
        if self.accel_max_m_s2 is not None:
            _positive("controller.accel_max_m_s2", self.accel_max_m_s2, high=1e3)
        if self.yaw_accel_max_rad_s2 is not None:
            _positive("controller.yaw_accel_max_rad_s2", self.yaw_accel_max_rad_s2, high=1e5)
        _positive("controller.speed_max_m_s", self.speed_max_m_s, high=100.0)
        _positive("controller.stop_radius_m", self.stop_radius_m, high=10.0)
        _positive("controller.goal_radius_m", self.goal_radius_m, high=100.0)
        if self.inner_design == "place":
            check_rate(self.rate_hz, self.outer_poles + self.inner_poles,
                       what="closed-loop poles")
        else:
            check_rate(self.rate_hz, self.outer_poles, what="outer-loop poles")
        if self.velocity_feedback not in VELOCITY_FEEDBACKS:
            raise ParameterError(f"controller.velocity_feedback {self.velocity_feedback!r} is "
                                 "unknown; accepted: model, command, measured")
        if not isinstance(self.allow_reverse, bool):
            raise ParameterError(
                f"controller.allow_reverse must be true or false, got {self.allow_reverse!r}")

    @property
    def period_s(self) -> float:
        """Control period T_s = 1 / rate_hz [s]."""
        return 1.0 / self.rate_hz
