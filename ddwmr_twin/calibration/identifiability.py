"""What a log can and cannot tell: the structural degeneracies of the model, which
parameters to hold, and the combinations the data determine instead.

A degeneracy is a direction in log-parameter space along which every logged signal stays
exactly (or, through the held wheel masses and inertias, almost) the same: scaling the
parameters by s^e_i for exponents e_i. Which ones exist depends only on the signals in the
log (docs/calibration.md derives them):

- **force scale** (always): only torque-to-inertia ratios enter the motion, so m_B, J_Z,
  K_t·η and η·B_m of both sides scale together (broken only by the wheels' own mass and
  inertia, a few per cent of the total: not identifiable in practice);
- **current scale** (no currents, per side): R_a, L_a and K_t·η scale together while the
  unseen current scales inversely;
- **geometry** (no pose): the wheel speeds see the half-track only through J/W², and the
  wheel radii only through m·r_R·r_L, J·r_R·r_L/W² and r_R/r_L.

Each degeneracy is broken by holding one parameter that moves along it: the ones the user
fixed, then by a fixed order of preference (the easiest to measure: weigh the robot,
measure the winding resistance, measure the track). A held set is enough when the
exponent matrix restricted to it has full rank.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ddwmr_twin.calibration.parameters import FIT_NAMES, value_of
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.model.params import RobotParams

__all__ = ["Degeneracy", "structural_degeneracies", "choose_held", "combination_exponents",
           "format_monomial", "combinations", "HOLD_PREFERENCE"]

HOLD_PREFERENCE = (
    "chassis_mass_kg", "right.resistance_ohm", "left.resistance_ohm", "half_track_m",
    "left.wheel_radius_m", "chassis_yaw_inertia_kgm2", "right.wheel_radius_m",
    "right.torque_constant_nm_per_a", "left.torque_constant_nm_per_a", "right.inductance_h",
    "left.inductance_h", "right.viscous_friction_nms", "left.viscous_friction_nms")
"""Which parameter to hold first when the log leaves a degeneracy open."""


@dataclass(frozen=True)
class Degeneracy:
    """One structural degeneracy: exponents e_i (parameter name → e_i) of the scaling that
    leaves every logged signal unchanged, and why, for people."""

    key: str
    exponents: dict[str, float]
    why: str

    def vector(self, names: Sequence[str] = FIT_NAMES) -> np.ndarray:
        return np.array([self.exponents.get(n, 0.0) for n in names])


def structural_degeneracies(*, has_currents: bool, has_pose: bool) -> list[Degeneracy]:
    """The degeneracies of a log with (or without) currents and pose."""
    out = [Degeneracy(
        "force_scale",
        {"chassis_mass_kg": 1.0, "chassis_yaw_inertia_kgm2": 1.0,
         **{f"{s}.torque_constant_nm_per_a": 1.0 for s in SIDES},
         **{f"{s}.viscous_friction_nms": 1.0 for s in SIDES},
         **{f"{s}.coulomb_friction_nm": 1.0 for s in SIDES}},
        "only torque-to-inertia ratios enter the motion: scaling the chassis mass and yaw "
        "inertia, K_t·η, η·B_m and η·τ_c together leaves every logged signal unchanged (but "
        "for the wheels' own mass and inertia); weigh the robot and give --fix "
        "chassis_mass_kg=VALUE")]
    if not has_currents:
        for s in SIDES:
            out.append(Degeneracy(
                f"current_scale_{s}",
                {f"{s}.resistance_ohm": 1.0, f"{s}.inductance_h": 1.0,
                 f"{s}.torque_constant_nm_per_a": 1.0},
                f"the log has no currents: scaling R_a, L_a and K_t·η of the {s} side together "
                "(and the unseen current inversely) leaves voltages and speeds unchanged; "
                f"measure the winding resistance and give --fix {s}.resistance_ohm=VALUE"))
    if not has_pose:
        out.append(Degeneracy(
            "half_track", {"half_track_m": 1.0, "chassis_yaw_inertia_kgm2": 2.0},
            "the log has no pose: the wheel speeds see the half-track only through J/W² "
            "(log a pose, or give --fix half_track_m=VALUE)"))
        out.append(Degeneracy(
            "wheel_radius",
            {"right.wheel_radius_m": 1.0, "left.wheel_radius_m": 1.0,
             "chassis_mass_kg": -2.0, "chassis_yaw_inertia_kgm2": -2.0},
            "the log has no pose: the wheel speeds see the wheel radii only through m·r_R·r_L, "
            "J·r_R·r_L/W² and r_R/r_L (log a pose, or give --fix left.wheel_radius_m=VALUE)"))
    return out


def _rank(m: np.ndarray) -> int:
    return int(np.linalg.matrix_rank(m, tol=1e-9)) if m.size else 0


def choose_held(degeneracies: Sequence[Degeneracy], fixed: set[str]) -> dict[str, str]:
    """Parameters to hold, beyond ``fixed``, so that no degeneracy stays open: name → why.

    Greedy in :data:`HOLD_PREFERENCE` order: a parameter is held when it raises the rank
    of the exponent matrix restricted to the held set, until that rank is the number of
    independent degeneracies.
    """
    if not degeneracies:
        return {}
    g = np.array([d.vector() for d in degeneracies])          # (n_deg, n_names)
    need = _rank(g)
    index = {n: k for k, n in enumerate(FIT_NAMES)}
    held = sorted(fixed & set(FIT_NAMES), key=index.__getitem__)
    rank = _rank(g[:, [index[n] for n in held]])
    out: dict[str, str] = {}
    for name in HOLD_PREFERENCE:
        if rank >= need:
            break
        if name in held:
            continue
        trial = [*held, name]
        r = _rank(g[:, [index[n] for n in trial]])
        if r > rank:
            held, rank = trial, r
            why = [d.why for d in degeneracies if d.exponents.get(name, 0.0) != 0.0]
            out[name] = "; ".join(why)
    return out


def combination_exponents(target: str, degeneracies: Sequence[Degeneracy],
                          held: Sequence[str]) -> dict[str, float] | None:
    """Exponents of the monomial target · Π held^a_h that no degeneracy changes, or ``None``
    when the target moves along no degeneracy (it is determined on its own).

    Solves G_H a = −G e_target (G the exponent matrix, H the held columns) in least squares;
    exact when the held set breaks every degeneracy.
    """
    if not degeneracies:
        return None
    g = np.array([d.vector() for d in degeneracies])
    index = {n: k for k, n in enumerate(FIT_NAMES)}
    gt = g[:, index[target]]
    if not np.any(gt):
        return None
    cols = [index[h] for h in held]
    if not cols:
        return None
    a, *_ = np.linalg.lstsq(g[:, cols], -gt, rcond=None)
    if not np.allclose(g[:, cols] @ a, -gt, atol=1e-9):
        return None
    out = {target: 1.0}
    for h, v in zip(held, a, strict=True):
        if abs(v) > 1e-9:
            out[h] = float(round(v * 2) / 2) if abs(v * 2 - round(v * 2)) < 1e-9 else float(v)
    return out if len(out) > 1 else None


def format_monomial(exponents: dict[str, float]) -> str:
    """``{'a': 1, 'b': -1, 'c': -2}`` → ``"a / (b · c^2)"``."""
    def term(name: str, e: float) -> str:
        e = abs(e)
        return name if e == 1.0 else f"{name}^{e:g}"

    num = [term(n, e) for n, e in exponents.items() if e > 0]
    den = [term(n, e) for n, e in exponents.items() if e < 0]
    top = " · ".join(num) if num else "1"
    if not den:
        return top
    bottom = den[0] if len(den) == 1 else f"({' · '.join(den)})"
    return f"{top} / {bottom}"


def combinations(params: RobotParams, values: dict[str, float], std_error: dict[str, float],
                 *, held: dict[str, str], fixed: set[str],
                 degeneracies: Sequence[Degeneracy]) -> list[dict[str, Any]]:
    """What the data determine where single parameters are not, as JSON-ready dicts
    (``name``, ``exponents``, ``value``, ``std_error``, ``interval_95``, ``why``):

    - per side, K_t·η_G and η_G·B_m (only the products enter; η_G is held);
    - for each fitted parameter moving along an open degeneracy, the monomial of it and
      the held parameters that no degeneracy changes (its value assumes the held ones;
      the monomial does not).
    """
    from ddwmr_twin.calibration.intervals import Z95

    out: list[dict[str, Any]] = []

    def add(exps: dict[str, float], base: str, why: str) -> None:
        value = 1.0
        for n, e in exps.items():
            value *= value_of(params, n) ** e
        rel = std_error[base] / values[base] if base in std_error and values[base] else 0.0
        se = abs(value * rel)
        out.append({"name": format_monomial(exps), "exponents": exps, "value": value,
                    "std_error": se, "interval_95": [value - Z95 * se, value + Z95 * se],
                    "why": why})

    for s in SIDES:
        eta = f"{s}.gear_efficiency"
        for key, what in (("torque_constant_nm_per_a", "the torque K_t·η_G·i"),
                          ("viscous_friction_nms", "the friction torque η_G·B_m·ω_m"),
                          ("coulomb_friction_nm", "the dry friction torque η_G·τ_c")):
            n = f"{s}.{key}"
            if n in values:
                add({n: 1.0, eta: 1.0}, n,
                    f"only the product enters {what}: gear_efficiency is held at its value "
                    f"({value_of(params, eta):g}) and {key} carries the product")
    held_names = [n for n in FIT_NAMES if (n in held or n in fixed)
                  and value_of(params, n) != 0.0]      # a friction held at 0 is no base
    for n in values:
        exps = combination_exponents(n, degeneracies, held_names)
        if exps is None:
            continue
        why = "; ".join(d.why for d in degeneracies if d.exponents.get(n, 0.0)
                        and any(d.exponents.get(h, 0.0) for h in exps if h != n))
        add(exps, n, f"{n} alone assumes the held {', '.join(h for h in exps if h != n)}: "
                     + why)
    return out
