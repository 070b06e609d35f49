"""Faults and disturbances scheduled in a scenario, and the figures that show their effect
(docs/realism.md).

A scenario lists them as an array of tables; every fault has a ``type`` and a start time
``time_s`` [s] (applied at the first control tick at or after it), and some a
``duration_s`` [s] (absent: until the end of the run)::

    [[faults]]
    type = "payload"            # a mass rigidly added to the chassis
    time_s = 10.0
    mass_kg = 5.0
    offset_m = [0.1, 0.0, 0.05] # chassis frame: ahead of the axle, left, above the wheel centre

    [[faults]]
    type = "weak_motor"         # one motor driver delivers only a fraction of the voltage
    time_s = 10.0
    side = "right"
    voltage_factor = 0.6        # [0, 1]
    duration_s = 5.0            # optional

    [[faults]]
    type = "slip_patch"         # a low-friction patch of floor (MuJoCo only)
    center_m = [1.2, 0.3]
    size_m = [0.3, 0.6]         # side lengths along X, Y
    friction = 0.02
    time_s = 0.0                # optional: slippery from then on
    duration_s = 5.0            # optional

    [[faults]]
    type = "push"               # a horizontal force on the chassis (and a yaw torque)
    time_s = 10.0
    force_n = [0.0, 40.0]       # world frame [N], at the chassis centre of mass
    torque_nm = 0.0             # optional
    duration_s = 0.2

    [[faults]]
    type = "encoder_dropout"    # the wheel-speed reading freezes or reads 0
    time_s = 10.0
    duration_s = 0.5
    side = "both"               # "right" | "left" | "both"
    reading = "hold"            # "hold" (last value) | "zero"

Each fault logs an :class:`~ddwmr_twin.result.Event` when it starts (kind = its type) and,
if it has a duration, when it ends (kind ``<type>_end``); a slip patch logs
``slip_patch`` each time a wheel enters it while it is slippery and ``slip_patch_exit`` when
both wheels have left it. :func:`fault_metrics` gives, per fault event, the peak tracking
error after it and the time to recover into a band.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.params import RobotParams
from ddwmr_twin.plant import Plant, Reading
from ddwmr_twin.result import Event, SimulationResult

__all__ = ["Payload", "WeakMotor", "SlipPatch", "Push", "EncoderDropout",
           "Fault", "FAULT_TYPES", "parse_table", "faults_of", "FaultSchedule",
           "fault_metrics"]

SIDES = ("right", "left")
DROPOUT_SIDES = ("right", "left", "both")
DROPOUT_READINGS = ("hold", "zero")
_MAX_TIME = 1e6


def _num(where: str, value: Any, low: float, high: float, *, low_open: bool = False) -> float:
    return validation.number(value, where, low=low, high=high, low_open=low_open,
                             error=ParameterError)


def _vec(where: str, value: Any, n: int, low: float, high: float, *,
         low_open: bool = False) -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise ParameterError(f"{where} must be a list of {n} numbers, got {value!r}")
    return tuple(_num(f"{where}[{i}]", v, low, high, low_open=low_open)
                 for i, v in enumerate(value))


def _choice(where: str, value: Any, choices: tuple[str, ...]) -> str:
    return validation.choice(value, where, choices, error=ParameterError)


def _duration(where: str, value: Any, high: float = _MAX_TIME) -> float | None:
    return None if value is None else _num(where, value, 0.0, high, low_open=True)


@dataclass(frozen=True, kw_only=True)
class Payload:
    """A point mass rigidly added to the chassis at ``time_s`` (for the rest of the run).

    Attributes:
        time_s: when it is added [s].
        mass_kg: its mass [kg], in (0, 1000].
        offset_m: its position in the chassis frame [m]: x forward from the axle midpoint,
            y to the left, z up from the wheel-centre height; each in [-1, 1].
    """

    kind: ClassVar[str] = "payload"
    time_s: float
    mass_kg: float
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.05)

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", _num("time_s", self.time_s, 0.0, _MAX_TIME))
        object.__setattr__(self, "mass_kg", _num("mass_kg", self.mass_kg, 0.0, 1000.0,
                                                 low_open=True))
        object.__setattr__(self, "offset_m", _vec("offset_m", self.offset_m, 3, -1.0, 1.0))

    def describe(self) -> str:
        """One line for people."""
        x, y, z = self.offset_m
        return (f"payload of {self.mass_kg:g} kg added at ({x:g}, {y:g}, {z:g}) m on the "
                "chassis")


@dataclass(frozen=True, kw_only=True)
class WeakMotor:
    """From ``time_s``, one side's motor driver delivers only ``voltage_factor`` × the
    commanded terminal voltage (a failing H-bridge, a sagging supply rail on that side).

    Attributes:
        time_s: start [s].
        side: ``"right"`` or ``"left"``.
        voltage_factor: applied / commanded voltage, in [0, 1] (0: the motor gets 0 V).
        duration_s: how long [s]; ``None``: to the end of the run.
    """

    kind: ClassVar[str] = "weak_motor"
    time_s: float
    side: str
    voltage_factor: float
    duration_s: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", _num("time_s", self.time_s, 0.0, _MAX_TIME))
        _choice("side", self.side, SIDES)
        object.__setattr__(self, "voltage_factor",
                           _num("voltage_factor", self.voltage_factor, 0.0, 1.0))
        object.__setattr__(self, "duration_s", _duration("duration_s", self.duration_s))

    def describe(self) -> str:
        """One line for people."""
        until = f" for {self.duration_s:g} s" if self.duration_s is not None else ""
        return (f"{self.side} motor driver weakened to {self.voltage_factor * 100:g} % of the "
                f"commanded voltage{until}")


@dataclass(frozen=True, kw_only=True)
class SlipPatch:
    """A rectangle of floor (axis-aligned) with low friction; MuJoCo plant only.

    While a wheel's contact point (the axle midpoint ± the half track, across the heading) is
    on the patch, that wheel's contact friction is the patch's: the twin switches the wheel
    geom's sliding friction (``model.geom_friction``; the wheels have contact priority 1 over
    the floor's 0, so theirs governs the contact) at every control tick, and back to
    ``wheel_friction`` off the patch. The floor stays one plane, so there is no seam or step
    at the patch's edge. The patch is drawn as a thin visual box (no collision).
    Overlapping patches: the first one listed owns the overlap.

    Attributes:
        center_m: centre (X, Y) in the world frame [m], each in [-4, 4] (the floor is ±5 m).
        size_m: side lengths along X and Y [m], each in (0, 2].
        friction: sliding friction coefficient on the patch [-], in (0, 10].
        time_s: when it becomes slippery [s] (default 0: from the start).
        duration_s: how long it stays slippery [s]; ``None``: to the end.
    """

    kind: ClassVar[str] = "slip_patch"
    center_m: tuple[float, float]
    size_m: tuple[float, float]
    friction: float = 0.02
    time_s: float = 0.0
    duration_s: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", _vec("center_m", self.center_m, 2, -4.0, 4.0))
        object.__setattr__(self, "size_m", _vec("size_m", self.size_m, 2, 0.0, 2.0,
                                                low_open=True))
        object.__setattr__(self, "friction", _num("friction", self.friction, 0.0, 10.0,
                                                  low_open=True))
        object.__setattr__(self, "time_s", _num("time_s", self.time_s, 0.0, _MAX_TIME))
        object.__setattr__(self, "duration_s", _duration("duration_s", self.duration_s))

    def contains(self, x: float, y: float) -> bool:
        """Whether the floor point (x, y) [m] is on the patch."""
        (cx, cy), (sx, sy) = self.center_m, self.size_m
        return abs(x - cx) <= 0.5 * sx and abs(y - cy) <= 0.5 * sy

    def describe(self) -> str:
        """One line for people."""
        (cx, cy), (sx, sy) = self.center_m, self.size_m
        return (f"low-friction patch (μ = {self.friction:g}) {sx:g} × {sy:g} m at "
                f"({cx:g}, {cy:g}) m")


@dataclass(frozen=True, kw_only=True)
class Push:
    """A horizontal force on the chassis (at its centre of mass) and a yaw torque, held for
    ``duration_s`` (an impulse of force × duration).

    Attributes:
        time_s: start [s].
        force_n: force (F_X, F_Y) in the world frame [N], each in [-10⁴, 10⁴].
        torque_nm: yaw torque [N·m], in [-10⁴, 10⁴].
        duration_s: how long [s], in (0, 100].
    """

    kind: ClassVar[str] = "push"
    time_s: float
    force_n: tuple[float, float]
    torque_nm: float = 0.0
    duration_s: float = 0.2

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", _num("time_s", self.time_s, 0.0, _MAX_TIME))
        object.__setattr__(self, "force_n", _vec("force_n", self.force_n, 2, -1e4, 1e4))
        object.__setattr__(self, "torque_nm", _num("torque_nm", self.torque_nm, -1e4, 1e4))
        object.__setattr__(self, "duration_s", _num("duration_s", self.duration_s, 0.0,
                                                    100.0, low_open=True))

    def describe(self) -> str:
        """One line for people."""
        fx, fy = self.force_n
        tq = f" and {self.torque_nm:g} N·m yaw torque" if self.torque_nm else ""
        return (f"push of ({fx:g}, {fy:g}) N{tq} for {self.duration_s:g} s (impulse "
                f"{math.hypot(fx, fy) * self.duration_s:g} N·s)")


@dataclass(frozen=True, kw_only=True)
class EncoderDropout:
    """The wheel-speed reading of one or both sides drops out for ``duration_s``.

    Attributes:
        time_s: start [s].
        duration_s: how long [s], in (0, 10⁶].
        side: ``"right"``, ``"left"`` or ``"both"``.
        reading: ``"hold"`` (the last value before the dropout) or ``"zero"``.
    """

    kind: ClassVar[str] = "encoder_dropout"
    time_s: float
    duration_s: float
    side: str = "both"
    reading: str = "hold"

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_s", _num("time_s", self.time_s, 0.0, _MAX_TIME))
        object.__setattr__(self, "duration_s", _num("duration_s", self.duration_s, 0.0,
                                                    _MAX_TIME, low_open=True))
        _choice("side", self.side, DROPOUT_SIDES)
        _choice("reading", self.reading, DROPOUT_READINGS)

    def describe(self) -> str:
        """One line for people."""
        what = "holds its last value" if self.reading == "hold" else "reads 0"
        sides = "both wheel-speed readings" if self.side == "both" else \
            f"{self.side} wheel-speed reading"
        return f"{sides} drop out for {self.duration_s:g} s ({what})"


Fault = Payload | WeakMotor | SlipPatch | Push | EncoderDropout
FAULT_TYPES: dict[str, type] = {c.kind: c for c in (Payload, WeakMotor, SlipPatch, Push,
                                                    EncoderDropout)}
"""Fault classes by their ``type`` name."""

_KEYS: dict[str, tuple[str, ...]] = {
    "payload": ("type", "time_s", "mass_kg", "offset_m"),
    "weak_motor": ("type", "time_s", "side", "voltage_factor", "duration_s"),
    "slip_patch": ("type", "time_s", "center_m", "size_m", "friction", "duration_s"),
    "push": ("type", "time_s", "force_n", "torque_nm", "duration_s"),
    "encoder_dropout": ("type", "time_s", "duration_s", "side", "reading"),
}
_REQUIRED: dict[str, tuple[str, ...]] = {
    "payload": ("time_s", "mass_kg"),
    "weak_motor": ("time_s", "side", "voltage_factor"),
    "slip_patch": ("center_m", "size_m"),
    "push": ("time_s", "force_n"),
    "encoder_dropout": ("time_s", "duration_s"),
}


def parse_table(table: Any) -> tuple[Fault, ...]:
    """Validate the ``[[faults]]`` array of a scenario into fault objects (in file order).

    Raises ScenarioError naming the entry and key (``faults[2].mass_kg``) and the accepted
    values.
    """
    if isinstance(table, dict):
        raise ScenarioError("faults must be an array of tables ([[faults]] entries, each with "
                            f"a type: {', '.join(FAULT_TYPES)})")
    if not isinstance(table, list):
        raise ScenarioError(f"faults must be an array of tables [[faults]], got {table!r}")
    out: list[Fault] = []
    for i, entry in enumerate(table):
        ctx = f"faults[{i}]"
        if not isinstance(entry, dict):
            raise ScenarioError(f"{ctx} must be a table, got {entry!r}")
        kind = entry.get("type")
        if not isinstance(kind, str) or kind not in FAULT_TYPES:
            raise ScenarioError(f"{ctx}.type {kind!r} is unknown; accepted: "
                                f"{', '.join(FAULT_TYPES)}")
        accepted = _KEYS[kind]
        for key in entry:
            if key not in accepted:
                raise ScenarioError(f"unknown key '{ctx}.{key}' for a {kind}; accepted: "
                                    f"{', '.join(accepted)}")
        for key in _REQUIRED[kind]:
            if key not in entry:
                raise ScenarioError(f"{ctx}.{key} is missing (a {kind} needs "
                                    f"{', '.join(_REQUIRED[kind])})")
        values = {k: v for k, v in entry.items() if k != "type"}
        try:
            out.append(FAULT_TYPES[kind](**values))
        except ParameterError as exc:
            raise ScenarioError(f"{ctx}.{exc}") from None
    return tuple(out)


def faults_of(scenario: Any) -> tuple[Fault, ...]:
    """The faults of ``scenario`` (empty when it has none)."""
    faults = scenario.extra.get("faults", ()) if isinstance(scenario.extra, dict) else ()
    if faults is None:
        return ()
    if not isinstance(faults, (tuple, list)) or not all(
            isinstance(f, tuple(FAULT_TYPES.values())) for f in faults):
        raise ScenarioError("scenario extra['faults'] must be a sequence of fault objects "
                            "(see ddwmr_twin.faults.parse_table)")
    return tuple(faults)


def _tick(time_s: float, period_s: float) -> int:
    """First control tick at or after ``time_s``."""
    return max(0, math.ceil(time_s / period_s - 1e-9))


def _patch_name(i: int) -> str:
    return f"slip_patch_{i}"


class FaultSchedule:
    """The faults of one run, applied tick by tick (built by
    :func:`ddwmr_twin.simulation.run`).

    Args:
        faults: the faults.
        period_s: control period T_s [s].
        plant_kind: ``"mujoco"`` or ``"analytic"`` (slip patches need MuJoCo).
        params: the plant's parameters (track width for the wheel positions, wheel contact).

    Raises:
        ScenarioError: a fault the plant cannot represent.
    """

    def __init__(self, faults: tuple[Fault, ...], *, period_s: float, plant_kind: str,
                 params: RobotParams) -> None:
        self.faults = tuple(faults)
        self._ts = float(period_s)
        self._params = params
        self._patches = [(i, f) for i, f in enumerate(self.faults) if isinstance(f, SlipPatch)]
        if self._patches and plant_kind != "mujoco":
            i = self._patches[0][0]
            raise ScenarioError(f"faults[{i}] (slip_patch) needs plant 'mujoco': the analytic "
                                "model rolls without slip and has no floor")
        self._actions: dict[int, list[tuple[str, int]]] = {}
        for i, f in enumerate(self.faults):
            k_on = _tick(f.time_s, self._ts)
            self._actions.setdefault(k_on, []).append(("on", i))
            dur = getattr(f, "duration_s", None)
            if dur is not None:
                self._actions.setdefault(_tick(f.time_s + dur, self._ts), []).append(("off", i))
        self._active: set[int] = set()
        self._factor = [1.0, 1.0]
        self._drop: dict[int, EncoderDropout] = {}
        self._held = [0.0, 0.0]
        self._on_patch = [False] * len(self._patches)
        self._plant: Plant | None = None
        self._wheel_geoms: list[int] = []
        self._wheel_mu0: list[float] = []
        self._wheel_mu: list[float] = []
        self.events: list[Event] = []

    @property
    def empty(self) -> bool:
        """No faults at all."""
        return not self.faults

    @property
    def has_dropout(self) -> bool:
        """Some fault corrupts the readings."""
        return any(isinstance(f, EncoderDropout) for f in self.faults)

    def spec_edits(self) -> list[Any]:
        """MjSpec edits for the MuJoCo plant (the slip patches)."""
        if not self._patches:
            return []
        return [self._add_patches]

    def _add_patches(self, spec: Any) -> None:
        """A thin visual box per patch, just above the floor (no collision)."""
        import mujoco

        for i, f in self._patches:
            (cx, cy), (sx, sy) = f.center_m, f.size_m
            spec.worldbody.add_geom(
                name=_patch_name(i), type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.5 * sx, 0.5 * sy, 0.0005], pos=[cx, cy, 0.0005],
                contype=0, conaffinity=0, rgba=[0.35, 0.65, 0.95, 0.6])

    def bind(self, plant: Plant) -> None:
        """Attach to the plant of the run (after its reset)."""
        self._plant = plant
        if self._patches:
            import mujoco

            model = plant.model  # type: ignore[attr-defined]
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{side}_wheel_contact")
                   for side in SIDES]
            if min(ids) < 0:
                raise ScenarioError("the MuJoCo model has no wheel contact geoms for the slip "
                                    "patch (right_wheel_contact, left_wheel_contact)")
            self._wheel_geoms = ids
            self._wheel_mu0 = [float(model.geom_friction[g, 0]) for g in ids]
            self._wheel_mu = list(self._wheel_mu0)
        for name in ("set_external_wrench", "add_payload"):
            needs = {"set_external_wrench": Push, "add_payload": Payload}[name]
            if any(isinstance(f, needs) for f in self.faults) and not hasattr(plant, name):
                raise ScenarioError(f"plant {plant.name!r} cannot take a {needs.kind} fault")

    def step(self, k: int, r: Reading) -> None:
        """Apply what starts or ends at tick ``k`` (t = k·T_s), given the true reading."""
        todo = self._actions.get(k)
        if todo:
            t = k * self._ts
            for what, i in todo:
                if what == "on":
                    self._start(i, t)
                else:
                    self._stop(i, t)
        if self._patches:
            self._watch_patches(k * self._ts, r)

    def _start(self, i: int, t: float) -> None:
        f = self.faults[i]
        plant = self._plant
        self._active.add(i)
        if isinstance(f, Payload):
            plant.add_payload(f.mass_kg, f.offset_m)  # type: ignore[union-attr]
        elif isinstance(f, WeakMotor):
            self._update_factors()
        elif isinstance(f, Push):
            self._update_wrench()
        elif isinstance(f, SlipPatch):
            self.events.append(Event(t, "slip_patch_on", f"{f.describe()} is slippery"))
            return
        elif isinstance(f, EncoderDropout):
            self._drop[i] = f
        self.events.append(Event(t, f.kind, f.describe()))

    def _stop(self, i: int, t: float) -> None:
        f = self.faults[i]
        if i not in self._active:
            return
        self._active.discard(i)
        if isinstance(f, WeakMotor):
            self._update_factors()
        elif isinstance(f, Push):
            self._update_wrench()
        elif isinstance(f, EncoderDropout):
            self._drop.pop(i, None)
        self.events.append(Event(t, f"{f.kind}_end", f"end of: {f.describe()}"))

    def _update_factors(self) -> None:
        fac = [1.0, 1.0]
        for j in self._active:
            f = self.faults[j]
            if isinstance(f, WeakMotor):
                fac[SIDES.index(f.side)] *= f.voltage_factor
        self._factor = fac

    def _update_wrench(self) -> None:
        fx = fy = tz = 0.0
        for j in self._active:
            f = self.faults[j]
            if isinstance(f, Push):
                fx += f.force_n[0]
                fy += f.force_n[1]
                tz += f.torque_nm
        self._plant.set_external_wrench(fx, fy, tz)  # type: ignore[union-attr]

    def _watch_patches(self, t: float, r: Reading) -> None:
        """Set each wheel's friction from the patch under it; log entries and exits."""
        w = self._params.half_track_m
        c, s = math.cos(r.theta_rad), math.sin(r.theta_rad)
        wheels = ((r.x_m + w * s, r.y_m - w * c), (r.x_m - w * s, r.y_m + w * c))
        under: list[SlipPatch | None] = [None, None]
        for j, (i, f) in enumerate(self._patches):
            active = i in self._active
            on = [side for side, (x, y) in zip(SIDES, wheels, strict=True)
                  if active and f.contains(x, y)]
            for side in on:
                k = SIDES.index(side)
                if under[k] is None:
                    under[k] = f
            if on and not self._on_patch[j]:
                self.events.append(Event(t, "slip_patch", f"{' and '.join(on)} wheel entered "
                                         f"the {f.describe()}"))
            elif not on and self._on_patch[j] and active:   # (an ending patch logs _end)
                self.events.append(Event(t, "slip_patch_exit",
                                         f"both wheels left the {f.describe()}"))
            self._on_patch[j] = bool(on)
        model = self._plant.model  # type: ignore[union-attr]
        for k in (0, 1):
            patch = under[k]
            mu = patch.friction if patch is not None else self._wheel_mu0[k]
            if mu != self._wheel_mu[k]:
                model.geom_friction[self._wheel_geoms[k], 0] = mu
                self._wheel_mu[k] = mu

    def voltage(self, u: tuple[float, float]) -> tuple[float, float]:
        """The terminal voltages the drivers deliver for the command ``u`` [V]."""
        fr, fl = self._factor
        if fr == 1.0 and fl == 1.0:
            return u
        return (fr * u[0], fl * u[1])

    def corrupt(self, m: Reading) -> Reading:
        """The measured reading ``m`` after the active dropouts."""
        if not self._drop:
            self._held = [m.wheel_speed_right_rad_s, m.wheel_speed_left_rad_s]
            return m
        wr, wl = m.wheel_speed_right_rad_s, m.wheel_speed_left_rad_s
        for f in self._drop.values():
            value_r = self._held[0] if f.reading == "hold" else 0.0
            value_l = self._held[1] if f.reading == "hold" else 0.0
            if f.side in ("right", "both"):
                wr = value_r
            if f.side in ("left", "both"):
                wl = value_l
        return m._replace(wheel_speed_right_rad_s=wr, wheel_speed_left_rad_s=wl)


# ----------------------------------------------------------------------------------- metrics

_METRIC_KINDS = ("payload", "weak_motor", "slip_patch", "push", "encoder_dropout")


def fault_metrics(result: SimulationResult, *, band_m: float = 0.01) -> dict[str, Any]:
    """Per-fault figures of a closed-loop run, JSON-ready.

    For every fault event (kinds ``payload``, ``weak_motor``, ``slip_patch`` (a wheel entering
    the patch), ``push``, ``encoder_dropout``; not the ``*_end`` / ``*_exit`` markers), over
    the window from the event to the next fault event (or the end of the run):

    - ``error_at_event_m``: position error ‖(X, Y) − (X_ref, Y_ref)‖ at the event [m];
    - ``peak_position_error_m`` and ``peak_time_s``: its maximum in the window [m, s];
    - ``peak_heading_error_rad``: the largest |θ − θ_ref| (modulo whole turns) [rad];
    - ``recovery_time_s``: time from the event until the position error is back within
      ``band_m`` for good (to the window's end); 0 if it never left the band; ``None`` if it
      is outside the band at the window's end.

    Returns ``{"band_m": band_m, "events": [ {kind, time_s, description, ...}, ... ]}``
    (an empty list in open loop or without faults).
    """
    out: dict[str, Any] = {"band_m": float(band_m), "events": []}
    if result.mode != "tracking":
        return out
    events = [e for e in result.events if e.kind in _METRIC_KINDS]
    t = result.time_s
    ep = np.hypot(result.x_m - result.x_ref_m, result.y_m - result.y_ref_m)
    et = np.abs(np.remainder(result.theta_rad - result.theta_ref_rad + math.pi,
                             2.0 * math.pi) - math.pi)
    for j, e in enumerate(events):
        t_end = events[j + 1].time_s if j + 1 < len(events) else math.inf
        sel = np.nonzero((t >= e.time_s - 1e-12) & (t < t_end - 1e-12))[0]
        if sel.size == 0:
            continue
        w_ep, w_t = ep[sel], t[sel]
        ipk = int(np.argmax(w_ep))
        outside = np.nonzero(w_ep > band_m)[0]
        if outside.size == 0:
            recovery: float | None = 0.0
        elif outside[-1] == sel.size - 1:
            recovery = None
        else:
            recovery = round(float(w_t[outside[-1] + 1] - e.time_s), 9)
        out["events"].append({
            "kind": e.kind, "time_s": float(e.time_s), "description": e.description,
            "error_at_event_m": float(w_ep[0]),
            "peak_position_error_m": float(w_ep[ipk]), "peak_time_s": float(w_t[ipk]),
            "peak_heading_error_rad": float(et[sel].max()),
            "recovery_time_s": recovery,
        })
    return out
