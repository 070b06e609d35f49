"""The sensor chain between the plant and the controller: encoders, pose fixes, current
sensors and control latency (docs/realism.md).

The plant reports the true state (:class:`~ddwmr_twin.plants.base.Reading`); a :class:`SensorChain`
turns it into what a real robot's controller would see:

- **wheel encoders** (:class:`EncoderConfig`): incremental quadrature encoders counting
  ``counts_per_rev`` edges per revolution of the motor shaft (default, before the gearbox) or
  of the wheel. Counts come from the wheel *angle* (the MuJoCo hinge position; the analytic
  plant integrates it exactly), floored to whole counts with a random initial phase; the
  speed is the difference of counts over ``window_periods`` control periods divided by that
  time, converted with the controller's nominal gear ratio.
- **pose fixes** (:class:`PoseSensorConfig`): external localisation (motion capture, UWB,
  lidar SLAM) at ``rate_hz`` with Gaussian noise on X, Y and the heading, held between fixes
  (zero-order hold). The heading arrives wrapped to (−π, π] and is unwrapped by the chain
  against the previous fix, so noise never causes a 2π jump (the heading changes far less
  than π between fixes).
- **current sensors** (:class:`CurrentSensorConfig`): Gaussian noise on each armature current.
- **latency**: the voltages computed at t_k are applied at t_{k+N} (N = ``latency_periods``).

``mode = "ideal"`` (no sensor model, no latency) or ``"realistic"`` (every part on with the
defaults below) selects the defaults; each part can be turned on or off and tuned on its own.
All noise is drawn from NumPy generators seeded by ``seed`` (same seed → same numbers, bit for
bit; each part has its own stream, so turning one part on or off leaves the others' numbers
unchanged).

Scenario table (every key optional)::

    [sensors]
    mode = "realistic"        # "ideal" | "realistic"
    seed = 0
    latency_periods = 1       # realistic default 1, ideal default 0
    [sensors.encoder]         # in an ideal chain, giving the table turns the part on
    enabled = true
    counts_per_rev = 4096
    location = "motor"        # "motor" | "wheel"
    window_periods = 1
    [sensors.pose]
    rate_hz = 100.0
    sigma_position_m = 0.001
    sigma_heading_rad = 0.002
    [sensors.current]
    sigma_a = 0.02
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.plants.base import Plant, Reading

__all__ = ["SENSOR_MODES", "ENCODER_LOCATIONS", "EncoderConfig", "PoseSensorConfig",
           "CurrentSensorConfig", "SensorConfig", "SensorChain", "parse_table",
           "preset_keeping_seed", "config_of", "IDEAL", "REALISTIC"]

SENSOR_MODES = ("ideal", "realistic")
ENCODER_LOCATIONS = ("motor", "wheel")
_TWO_PI = 2.0 * math.pi
_MAX_SEED = 2**63 - 1
_MAX_PERIODS = 1000


def _check_number(where: str, value: Any, low: float, high: float, *,
                  low_open: bool = False) -> float:
    return validation.number(value, where, low=low, high=high, low_open=low_open,
                             error=ParameterError)


def _check_int(where: str, value: Any, low: int, high: int) -> int:
    return validation.integer(value, where, low=low, high=high, error=ParameterError)


def _check_choice(where: str, value: Any, choices: tuple[str, ...]) -> str:
    return validation.choice(value, where, choices, error=ParameterError)


@dataclass(frozen=True, kw_only=True)
class EncoderConfig:
    """Incremental quadrature wheel encoders.

    Attributes:
        counts_per_rev: quadrature counts (edges of both channels, i.e. 4 × lines) per
            revolution of the shaft the encoder sits on [1/rev]. Default 4096 (a 1024-line
            encoder).
        location: ``"motor"`` (on the motor shaft, before the gearbox: i_G × finer at the
            wheel; the default, as on most geared drives) or ``"wheel"``.
        window_periods: the speed is (counts now − counts ``window_periods`` control periods
            ago) / that time; 1 is the plain difference over one period.

    With the defaults (4096 counts at the motor, i_G = 2, 500 Hz) one count is 0.767 mrad of
    wheel rotation and the speed resolution is 0.38 rad/s of wheel speed (2.6 cm/s at the rim).
    """

    counts_per_rev: int = 4096
    location: str = "motor"
    window_periods: int = 1

    def __post_init__(self) -> None:
        _check_int("sensors.encoder.counts_per_rev", self.counts_per_rev, 1, 2**31)
        _check_choice("sensors.encoder.location", self.location, ENCODER_LOCATIONS)
        _check_int("sensors.encoder.window_periods", self.window_periods, 1, _MAX_PERIODS)


@dataclass(frozen=True, kw_only=True)
class PoseSensorConfig:
    """External pose fixes (localisation), held between fixes.

    Attributes:
        rate_hz: fix rate [Hz] (fixes at t = 0, 1/rate, 2/rate, … on the control grid: the
            first control tick at or after each fix time); at or above the control rate every
            tick gets a fix.
        sigma_position_m: standard deviation of the Gaussian noise on X and on Y [m].
        sigma_heading_rad: standard deviation of the Gaussian noise on the heading [rad].
    """

    rate_hz: float = 100.0
    sigma_position_m: float = 1.0e-3
    sigma_heading_rad: float = 2.0e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "rate_hz", _check_number(
            "sensors.pose.rate_hz", self.rate_hz, 0.0, 1e5, low_open=True))
        object.__setattr__(self, "sigma_position_m", _check_number(
            "sensors.pose.sigma_position_m", self.sigma_position_m, 0.0, 1.0))
        object.__setattr__(self, "sigma_heading_rad", _check_number(
            "sensors.pose.sigma_heading_rad", self.sigma_heading_rad, 0.0, 1.0))


@dataclass(frozen=True, kw_only=True)
class CurrentSensorConfig:
    """Armature current sensors.

    Attributes:
        sigma_a: standard deviation of the Gaussian noise on each current [A].
    """

    sigma_a: float = 0.02

    def __post_init__(self) -> None:
        object.__setattr__(self, "sigma_a", _check_number(
            "sensors.current.sigma_a", self.sigma_a, 0.0, 100.0))


@dataclass(frozen=True, kw_only=True)
class SensorConfig:
    """The whole sensor chain; a part set to ``None`` is ideal (the true value passes).

    Attributes:
        mode: the preset the chain was built from (``"ideal"`` or ``"realistic"``), for
            reports; the parts below are what counts.
        encoder: wheel encoders, or ``None`` (true wheel speeds).
        pose: pose fixes, or ``None`` (true pose every tick).
        current: current sensors, or ``None`` (true currents).
        latency_periods: control latency N ≥ 0 [control periods].
        seed: seed of the noise generators (a non-negative integer).
    """

    mode: str = "ideal"
    encoder: EncoderConfig | None = None
    pose: PoseSensorConfig | None = None
    current: CurrentSensorConfig | None = None
    latency_periods: int = 0
    seed: int = 0

    def __post_init__(self) -> None:
        _check_choice("sensors.mode", self.mode, SENSOR_MODES)
        for name, cls in (("encoder", EncoderConfig), ("pose", PoseSensorConfig),
                          ("current", CurrentSensorConfig)):
            part = getattr(self, name)
            if part is not None and not isinstance(part, cls):
                raise ParameterError(f"sensors.{name} must be a {cls.__name__} or None, "
                                     f"got {type(part).__name__}")
        _check_int("sensors.latency_periods", self.latency_periods, 0, _MAX_PERIODS)
        _check_int("sensors.seed", self.seed, 0, _MAX_SEED)

    @property
    def is_ideal(self) -> bool:
        """True if the chain changes nothing (every part ideal, no latency)."""
        return (self.encoder is None and self.pose is None and self.current is None
                and self.latency_periods == 0)

    @classmethod
    def preset(cls, mode: str, *, seed: int = 0) -> SensorConfig:
        """The documented defaults of ``mode`` (``"ideal"`` or ``"realistic"``)."""
        _check_choice("sensors.mode", mode, SENSOR_MODES)
        if mode == "ideal":
            return cls(mode="ideal", seed=seed)
        return cls(mode="realistic", encoder=EncoderConfig(), pose=PoseSensorConfig(),
                   current=CurrentSensorConfig(), latency_periods=1, seed=seed)

    def describe(self) -> str:
        """One line for people."""
        if self.is_ideal:
            return "ideal sensors, no latency"
        parts = []
        if self.encoder is not None:
            e = self.encoder
            parts.append(f"encoders {e.counts_per_rev} counts/rev at the {e.location}"
                         + (f", {e.window_periods}-period speed window"
                            if e.window_periods > 1 else ""))
        if self.pose is not None:
            p = self.pose
            parts.append(f"pose {p.rate_hz:g} Hz σ {p.sigma_position_m * 1e3:g} mm / "
                         f"{p.sigma_heading_rad * 1e3:g} mrad")
        if self.current is not None:
            parts.append(f"current σ {self.current.sigma_a:g} A")
        parts.append(f"latency {self.latency_periods} period(s)")
        return f"{self.mode} sensors: " + ", ".join(parts) + f", seed {self.seed}"


IDEAL = SensorConfig.preset("ideal")
"""The ideal chain: true values, no latency."""
REALISTIC = SensorConfig.preset("realistic")
"""The realistic chain with its documented defaults (seed 0)."""


# ----------------------------------------------------------------------------------- parsing

_PARTS: dict[str, tuple[type, tuple[str, ...]]] = {
    "encoder": (EncoderConfig, ("enabled", "counts_per_rev", "location", "window_periods")),
    "pose": (PoseSensorConfig, ("enabled", "rate_hz", "sigma_position_m", "sigma_heading_rad")),
    "current": (CurrentSensorConfig, ("enabled", "sigma_a")),
}
_TOP = ("mode", "seed", "latency_periods", "encoder", "pose", "current")


def _keys(table: Any, accepted: tuple[str, ...], ctx: str) -> dict[str, Any]:
    return validation.table(table, accepted, ctx)


def parse_table(table: Any) -> SensorConfig:
    """Validate the ``[sensors]`` table of a scenario into a :class:`SensorConfig`.

    ``mode`` (default ``"ideal"``) gives the defaults: in a realistic chain every part is on
    unless its table says ``enabled = false``; in an ideal chain a part is on when its table
    is given (unless ``enabled = false``). ``latency_periods`` defaults to 1 (realistic) or
    0 (ideal). Raises ScenarioError naming the key.
    """
    t = _keys(table, _TOP, "sensors")
    try:
        mode = _check_choice("sensors.mode", t.get("mode", "ideal"), SENSOR_MODES)
        base = SensorConfig.preset(mode)
        parts: dict[str, Any] = {}
        for name, (cls, accepted) in _PARTS.items():
            default_on = getattr(base, name) is not None
            if name not in t:
                parts[name] = cls() if default_on else None
                continue
            sub = _keys(t[name], accepted, f"sensors.{name}")
            enabled = sub.get("enabled", True)
            if not isinstance(enabled, bool):
                raise ScenarioError(f"sensors.{name}.enabled must be true or false, "
                                    f"got {enabled!r}")
            values = {k: v for k, v in sub.items() if k != "enabled"}
            parts[name] = cls(**values) if enabled else None
        return SensorConfig(
            mode=mode, latency_periods=t.get("latency_periods", base.latency_periods),
            seed=t.get("seed", 0), **parts)
    except ParameterError as exc:
        raise ScenarioError(str(exc)) from None


def preset_keeping_seed(scenario: Any, mode: str) -> SensorConfig:
    """The documented preset ``mode`` (``ideal`` or ``realistic``) with the scenario's sensor
    seed (0 when it has no sensor chain): what choosing a preset over a file's table means."""
    validation.choice(mode, "sensors.mode", SENSOR_MODES)
    current = scenario.extra.get("sensors") if isinstance(scenario.extra, dict) else None
    seed = current.seed if isinstance(current, SensorConfig) else 0
    return SensorConfig.preset(mode, seed=seed)


def config_of(scenario: Any) -> SensorConfig:
    """The sensor chain of ``scenario`` (ideal when it has none)."""
    cfg = scenario.extra.get("sensors") if isinstance(scenario.extra, dict) else None
    if cfg is None:
        return IDEAL
    if not isinstance(cfg, SensorConfig):
        raise ScenarioError(f"scenario extra['sensors'] must be a SensorConfig, got "
                            f"{type(cfg).__name__}")
    return cfg


# ----------------------------------------------------------------------------------- runtime

class _Normals:
    """Standard normal numbers from a seeded generator, drawn in blocks (fast per value)."""

    def __init__(self, generator: np.random.Generator, block: int = 4096) -> None:
        self._gen = generator
        self._block = block
        self._buf: list[float] = []
        self._i = 0

    def next(self) -> float:
        if self._i >= len(self._buf):
            self._buf = self._gen.standard_normal(self._block).tolist()
            self._i = 0
        v = self._buf[self._i]
        self._i += 1
        return v


class SensorChain:
    """The measurement layer of one run (built by :func:`ddwmr_twin.sim.loop.run`).

    Args:
        config: the chain.
        plant: the plant; its ``wheel_angles()`` feeds the encoders (a plant without it gets
            the wheel angle integrated from the reported wheel speeds, trapezoidal rule).
        params: the plant's true parameters (gear ratio of a motor-side encoder).
        nominal: the parameters the controller software assumes (gear ratio to convert motor
            counts to wheel speed).
        period_s: control period T_s [s].
        theta0_rad: the robot's initial (unwrapped) heading: the first pose fix is put on its
            branch (whole turns), as the software knows where the robot starts.
    """

    def __init__(self, config: SensorConfig, *, plant: Plant, params: RobotParams,
                 nominal: RobotParams, period_s: float, theta0_rad: float) -> None:
        self.config = config
        self._plant = plant
        self._ts = float(period_s)
        root = np.random.SeedSequence(config.seed)
        g_enc, g_pose, g_cur = (np.random.default_rng(s) for s in root.spawn(3))
        ratio_true = (params.right.gear_ratio, params.left.gear_ratio)
        ratio_nom = (nominal.right.gear_ratio, nominal.left.gear_ratio)
        self._enc = config.encoder
        if self._enc is not None:
            e = self._enc
            motor = e.location == "motor"
            cpr = float(e.counts_per_rev)
            # wheel angle -> counts (true gear), counts -> wheel angle (nominal gear)
            self._to_counts = tuple(cpr * (g if motor else 1.0) / _TWO_PI for g in ratio_true)
            self._to_rad = tuple(_TWO_PI / (cpr * (g if motor else 1.0)) for g in ratio_nom)
            self._phase = tuple(float(v) for v in g_enc.random(2))
            self._win = e.window_periods
            self._hist: collections.deque[tuple[int, int]] = collections.deque(
                maxlen=self._win + 1)
            self._angles = getattr(plant, "wheel_angles", None)
            self._phi = [0.0, 0.0]
            self._prev_speed = (0.0, 0.0)
        self._pose = config.pose
        if self._pose is not None:
            self._noise_pose = _Normals(g_pose)
            self._fix_period = 1.0 / self._pose.rate_hz
            self._next_fix = 0.0
            self._held = (0.0, 0.0, 0.0)
            self._yaw_prev = 0.0
            self._theta0 = float(theta0_rad)
            self._first = True
        self._cur = config.current
        if self._cur is not None:
            self._noise_cur = _Normals(g_cur)
        n = config.latency_periods
        self._fifo: collections.deque[tuple[float, float]] | None = (
            collections.deque([(0.0, 0.0)] * n) if n > 0 else None)

    def measure(self, k: int, r: Reading) -> Reading:
        """The reading the controller gets at tick ``k`` (t = k·T_s) from the true ``r``."""
        x, y, th, wr, wl, ir, il = r
        if self._enc is not None:
            wr, wl = self._encoders(k, r)
        if self._pose is not None:
            x, y, th = self._fix(k, x, y, th)
        if self._cur is not None:
            s = self._cur.sigma_a
            nrm = self._noise_cur.next
            ir = ir + s * nrm()
            il = il + s * nrm()
        return Reading(x, y, th, wr, wl, ir, il)

    def _encoders(self, k: int, r: Reading) -> tuple[float, float]:
        if self._angles is not None:
            phi_r, phi_l = self._angles()
        else:
            ts = self._ts
            pr, pl = self._prev_speed
            self._phi[0] += 0.5 * ts * (pr + r.wheel_speed_right_rad_s) if k else 0.0
            self._phi[1] += 0.5 * ts * (pl + r.wheel_speed_left_rad_s) if k else 0.0
            self._prev_speed = (r.wheel_speed_right_rad_s, r.wheel_speed_left_rad_s)
            phi_r, phi_l = self._phi
        cr = math.floor(phi_r * self._to_counts[0] + self._phase[0])
        cl = math.floor(phi_l * self._to_counts[1] + self._phase[1])
        hist = self._hist
        hist.append((cr, cl))
        if len(hist) < 2:
            return 0.0, 0.0
        c0r, c0l = hist[0]
        span = (len(hist) - 1) * self._ts
        return ((cr - c0r) * self._to_rad[0] / span, (cl - c0l) * self._to_rad[1] / span)

    def _fix(self, k: int, x: float, y: float, th: float) -> tuple[float, float, float]:
        t = k * self._ts
        if t < self._next_fix - 1e-9 * self._ts:
            return self._held
        while self._next_fix <= t + 1e-9 * self._ts:
            self._next_fix += self._fix_period
        p = self._pose
        nrm = self._noise_pose.next
        mx = x + p.sigma_position_m * nrm()
        my = y + p.sigma_position_m * nrm()
        yaw = math.remainder(th + p.sigma_heading_rad * nrm(), _TWO_PI)   # as reported
        if self._first:
            self._first = False
            mth = yaw + _TWO_PI * round((self._theta0 - yaw) / _TWO_PI)
        else:
            mth = self._held[2] + math.remainder(yaw - self._yaw_prev, _TWO_PI)
        self._yaw_prev = yaw
        self._held = (mx, my, mth)
        return self._held

    def delay(self, u: tuple[float, float]) -> tuple[float, float]:
        """The command to apply now, given the one just computed (``latency_periods`` late;
        zero volts until the first command arrives)."""
        fifo = self._fifo
        if fifo is None:
            return u
        fifo.append(u)
        return fifo.popleft()
