"""Open-loop voltage series: a logged voltage sequence (replay) or an excitation signal
(multisine or PRBS) that identifies the robot's parameters.

A :class:`VoltageSeries` holds samples (t_j, u_R,j, u_L,j); the loop applies, at each
control tick t, the last sample at or before t (zero-order hold), 0 V before the first
sample and the last sample after the end.

The excitation signals (``[open_loop.excitation]`` of a scenario, docs/calibration.md):

- ``multisine``: per side a sum of cosines on the frequency grid 1/``period_s`` within
  ``band_hz``; the tones alternate between the sides (right: every other tone from the
  lowest, left: the ones between), so the two inputs are orthogonal over a period and each
  side's response is told apart. Tone amplitudes fall as 1/f above ``rolloff_hz`` (the
  robot's acceleration per volt is about flat above ~1 Hz, so a flat spectrum would ask for
  accelerations that lift the caster or slip the wheels), phases are random from ``seed``
  (a Schroeder sweep would gather the fast tones at one end), each side is scaled to a peak
  of ``amplitude_v``, and the signal fades in and out over ``fade_s`` (raised cosine) so the
  robot starts and ends at rest. Zero mean: the travel stays bounded.
- ``prbs``: a maximum-length binary sequence (``scipy.signal.max_len_seq``, register length
  ``order``) of ±``amplitude_v``, one bit per ``bit_period_s``; the left side has the same
  sequence shifted by half its length (nearly uncorrelated with the right). Every bit flip is
  a voltage step of 2·``amplitude_v``, so keep it small (about 2.7 m/s² per volt of step on
  the nominal robot). Mean ±amplitude/(2^order − 1): the travel stays bounded too.

Both are sampled on the control grid, so what the log records is what the plant got.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin import validation
from ddwmr_twin.errors import ScenarioError

__all__ = ["VoltageSeries", "EXCITATION_TYPES", "ExcitationSpec", "parse_excitation",
           "excitation_series"]

EXCITATION_TYPES = ("multisine", "prbs")


@dataclass(frozen=True, eq=False)
class VoltageSeries:
    """Voltages (right, left) [V] at times [s], applied with a zero-order hold.

    Attributes:
        time_s: sample times, shape (N,), strictly increasing [s].
        voltage_v: voltages, shape (N, 2) [V].
        description: one line for people (where the series came from).
    """

    time_s: np.ndarray
    voltage_v: np.ndarray
    description: str = ""

    def __post_init__(self) -> None:
        t = np.array(self.time_s, dtype=float)
        u = np.array(self.voltage_v, dtype=float)
        if t.ndim != 1 or t.size < 1 or u.shape != (t.size, 2):
            raise ScenarioError(f"a voltage series needs times (N,) and voltages (N, 2), got "
                                f"{t.shape} and {u.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(u))):
            raise ScenarioError("a voltage series must be finite")
        if t.size > 1 and not np.all(np.diff(t) > 0.0):
            raise ScenarioError("the times of a voltage series must be strictly increasing")
        t.setflags(write=False)
        u.setflags(write=False)
        object.__setattr__(self, "time_s", t)
        object.__setattr__(self, "voltage_v", u)
        object.__setattr__(self, "_rows", u.tolist())

    def at(self, t: float) -> tuple[float, float]:
        """The voltages held at time ``t`` [s] (a tolerance of 1 ns for the grid's
        rounding)."""
        k = int(np.searchsorted(self.time_s, t + 1e-9, side="right")) - 1
        if k < 0:
            return (0.0, 0.0)
        row = self._rows[k]
        return (row[0], row[1])

    @property
    def peak_v(self) -> float:
        """Largest |voltage| of the series [V]."""
        return float(np.max(np.abs(self.voltage_v)))


@dataclass(frozen=True, kw_only=True)
class ExcitationSpec:
    """A validated ``[open_loop.excitation]`` table (keys in the module docstring).

    Attributes:
        type: ``"multisine"`` or ``"prbs"``.
        amplitude_v: peak |u| of each side [V].
        band_hz: multisine frequency band (low, high) [Hz].
        rolloff_hz: multisine tone amplitudes fall as 1/f above this frequency [Hz].
        period_s: multisine period [s] (``None``: the scenario's duration).
        seed: multisine phases (a non-negative integer).
        fade_s: multisine fade-in and fade-out time [s].
        bit_period_s: PRBS bit length [s].
        order: PRBS register length (sequence of 2^order − 1 bits).
    """

    type: str = "multisine"
    amplitude_v: float = 8.0
    band_hz: tuple[float, float] = (0.1, 20.0)
    rolloff_hz: float = 0.5
    period_s: float | None = None
    seed: int = 0
    fade_s: float = 0.5
    bit_period_s: float = 0.05
    order: int = 9

    def describe(self) -> str:
        if self.type == "multisine":
            return (f"multisine ±{self.amplitude_v:g} V, {self.band_hz[0]:g}–{self.band_hz[1]:g}"
                    f" Hz (1/f above {self.rolloff_hz:g} Hz), tones alternating right/left, "
                    f"phases of seed {self.seed}, fade {self.fade_s:g} s")
        return (f"PRBS ±{self.amplitude_v:g} V, {2**self.order - 1} bits of "
                f"{self.bit_period_s:g} s, left shifted by half a sequence")


_MULTISINE = ("band_hz", "rolloff_hz", "period_s", "seed", "fade_s")
_PRBS = ("bit_period_s", "order")
_KEYS = ("type", "amplitude_v", *_MULTISINE, *_PRBS)


def parse_excitation(table: Any) -> ExcitationSpec:
    """Validate the ``[open_loop.excitation]`` table; ScenarioError naming the key."""
    ctx = "open_loop.excitation"
    t = validation.table(table, _KEYS, ctx)
    kind = validation.choice(t.get("type", "multisine"), f"{ctx}.type", EXCITATION_TYPES)
    amp = validation.number(t.get("amplitude_v", 8.0), f"{ctx}.amplitude_v", low=0.0,
                            low_open=True, high=1e4)
    band = validation.vector(t.get("band_hz", [0.1, 20.0]), f"{ctx}.band_hz", 2, low=0.0,
                             low_open=True, high=1e5)
    if band[1] <= band[0]:
        raise ScenarioError(f"{ctx}.band_hz = {list(band)} must be [low, high] with low < high")
    period = t.get("period_s")
    if period is not None:
        period = validation.number(period, f"{ctx}.period_s", low=0.0, low_open=True, high=1e6)
    rolloff = validation.number(t.get("rolloff_hz", 0.5), f"{ctx}.rolloff_hz", low=0.0,
                                low_open=True, high=1e5)
    seed = validation.integer(t.get("seed", 0), f"{ctx}.seed", low=0, high=2**63 - 1)
    fade = validation.number(t.get("fade_s", 0.5), f"{ctx}.fade_s", low=0.0, high=1e3)
    bit = validation.number(t.get("bit_period_s", 0.05), f"{ctx}.bit_period_s", low=0.0,
                            low_open=True, high=1e3)
    order = validation.integer(t.get("order", 9), f"{ctx}.order", low=2, high=20)
    own, other = (_PRBS, _MULTISINE) if kind == "prbs" else (_MULTISINE, _PRBS)
    for key in other:
        if key in t:
            raise ScenarioError(f"{ctx}.{key} is not a key of a {kind}; a {kind} takes "
                                f"amplitude_v, {', '.join(own)}")
    return ExcitationSpec(type=kind, amplitude_v=amp, band_hz=(band[0], band[1]),
                          rolloff_hz=rolloff, period_s=period, seed=seed, fade_s=fade,
                          bit_period_s=bit, order=order)


def _multisine(spec: ExcitationSpec, t: np.ndarray, period: float) -> np.ndarray:
    f0 = 1.0 / period
    k_lo = max(1, math.ceil(spec.band_hz[0] / f0 - 1e-9))
    k_hi = math.floor(spec.band_hz[1] / f0 + 1e-9)
    ks = np.arange(k_lo, k_hi + 1)
    if ks.size < 2:
        raise ScenarioError(
            f"open_loop.excitation.band_hz {list(spec.band_hz)} holds {ks.size} tone(s) of the "
            f"grid 1/period_s = {f0:g} Hz; the two sides need at least one each (widen the "
            "band or lengthen period_s)")
    rng = np.random.default_rng(spec.seed)
    out = np.empty((t.size, 2))
    for side in (0, 1):
        k = ks[side::2]
        amp = np.minimum(1.0, spec.rolloff_hz / (k * f0))
        phase = rng.uniform(0.0, 2.0 * math.pi, k.size)
        sig = np.zeros(t.size)
        for a, kk, ph in zip(amp, k, phase, strict=True):   # (N, tones) would be large
            sig += a * np.cos(2.0 * math.pi * f0 * kk * t + ph)
        out[:, side] = spec.amplitude_v * sig / np.max(np.abs(sig))
    if spec.fade_s > 0.0:
        ramp = np.clip(np.minimum(t - t[0], t[-1] - t) / spec.fade_s, 0.0, 1.0)
        out *= (0.5 - 0.5 * np.cos(math.pi * ramp))[:, None]
    return out


def _prbs(spec: ExcitationSpec, t: np.ndarray) -> np.ndarray:
    from scipy.signal import max_len_seq  # lazy: scipy.signal is slow to import

    seq = max_len_seq(spec.order)[0].astype(float) * 2.0 - 1.0
    bits = np.floor(t / spec.bit_period_s + 1e-9).astype(np.int64) % seq.size
    left = np.roll(seq, seq.size // 2)
    return spec.amplitude_v * np.column_stack([seq[bits], left[bits]])


def excitation_series(spec: ExcitationSpec, *, duration_s: float,
                      period_s: float) -> VoltageSeries:
    """The excitation sampled at every control tick k·``period_s`` of ``duration_s``."""
    n = round(duration_s / period_s)
    t = np.arange(n + 1, dtype=float) * period_s
    if spec.type == "multisine":
        u = _multisine(spec, t, spec.period_s or duration_s)
    else:
        bits = spec.bit_period_s / period_s
        if abs(bits - round(bits)) > 1e-6:
            raise ScenarioError(f"open_loop.excitation.bit_period_s = {spec.bit_period_s:g} s "
                                f"must be a whole number of control periods ({period_s:g} s)")
        u = _prbs(spec, t)
    return VoltageSeries(t, u, description=spec.describe())
