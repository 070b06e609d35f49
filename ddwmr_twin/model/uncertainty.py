"""Parameter uncertainty of the plant (paper §4.2): what varies, how much, and sample k.

The paper perturbs eight parameters on each drive side independently by a relative ±10 %:
wheel radius r_W, gearbox efficiency η_G, wheel mass m_W, wheel inertia J_W, armature
resistance R_a and inductance L_a, torque constant K_t and motor viscous coefficient B_m
(16 dimensions). Optionally the chassis mass and yaw inertia vary too (2 dimensions), and a
payload of unknown mass rides at the chassis centre of mass (1 dimension).

Sample k is a pure function of ``(seed, k)`` for the plain random sampler and of
``(seed, N, k)`` for the Latin hypercube (its design is a property of all N points), never of
the worker count or the order in which runs finish. Every dimension first gets a
*standardised deviate* g ∈ [−1, 1]:

* ``uniform``: g uniform on [−1, 1] (MATLAB ``ureal``/``usample`` with a percentage range, as
  in the paper);
* ``normal``: g = z/2 with z a standard normal truncated to |z| ≤ 2, i.e. σ = s/2 and the
  ±2σ band is the ±s range: every sample stays within [1 − s, 1 + s] of nominal.

A parameter p becomes p·(1 + s·g). The gearbox efficiency is clipped at 1.0 afterwards (a
gearbox does not create energy; with the paper's η = 0.85 this only matters for s > 17.6 %).
The payload mass is M·(1 + g)/2 ∈ [0, M] for the table's ``payload_kg = M``.

K_t and K_e are one motor constant in SI units: the twin's ``back_emf_constant_vs = None``
means K_e = K_t, so perturbing K_t perturbs the back-EMF constant by the same factor; an
explicit ``back_emf_constant_vs`` is scaled by the same factor as well.

The ``[uncertainty]`` table of a scenario file is validated by :func:`parse_table` (schema in
``docs/montecarlo.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.model.params import RobotParams

__all__ = ["DRIVE_PARAMETERS", "PARAMETER_SYMBOLS", "CHASSIS_PARAMETERS", "DISTRIBUTIONS",
           "SAMPLERS", "UncertaintySpec", "parse_table", "DEFAULT_SPEC"]

DRIVE_PARAMETERS: tuple[str, ...] = (
    "wheel_radius_m", "gear_efficiency", "wheel_mass_kg", "wheel_inertia_kgm2",
    "resistance_ohm", "inductance_h", "torque_constant_nm_per_a", "viscous_friction_nms")
"""The paper's eight uncertain parameters of a drive side (``DriveParams`` fields), in the
canonical order of the sample dimensions."""

PARAMETER_SYMBOLS: dict[str, str] = {
    "r_W": "wheel_radius_m", "eta_G": "gear_efficiency", "m_W": "wheel_mass_kg",
    "J_W": "wheel_inertia_kgm2", "R_a": "resistance_ohm", "L_a": "inductance_h",
    "K_t": "torque_constant_nm_per_a", "B_m": "viscous_friction_nms"}
"""The paper's symbols, accepted in ``parameters`` as aliases of the field names."""

CHASSIS_PARAMETERS: tuple[str, ...] = ("chassis_mass_kg", "chassis_yaw_inertia_kgm2")
"""Chassis parameters perturbed when ``chassis = true`` (``RobotParams`` fields)."""

DISTRIBUTIONS = ("uniform", "normal")
SAMPLERS = ("random", "lhs")
_SIDES = ("right", "left")
_TRUNC_Z = 2.0  # the normal is truncated at ±2σ, σ = s/2: the support is [1 − s, 1 + s]
_MAX_SAMPLES = 1_000_000
_MAX_SEED = 2**63 - 1

_KEYS = ("spread", "distribution", "sampler", "samples", "seed", "parameters", "chassis",
         "payload_kg", "max_final_error_m")


@dataclass(frozen=True, kw_only=True)
class UncertaintySpec:
    """What is uncertain, how much, and how a study samples it.

    Attributes:
        spread: relative half-width s of every uncertain parameter, 0 ≤ s < 1 [-]
            (0.10: ±10 %, the paper's).
        distribution: ``"uniform"`` on [1 − s, 1 + s] or ``"normal"`` with σ = s/2
            truncated at ±2σ (the same support).
        sampler: ``"random"`` (independent draws, sample k from ``SeedSequence([seed, k])``)
            or ``"lhs"`` (a Latin hypercube of ``samples`` points, a function of
            ``(seed, samples)``).
        samples: number of samples N of a study [-].
        seed: random seed (≥ 0) [-].
        parameters: the ``DriveParams`` fields that vary, each on both sides independently
            (canonical order, duplicates removed; default: the paper's eight).
        chassis: whether the chassis mass and yaw inertia vary too.
        payload_kg: maximum mass M of an unknown payload at the chassis centre of mass [kg];
            the sample's payload is in [0, M] (0: none).
        max_final_error_m: a run that ends farther than this from the reference counts as
            unstable (closed loop only) [m]; ``None`` (the default): the scenario's
            ``metrics.max_final_error_m``, the threshold of a single run's "tracking".
    """

    spread: float = 0.10
    distribution: str = "uniform"
    sampler: str = "random"
    samples: int = 100
    seed: int = 0
    parameters: tuple[str, ...] = DRIVE_PARAMETERS
    chassis: bool = False
    payload_kg: float = 0.0
    max_final_error_m: float | None = None

    def __post_init__(self) -> None:
        _spread(self.spread, "uncertainty.spread")
        _choice(self.distribution, "uncertainty.distribution", DISTRIBUTIONS)
        _choice(self.sampler, "uncertainty.sampler", SAMPLERS)
        _integer(self.samples, "uncertainty.samples", low=1, high=_MAX_SAMPLES)
        _integer(self.seed, "uncertainty.seed", low=0, high=_MAX_SEED)
        object.__setattr__(self, "parameters", _parameters(self.parameters))
        if not isinstance(self.chassis, bool):
            raise ScenarioError(f"uncertainty.chassis must be true or false, got "
                                f"{self.chassis!r}")
        _real(self.payload_kg, "uncertainty.payload_kg", low=0.0, high=1e4)
        if self.max_final_error_m is not None:
            _real(self.max_final_error_m, "uncertainty.max_final_error_m", low=0.0, high=1e3,
                  low_open=True)
        if self.dimensions == 0:
            raise ScenarioError("uncertainty: nothing varies; give parameters, chassis = true "
                                "or payload_kg > 0")

    # ------------------------------------------------------------------ sample dimensions

    @property
    def dimension_names(self) -> tuple[str, ...]:
        """Names of the sample dimensions, in order: ``right.<field>`` for each varying drive
        field, then ``left.<field>``, then the chassis fields and ``payload_kg`` if used."""
        names = [f"{side}.{p}" for side in _SIDES for p in self.parameters]
        if self.chassis:
            names += list(CHASSIS_PARAMETERS)
        if self.payload_kg > 0.0:
            names.append("payload_kg")
        return tuple(names)

    @property
    def dimensions(self) -> int:
        """Number of sample dimensions d [-]."""
        return (2 * len(self.parameters) + (2 if self.chassis else 0)
                + (1 if self.payload_kg > 0.0 else 0))

    def with_overrides(self, **changes: Any) -> UncertaintySpec:
        """A copy with the given fields replaced; ``None`` values are ignored (CLI options
        that were not given)."""
        given = {k: v for k, v in changes.items() if v is not None}
        return dataclasses.replace(self, **given) if given else self

    # ---------------------------------------------------------------------------- samples

    def unit_sample(self, k: int, *, samples: int | None = None) -> np.ndarray:
        """Point k of the sampler in the unit cube [0, 1)^d, shape (d,).

        Args:
            k: sample index, 0 ≤ k < N.
            samples: N, the study size (default ``self.samples``); only the Latin hypercube
                depends on it.
        """
        n = self.samples if samples is None else samples
        _integer(n, "samples", low=1, high=_MAX_SAMPLES)
        _integer(k, "sample index", low=0, high=n - 1)
        if self.sampler == "lhs":
            return _lhs_design(self.seed, n, self.dimensions)[k].copy()
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, k]))
        return rng.random(self.dimensions)

    def deviates(self, k: int, *, samples: int | None = None) -> np.ndarray:
        """Standardised deviates g ∈ [−1, 1] of sample k, shape (d,) (see module doc)."""
        u = self.unit_sample(k, samples=samples)
        if self.distribution == "uniform":
            return 2.0 * u - 1.0
        from scipy.special import ndtr, ndtri

        lo = ndtr(-_TRUNC_Z)
        z = ndtri(lo + u * (1.0 - 2.0 * lo))
        return np.clip(z / _TRUNC_Z, -1.0, 1.0)

    def factors(self, k: int, *, samples: int | None = None) -> dict[str, float]:
        """Multiplicative factor of every varying parameter of sample k (1 + s·g), and the
        payload mass [kg] under ``payload_kg``; keyed by :attr:`dimension_names`."""
        g = self.deviates(k, samples=samples)
        out: dict[str, float] = {}
        for name, gi in zip(self.dimension_names, g, strict=True):
            if name == "payload_kg":
                out[name] = float(self.payload_kg * 0.5 * (1.0 + gi))
            else:
                out[name] = float(1.0 + self.spread * gi)
        return out

    def sample_params(self, nominal: RobotParams, k: int, *,
                      samples: int | None = None) -> RobotParams:
        """The plant parameters of sample k around ``nominal``.

        Raises:
            ParameterError: the sample is not a physical robot (e.g. a spread so large that
                the wheel radius falls below the caster radius); the message names sample k.
        """
        f = self.factors(k, samples=samples)
        return apply_factors(nominal, f, sample=k)


def apply_factors(nominal: RobotParams, factors: dict[str, float], *,
                  sample: int | None = None) -> RobotParams:
    """``nominal`` with the factors of :meth:`UncertaintySpec.factors` applied.

    Drive fields are multiplied (η_G clipped at 1.0; an explicit K_e follows K_t), the chassis
    fields multiplied, and a payload of mass m_p [kg] added at the chassis centre of mass:
    m_B += m_p, J_Z += m_p·com_offset² (J_Z is about the axle midpoint).
    """
    sides: dict[str, dict[str, float]] = {"right": {}, "left": {}}
    top: dict[str, float] = {}
    payload = 0.0
    for name, value in factors.items():
        if name == "payload_kg":
            payload = float(value)
        elif "." in name:
            side, field = name.split(".", 1)
            sides[side][field] = float(value)
        else:
            top[name] = float(value)
    changes: dict[str, Any] = {}
    for side, fs in sides.items():
        if not fs:
            continue
        d = nominal.side(side)
        new: dict[str, Any] = {}
        for field, fac in fs.items():
            new[field] = getattr(d, field) * fac
        if "gear_efficiency" in new:
            new["gear_efficiency"] = min(1.0, new["gear_efficiency"])
        if "torque_constant_nm_per_a" in new and d.back_emf_constant_vs is not None:
            new["back_emf_constant_vs"] = d.back_emf_constant_vs * fs["torque_constant_nm_per_a"]
        changes[side] = new
    mass = nominal.chassis_mass_kg * top.get("chassis_mass_kg", 1.0) + payload
    inertia = (nominal.chassis_yaw_inertia_kgm2 * top.get("chassis_yaw_inertia_kgm2", 1.0)
               + payload * nominal.com_offset_m**2)
    try:
        out = dataclasses.replace(
            nominal,
            right=dataclasses.replace(nominal.right, **changes.get("right", {})),
            left=dataclasses.replace(nominal.left, **changes.get("left", {})),
            chassis_mass_kg=mass, chassis_yaw_inertia_kgm2=inertia)
    except ParameterError as exc:
        which = f"sample {sample}: " if sample is not None else ""
        raise ParameterError(f"{which}{exc} (reduce the spread)") from None
    return out


@functools.lru_cache(maxsize=8)
def _lhs_design(seed: int, n: int, d: int) -> np.ndarray:
    """The Latin hypercube of n points in [0, 1)^d for ``seed`` (read-only, cached)."""
    from scipy.stats import qmc

    rng = np.random.default_rng(np.random.SeedSequence([seed, n, d]))
    design = qmc.LatinHypercube(d=d, rng=rng).random(n)
    design.setflags(write=False)
    return design


# ------------------------------------------------------------------------------ validation


_real = validation.number


def _spread(value: Any, where: str) -> float:
    v = _real(value, where, low=0.0, high=math.inf)
    if v >= 1.0:
        raise ScenarioError(f"{where} = {v:g} must be below 1 (a factor 1 − s must stay "
                            "positive); 0.1 means ±10 %")
    return v


_integer = validation.integer


_choice = validation.choice


def _parameters(value: Any) -> tuple[str, ...]:
    where = "uncertainty.parameters"
    if isinstance(value, str) or not isinstance(value, (list, tuple)):
        raise ScenarioError(f"{where} must be a list of parameter names, got {value!r}")
    chosen: set[str] = set()
    for i, name in enumerate(value):
        if not isinstance(name, str):
            raise ScenarioError(f"{where}[{i}] must be a string, got {name!r}")
        field = PARAMETER_SYMBOLS.get(name, name)
        if field not in DRIVE_PARAMETERS:
            raise ScenarioError(
                f"{where}[{i}] {name!r} is unknown; accepted: {', '.join(DRIVE_PARAMETERS)} "
                f"or the symbols {', '.join(PARAMETER_SYMBOLS)}")
        chosen.add(field)
    return tuple(p for p in DRIVE_PARAMETERS if p in chosen)


def parse_table(table: Any) -> UncertaintySpec:
    """Validate the ``[uncertainty]`` table of a scenario file into an :class:`UncertaintySpec`.

    Every key is optional (defaults: the paper's study). Unknown keys, wrong types, NaN and
    infinities are refused with a :class:`~ddwmr_twin.errors.ScenarioError` naming the key.
    """
    if not isinstance(table, dict):
        raise ScenarioError(f"[uncertainty] must be a table, got {table!r}")
    for key in table:
        if key not in _KEYS:
            raise ScenarioError(f"unknown key 'uncertainty.{key}'; accepted: {', '.join(_KEYS)}")
    values = dict(table)
    if "parameters" in values and isinstance(values["parameters"], list):
        values["parameters"] = tuple(values["parameters"])
    return UncertaintySpec(**values)


DEFAULT_SPEC = UncertaintySpec()
"""The paper's study: the eight drive parameters per side, uniform ±10 %, 100 random samples,
seed 0."""
