"""The faults of one run: parsed from ``[[faults]]``, then applied tick by tick."""

from __future__ import annotations

import math
from typing import Any

from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.base import Plant, Reading
from ddwmr_twin.sim.faults.base import Fault
from ddwmr_twin.sim.faults.encoder_dropout import EncoderDropout
from ddwmr_twin.sim.faults.payload import Payload
from ddwmr_twin.sim.faults.push import Push
from ddwmr_twin.sim.faults.slip_patch import PatchWatcher, SlipPatch
from ddwmr_twin.sim.faults.weak_motor import WeakMotor
from ddwmr_twin.sim.result import Event

__all__ = ["FAULT_TYPES", "parse_table", "faults_of", "FaultSchedule"]

FAULT_TYPES: dict[str, type[Fault]] = {c.kind: c for c in (Payload, WeakMotor, SlipPatch, Push,
                                                           EncoderDropout)}
"""Fault classes by their ``type`` name."""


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
        cls = FAULT_TYPES[kind]
        for key in entry:
            if key not in cls.keys:
                raise ScenarioError(f"unknown key '{ctx}.{key}' for a {kind}; accepted: "
                                    f"{', '.join(cls.keys)}")
        for key in cls.required:
            if key not in entry:
                raise ScenarioError(f"{ctx}.{key} is missing (a {kind} needs "
                                    f"{', '.join(cls.required)})")
        values = {k: v for k, v in entry.items() if k != "type"}
        try:
            out.append(cls(**values))
        except ParameterError as exc:
            raise ScenarioError(f"{ctx}.{exc}") from None
    return tuple(out)


def faults_of(scenario: Any) -> tuple[Fault, ...]:
    """The faults of ``scenario`` (empty when it has none)."""
    faults = scenario.extra.get("faults", ()) if isinstance(scenario.extra, dict) else ()
    if faults is None:
        return ()
    if not isinstance(faults, (tuple, list)) or not all(isinstance(f, Fault) for f in faults):
        raise ScenarioError("scenario extra['faults'] must be a sequence of fault objects "
                            "(see ddwmr_twin.sim.faults.parse_table)")
    return tuple(faults)


def _tick(time_s: float, period_s: float) -> int:
    """First control tick at or after ``time_s``."""
    return max(0, math.ceil(time_s / period_s - 1e-9))


class FaultSchedule:
    """The faults of one run, applied tick by tick (built by :func:`ddwmr_twin.sim.loop.run`).

    Each fault starts at the first control tick at or after its ``time_s`` and, if it has a
    duration, ends at the first tick at or after ``time_s + duration_s``. What the active
    faults declare is combined here: voltage factors multiply per side, pushes add up, reading
    corruptions apply in file order.

    Args:
        faults: the faults.
        period_s: control period T_s [s].
        plant_kind: ``"mujoco"`` or ``"analytic"`` (slip patches need MuJoCo).
        params: the plant's parameters (track width for the wheel positions).

    Raises:
        ScenarioError: a fault the plant cannot represent.
    """

    def __init__(self, faults: tuple[Fault, ...], *, period_s: float, plant_kind: str,
                 params: RobotParams) -> None:
        self.faults = tuple(faults)
        self._ts = float(period_s)
        for i, f in enumerate(self.faults):
            if f.mujoco_only and plant_kind != "mujoco":
                raise ScenarioError(f"faults[{i}] ({f.kind}) needs plant 'mujoco': the analytic "
                                    "model rolls without slip and has no floor")
        patches = [(i, f) for i, f in enumerate(self.faults) if isinstance(f, SlipPatch)]
        self._patches = PatchWatcher(patches, half_track_m=params.half_track_m) \
            if patches else None
        self._actions: dict[int, list[tuple[bool, int]]] = {}
        for i, f in enumerate(self.faults):
            self._actions.setdefault(_tick(f.time_s, self._ts), []).append((True, i))
            end = f.end_s
            if end is not None:
                self._actions.setdefault(_tick(end, self._ts), []).append((False, i))
        self._active: set[int] = set()
        self._factor = (1.0, 1.0)
        self._corrupting: list[Fault] = []
        self._held = (0.0, 0.0)
        self.plant: Plant | None = None
        self.events: list[Event] = []
        self.has_dropout = any(f.corrupts_readings for f in self.faults)
        """Some fault corrupts the readings."""

    def spec_edits(self) -> list[Any]:
        """MjSpec edits for the MuJoCo plant (the slip patches' visual boxes)."""
        return [self._patches.add_geoms] if self._patches is not None else []

    def bind(self, plant: Plant) -> None:
        """Attach to the plant of the run (after its reset)."""
        self.plant = plant
        if self._patches is not None:
            self._patches.bind(plant)
        for f in self.faults:
            if f.plant_method is not None and not hasattr(plant, f.plant_method):
                raise ScenarioError(f"plant {plant.name!r} cannot take a {f.kind} fault")

    def step(self, k: int, r: Reading) -> None:
        """Apply what starts or ends at tick ``k`` (t = k·T_s), given the true reading."""
        todo = self._actions.get(k)
        if todo:
            t = k * self._ts
            for starting, i in todo:
                f = self.faults[i]
                if starting:
                    self._active.add(i)
                    self._refresh_corrupting()
                    self.events.append(f.start(self, t))
                elif i in self._active:
                    self._active.discard(i)
                    self._refresh_corrupting()
                    self.events.append(f.stop(self, t))
        if self._patches is not None:
            self._patches.watch(k * self._ts, r, self._active, self.events)

    def _active_faults(self) -> list[Fault]:
        return [self.faults[j] for j in sorted(self._active)]

    def _refresh_corrupting(self) -> None:
        self._corrupting = [f for f in self._active_faults() if f.corrupts_readings]

    def update_voltage_factors(self) -> None:
        """Recombine the voltage factors of the active faults (product per side)."""
        fr = fl = 1.0
        for f in self._active_faults():
            a, b = f.voltage_factors()
            fr *= a
            fl *= b
        self._factor = (fr, fl)

    def update_wrench(self) -> None:
        """Recombine the pushes of the active faults (sum) and hold them on the plant."""
        fx = fy = tz = 0.0
        for f in self._active_faults():
            w = f.wrench()
            if w is not None:
                fx += w[0]
                fy += w[1]
                tz += w[2]
        self.plant.set_external_wrench(fx, fy, tz)  # type: ignore[union-attr]

    def voltage(self, u: tuple[float, float]) -> tuple[float, float]:
        """The terminal voltages the drivers deliver for the command ``u`` [V]."""
        fr, fl = self._factor
        if fr == 1.0 and fl == 1.0:
            return u
        return (fr * u[0], fl * u[1])

    def corrupt(self, m: Reading) -> Reading:
        """The measured reading ``m`` after the active corruptions (e.g. dropouts)."""
        if not self._corrupting:
            self._held = (m.wheel_speed_right_rad_s, m.wheel_speed_left_rad_s)
            return m
        for f in self._corrupting:
            m = f.corrupt(m, self._held)
        return m
