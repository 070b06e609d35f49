"""What a controller lets a tuner change: its declared tunable settings, their bounds and the
scale they are searched on.

A controller class that can be tuned has a classmethod ``tunables(config)`` returning a
:class:`TuningSpace` (or a sequence of :class:`Tunable`) for the scenario's
:class:`~ddwmr_twin.controllers.config.ControllerConfig`: the paper's controller exposes its
outer and inner poles (or, with ``inner_design = "lqr"``, its LQR state weights), Kanayama's
law its three gains and its inner loop's poles. A user's class may declare its own options
the same way (``Tunable(..., options=True)``).

Each tunable is one number: a ``[controller]`` key, an element of a list-valued key
(``inner_poles[2]``), or the same of ``[controller.options]``. The search works on the unit
cube: ``u = 0`` at the tunable's ``low`` bound, ``u = 1`` at ``high``, linear in ln|value|
(``scale = "log"``: poles, gains and weights, whose useful range spans decades) or in the
value (``"linear"``). Values of one ``group`` are a set (the poles of one loop: their order
does not matter to the design), kept ordered by magnitude, slowest first, as the paper
writes them: the group's first coordinate is its slowest value's ln-magnitude and each next
one the ln-ratio to the value before (:meth:`TuningSpace.values`), so that making a whole
loop faster or slower is one coordinate of the search. Every value is rounded to
:data:`SIGNIFICANT_DIGITS` significant digits, so the gains written to a file are the gains
that were evaluated, in a readable form.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ddwmr_twin.controllers.config import MAX_POLE_PERIOD_PRODUCT, ControllerConfig
from ddwmr_twin.errors import ParameterError

__all__ = ["Tunable", "TuningSpace", "SIGNIFICANT_DIGITS", "pole_tunables", "SCALES",
           "space_of"]

SIGNIFICANT_DIGITS = 5
"""Significant digits of a tuned value (a relative step of 1e-5 at most: far below what
changes a run's figures)."""

SCALES = ("log", "linear")

RATIO_RANGE = (1.01, 4.0)
"""Default range of the ratio of two successive values of a group (the poles of a loop)
[-], widened to hold the start's ratio (the upper end at least twice it)."""

OUTER_POLE_RANGE_RAD_S = (0.5, 50.0)
"""Default search range of the outer loop's pole magnitudes [rad/s]."""
INNER_POLE_RANGE_RAD_S = (5.0, 1000.0)
"""Default search range of the inner loop's pole magnitudes [rad/s] (further capped at half
the Nyquist bound, π·rate/2)."""


@dataclass(frozen=True, kw_only=True)
class Tunable:
    """One tunable number of a controller.

    Attributes:
        key: the ``[controller]`` key (``options=False``) or ``[controller.options]`` key.
        index: the element of a list-valued key, or ``None`` for a scalar key.
        initial: the value the search starts from (the scenario's).
        low, high: the search bounds on the value, ``low < high``; for ``scale = "log"``
            both of the sign of ``initial`` and non-zero.
        scale: ``"log"`` (searched on ln|value|) or ``"linear"``.
        group: values of one group are a set, kept sorted by magnitude (``None``: alone).
        unit: the unit, for reports (e.g. ``"rad/s"``).
        options: whether ``key`` is in ``[controller.options]``.
    """

    key: str
    index: int | None = None
    initial: float
    low: float
    high: float
    scale: str = "log"
    group: str | None = None
    unit: str = ""
    options: bool = False

    def __post_init__(self) -> None:
        if self.scale not in SCALES:
            raise ParameterError(f"tunable {self.name}: scale {self.scale!r} is unknown; "
                                 f"accepted: {', '.join(SCALES)}")
        vals = (self.initial, self.low, self.high)
        if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
            raise ParameterError(f"tunable {self.name}: initial, low and high must be finite "
                                 f"numbers, got {vals}")
        if not self.low < self.high:
            raise ParameterError(f"tunable {self.name}: low {self.low!r} must be below high "
                                 f"{self.high!r}")
        if self.scale == "log" and not (self.low * self.high > 0.0):
            raise ParameterError(f"tunable {self.name}: a log-scaled range [{self.low!r}, "
                                 f"{self.high!r}] must not contain 0")
        if not self.low <= self.initial <= self.high:
            raise ParameterError(f"tunable {self.name}: initial value {self.initial!r} is "
                                 f"outside [{self.low!r}, {self.high!r}]")

    @property
    def name(self) -> str:
        """``key`` or ``key[index]``, prefixed ``options.`` for an option."""
        base = f"options.{self.key}" if self.options else self.key
        return base if self.index is None else f"{base}[{self.index}]"

    def to_unit(self, value: float) -> float:
        """``value`` on the unit scale (0 at ``low``, 1 at ``high``; :meth:`from_unit`
        inverted)."""
        if self.scale == "linear":
            return (value - self.low) / (self.high - self.low)
        a, b = math.log(abs(self.low)), math.log(abs(self.high))
        return (math.log(abs(value)) - a) / (b - a)

    def from_unit(self, u: float) -> float:
        """The value at unit coordinate ``u`` (clipped to [0, 1]), unrounded."""
        u = min(1.0, max(0.0, float(u)))
        if self.scale == "linear":
            v = self.low + u * (self.high - self.low)
        else:
            a, b = math.log(abs(self.low)), math.log(abs(self.high))
            v = math.copysign(math.exp(a + u * (b - a)), self.low)
        return self.clip(v)

    def clip(self, value: float) -> float:
        """``value`` within [low, high]."""
        return min(self.high, max(self.low, value))


def _round(v: float) -> float:
    """``v`` to :data:`SIGNIFICANT_DIGITS` significant digits (shortest repr)."""
    return float(f"{v:.{SIGNIFICANT_DIGITS}g}")


@dataclass(frozen=True)
class TuningSpace:
    """The tunables of one controller and the map between their values and its settings.

    Attributes:
        tunables: the tunables, in the order of the search's coordinates.
    """

    tunables: tuple[Tunable, ...]

    def __post_init__(self) -> None:
        if not self.tunables:
            raise ParameterError("a tuning space needs at least one tunable")
        names = [t.name for t in self.tunables]
        if len(set(names)) != len(names):
            raise ParameterError(f"tunables named twice: {names}")

    @property
    def names(self) -> tuple[str, ...]:
        """The tunables' names (:attr:`Tunable.name`), in order."""
        return tuple(t.name for t in self.tunables)

    @property
    def dimension(self) -> int:
        """Number of tunables d."""
        return len(self.tunables)

    def initial(self) -> tuple[float, ...]:
        """The starting values."""
        return tuple(float(t.initial) for t in self.tunables)

    def _groups(self) -> dict[str, list[int]]:
        """Tunable indices of each group of log-scaled tunables, in declaration order."""
        out: dict[str, list[int]] = {}
        for i, t in enumerate(self.tunables):
            if t.group is not None and t.scale == "log":
                out.setdefault(t.group, []).append(i)
        return out

    def _ratio_range(self, i: int, prev: int) -> tuple[float, float]:
        """ln-range of the ratio |v_i| / |v_prev| of two successive members of a group."""
        r0 = abs(self.tunables[i].initial) / abs(self.tunables[prev].initial)
        r0 = max(r0, 1.0)
        return math.log(min(RATIO_RANGE[0], r0)), math.log(max(RATIO_RANGE[1], 2.0 * r0))

    def initial_unit(self) -> tuple[float, ...]:
        """The starting point on the unit cube (:meth:`values` inverted; a group's values
        sorted first)."""
        unit = [t.to_unit(t.initial) for t in self.tunables]
        start = self.canonical(self.initial())
        for idx in self._groups().values():
            t0 = self.tunables[idx[0]]
            unit[idx[0]] = t0.to_unit(t0.clip(start[idx[0]]))
            for prev, i in itertools.pairwise(idx):
                a, b = self._ratio_range(i, prev)
                unit[i] = (math.log(abs(start[i]) / abs(start[prev])) - a) / (b - a)
        return tuple(min(1.0, max(0.0, u)) for u in unit)

    def values(self, unit: Sequence[float]) -> tuple[float, ...]:
        """The settings' values at unit point ``unit`` (shape (d,)), rounded to
        :data:`SIGNIFICANT_DIGITS`. An ungrouped tunable's coordinate is its value on its
        scale; a group of log-scaled values (the poles of one loop) is charted so that its
        values stay ordered: the first coordinate is the slowest value's ln-magnitude, each
        next one the ln of the ratio to the value before (within :data:`RATIO_RANGE`,
        widened to hold the start), so that scaling a whole loop is one coordinate."""
        if len(unit) != self.dimension:
            raise ParameterError(f"a point of this space has {self.dimension} coordinates, "
                                 f"got {len(unit)}")
        raw = [t.from_unit(u) for t, u in zip(self.tunables, unit, strict=True)]
        for idx in self._groups().values():
            mag = abs(raw[idx[0]])
            for prev, i in itertools.pairwise(idx):
                a, b = self._ratio_range(i, prev)
                u = min(1.0, max(0.0, float(unit[i])))
                mag = mag * math.exp(a + u * (b - a))
                raw[i] = self.tunables[i].clip(math.copysign(mag, self.tunables[i].low))
                mag = abs(raw[i])
        vals = [t.clip(_round(v)) for t, v in zip(self.tunables, raw, strict=True)]
        return self.canonical(vals)

    def canonical(self, values: Sequence[float]) -> tuple[float, ...]:
        """``values`` with each group sorted by magnitude, slowest first."""
        out = [float(v) for v in values]
        groups: dict[str, list[int]] = {}
        for i, t in enumerate(self.tunables):
            if t.group is not None:
                groups.setdefault(t.group, []).append(i)
        for idx in groups.values():
            ordered = sorted((out[i] for i in idx), key=abs)
            for i, v in zip(idx, ordered, strict=True):
                out[i] = v
        return tuple(out)

    def apply(self, config: ControllerConfig, values: Sequence[float]) -> ControllerConfig:
        """``config`` with the tunables set to ``values`` (validated as a scenario's
        ``[controller]`` table would be).

        Raises:
            ParameterError: the settings are not valid (e.g. a pole too fast for the rate).
        """
        top: dict[str, Any] = {}
        opts = dict(config.options)
        for t, v in zip(self.tunables, values, strict=True):
            table = opts if t.options else top
            if t.index is None:
                table[t.key] = float(v)
                continue
            if t.key not in table:
                current = opts.get(t.key) if t.options else getattr(config, t.key)
                if current is None:     # an option left at its default: the declared list
                    current = [u.initial for u in sorted(
                        (u for u in self.tunables if u.key == t.key and u.options),
                        key=lambda u: u.index or 0)]
                table[t.key] = list(current)
            table[t.key][t.index] = float(v)
        top = {k: (tuple(v) if isinstance(v, list) else v) for k, v in top.items()}
        opts = {k: (list(v) if isinstance(v, tuple) else v) for k, v in opts.items()}
        changes: dict[str, Any] = dict(top)
        if any(t.options for t in self.tunables):
            changes["options"] = opts
        return dataclasses.replace(config, **changes)

    def describe(self, values: Sequence[float]) -> dict[str, float]:
        """``{name: value}`` for reports."""
        return {t.name: float(v) for t, v in zip(self.tunables, values, strict=True)}


def _range(initial: float, default: tuple[float, float], cap: float) -> tuple[float, float]:
    """Magnitude range [lo, hi] of a pole: the default range, widened to hold the initial
    value with a margin, never beyond ``cap``."""
    m = abs(initial)
    lo = min(default[0], 0.5 * m)
    hi = min(cap, max(default[1], 2.0 * m))
    return lo, max(hi, m)


def pole_tunables(key: str, poles: Sequence[float], *, rate_hz: float, inner: bool,
                  options: bool = False, groups: Sequence[str] | None = None
                  ) -> tuple[Tunable, ...]:
    """Tunables for a list of real, negative poles [rad/s] under ``key``: searched on
    ln|s| within the default outer or inner range (:data:`OUTER_POLE_RANGE_RAD_S`,
    :data:`INNER_POLE_RANGE_RAD_S`; the inner at most π·rate/2, half the Nyquist bound);
    ``groups`` names the set each pole belongs to (default: one set)."""
    nyquist = MAX_POLE_PERIOD_PRODUCT * rate_hz
    default = INNER_POLE_RANGE_RAD_S if inner else OUTER_POLE_RANGE_RAD_S
    cap = 0.5 * nyquist if inner else 0.25 * nyquist
    out = []
    for i, p in enumerate(poles):
        lo, hi = _range(p, default, max(cap, abs(p)))
        out.append(Tunable(key=key, index=i, initial=float(p), low=-hi, high=-lo,
                           group=(groups[i] if groups is not None else key), unit="rad/s",
                           options=options))
    return tuple(out)


def space_of(cls: type, config: ControllerConfig) -> TuningSpace:
    """The tuning space the controller class ``cls`` declares for ``config``.

    Raises:
        ParameterError: the class declares no tunables (no ``tunables`` classmethod) or an
            invalid set.
    """
    declare = getattr(cls, "tunables", None)
    if declare is None or not callable(declare):
        raise ParameterError(
            f"controller {config.type!r} declares no tunables: its class needs a classmethod "
            "tunables(config) returning ddwmr_twin.controllers.tunables.Tunable objects "
            "(the paper's controller and kanayama have one)")
    got = declare(config)
    space = got if isinstance(got, TuningSpace) else TuningSpace(tuple(got))
    if not all(isinstance(t, Tunable) for t in space.tunables):
        raise ParameterError(f"controller {config.type!r}: tunables(config) must return "
                             "Tunable objects")
    return space
