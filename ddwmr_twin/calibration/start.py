"""Where a fit starts: linear estimates from the log, so that a robot far from Table 2 starts
near its own values (a least-squares fit from a start 3× off can run to a bound).

- **Kinematic** (with a pose): wheel radii and half-track by linear least squares on the
  body speeds the pose shows (:func:`kinematic_start`); the starts below use them.
- **Electrical** (with currents): R_a, L_a, K_e per side by linear least squares on
  u = R i + L di/dt + K_e ω_m (integrated over each sample interval).
- **Mechanical** (always): the kS/kV/kA baseline of the runs
  (:mod:`ddwmr_twin.calibration.baseline`) read through the model. For a side driven with
  speed ω of its wheel, steady sliding and the chassis's common-mode inertia
  J_c = r²·m/2 + J_W per wheel (m the whole robot's mass),

      kA = R J_c / (η i_G K_t),   kV = i_G (K_e + R B_m / K_t) + R b_W / (η i_G K_t),
      kS = R τ_c / K_t,

  (b_W the wheel's own damping, ``wheel_damping_nms``: known, held), so K_t = R J_c /(kA η
  i_G), τ_c = kS K_t / R, and what of kV is not the wheel's damping splits between back-EMF
  and viscous friction in the start's proportion (K_e from the currents, if logged, takes
  precedence). When back-EMF and the wheel's damping leave nothing of kV to the viscous
  friction, it keeps the start's value unless the estimates' electrical damping
  K_t·K_e/R_a is another motor's (:data:`OTHER_MOTOR`): then it starts in the start's
  proportion to it, not at a value that is another robot's (Table 2's B_m on
  a car with 150× smaller motors would otherwise be held there, the log unable to pin it,
  and bias K_t by 2×).

- **Torque** (with currents): K_t, B_m, τ_c per side by linear least squares on the motor
  torque balance M ω̇ = η i_G (K_t i − B_m i_G ω − τ_c sgn ω) − b_W ω, the wheel accelerations ω̇ by
  differences over five samples and M the rolling robot's mass matrix with the start's
  masses and geometry (this one sees dry friction where the first-order baseline, fitted
  to the speeds alone, may trade it for viscous friction).

An estimate that is not positive and finite, or off the start by more than a factor of
:data:`MAX_RATIO`, is dropped (the start value stays).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ddwmr_twin.calibration.baseline import Baseline
from ddwmr_twin.calibration.parameters import value_of
from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.model.params import DriveParams, RobotParams

__all__ = ["kinematic_start", "electrical_start", "mechanical_start", "torque_start",
           "MAX_RATIO", "OTHER_MOTOR"]

MAX_RATIO = 50.0
"""A linear estimate further than this factor from the start value is not used."""

OTHER_MOTOR = 2.0
"""Estimates whose electrical damping K_t·K_e/R_a is further than this factor from the
start's come from another motor than the start's: a B_m the log cannot estimate is scaled
with it (within it, the start's B_m, e.g. a datasheet's, stays)."""


def _keep(out: dict[str, float], name: str, v: float, params: RobotParams,
          free: set[str]) -> None:
    if name not in free or not math.isfinite(v) or v <= 0.0:
        return
    v0 = value_of(params, name)
    if v0 > 0.0 and not (v0 / MAX_RATIO < v < v0 * MAX_RATIO):
        return
    out[name] = float(v)


def kinematic_start(logs: Sequence[RobotLog], params: RobotParams,
                    free: set[str]) -> dict[str, float]:
    """Wheel radii and half-track from the logged pose (empty without): linear least squares
    on the body speeds v = (r_R ω_R + r_L ω_L)/2 and θ̇ = (r_R ω_R − r_L ω_L)/(2W), both by
    differences of the pose over each sample interval against the mean wheel speeds over it.
    The masses and motors of the other starts see the robot through r (kA ∝ r², the mass
    matrix): a radius 20 % off would put K_t 40 % off."""
    if logs[0].pose is None:
        return {}
    rows_v, rhs_v, rows_w, rhs_w = [], [], [], []
    for log in logs:
        h = np.diff(log.time_s)
        x, y, th = log.pose[:, 0], log.pose[:, 1], np.unwrap(log.pose[:, 2])
        mid = 0.5 * (th[1:] + th[:-1])
        v = (np.diff(x) * np.cos(mid) + np.diff(y) * np.sin(mid)) / h
        om = 0.5 * (log.wheel_speed_rad_s[1:] + log.wheel_speed_rad_s[:-1])
        rows_v.append(0.5 * om)
        rhs_v.append(v)
        rows_w.append(np.column_stack([om[:, 0], -om[:, 1]]))
        rhs_w.append(np.diff(th) / h)
    out: dict[str, float] = {}
    try:
        radii, *_ = np.linalg.lstsq(np.vstack(rows_v), np.concatenate(rhs_v), rcond=None)
        turn, *_ = np.linalg.lstsq(np.vstack(rows_w), np.concatenate(rhs_w), rcond=None)
    except np.linalg.LinAlgError:
        return out
    for side, r in zip(SIDES, radii, strict=True):
        _keep(out, f"{side}.wheel_radius_m", float(r), params, free)
    # θ̇ = (r_R/2W) ω_R − (r_L/2W) ω_L: W from each side's coefficient and its radius
    widths = [float(r) / (2.0 * c) for r, c in zip(radii, turn, strict=True) if c > 0.0]
    if len(widths) == 2:
        _keep(out, "half_track_m", 0.5 * (widths[0] + widths[1]), params, free)
    return out


def electrical_start(logs: Sequence[RobotLog], params: RobotParams,
                     free: set[str]) -> dict[str, float]:
    """R_a, L_a, K_e per side from the logged currents (empty without currents)."""
    if logs[0].current_a is None:
        return {}
    out: dict[str, float] = {}
    for k, side in enumerate(SIDES):
        names = [f"{side}.resistance_ohm", f"{side}.inductance_h",
                 f"{side}.back_emf_constant_vs"]
        if not all(n in free for n in names):
            continue
        rows, rhs = [], []
        for log in logs:
            t = log.time_s
            h = np.diff(t)
            i = log.current_a[:, k]
            wm = log.wheel_speed_rad_s[:, k] * params.side(side).gear_ratio
            rows.append(np.column_stack([0.5 * (i[1:] + i[:-1]) * h, np.diff(i),
                                         0.5 * (wm[1:] + wm[:-1]) * h]))
            rhs.append(log.voltage_v[:-1, k] * h)
        try:
            est, *_ = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)
        except np.linalg.LinAlgError:
            continue
        for n, v in zip(names, est, strict=True):
            _keep(out, n, float(v), params, free)
    return out


def _other_motor_viscous(out: dict[str, float], name: str, d: DriveParams, kt: float,
                         ke: float, r: float, free: set[str]) -> None:
    """B_m ``name`` in the start's proportion to the electrical damping K_t·K_e/R_a of the
    estimates, when that is another motor's (more than :data:`OTHER_MOTOR` off the start's)."""
    ratio = (kt * ke / r) / (d.torque_constant_nm_per_a * d.ke_vs / d.resistance_ohm)
    if name in free and not 1.0 / OTHER_MOTOR < ratio < OTHER_MOTOR:
        out[name] = d.viscous_friction_nms * ratio


def mechanical_start(baseline: Baseline, params: RobotParams, free: set[str],
                     electrical: dict[str, float]) -> dict[str, float]:
    """K_t, K_e, B_m, τ_c per side from the baseline (module docstring), given R_a (the
    electrical estimate or the start value) and the held gear ratio, efficiency, radii and
    masses."""
    out: dict[str, float] = {}
    m = params.total_mass_kg
    for k, side in enumerate(SIDES):
        d = params.side(side)
        ks, kv, ka = baseline.ks_v[k], baseline.kv_vs_per_rad[k], baseline.ka_vs2_per_rad[k]
        if not (kv > 0.0 and ka > 0.0 and math.isfinite(kv + ka + ks)):
            continue
        r = electrical.get(f"{side}.resistance_ohm", d.resistance_ohm)
        ig, eta = d.gear_ratio, d.gear_efficiency
        j_c = d.wheel_radius_m**2 * m / 2.0 + d.wheel_inertia_kgm2
        kt = r * j_c / (ka * eta * ig)
        _keep(out, f"{side}.torque_constant_nm_per_a", kt, params, free)
        kt = out.get(f"{side}.torque_constant_nm_per_a", d.torque_constant_nm_per_a)
        kv = kv - r * d.wheel_damping_nms / (eta * ig * kt)     # the motor's share of kV
        vis = f"{side}.viscous_friction_nms"
        ke_name = f"{side}.back_emf_constant_vs"

        if not kv > 0.0:         # the wheel's damping holds all of kV
            _other_motor_viscous(out, vis, d, kt, electrical.get(ke_name, d.ke_vs), r, free)
            continue
        if ke_name in electrical:
            ke = electrical[ke_name]
        else:
            # the start's split of kV between back-EMF and viscous friction
            friction_share = (r * d.viscous_friction_nms / kt) / (
                d.ke_vs + r * d.viscous_friction_nms / kt)
            ke = (1.0 - friction_share) * kv / ig
            _keep(out, ke_name, ke, params, free)
            ke = out.get(ke_name, d.ke_vs)
        bm = (kv / ig - ke) * kt / r
        if bm > 0.0:
            _keep(out, vis, bm, params, free)
        else:                    # kV holds no more than back-EMF and the wheel's damping
            _other_motor_viscous(out, vis, d, kt, ke, r, free)
        if ks > 0.0 and f"{side}.coulomb_friction_nm" in free:
            out[f"{side}.coulomb_friction_nm"] = float(ks * kt / r)
    return out


def torque_start(logs: Sequence[RobotLog], params: RobotParams,
                 free: set[str]) -> dict[str, float]:
    """K_t, B_m, τ_c per side from the logged currents (module docstring; empty without)."""
    if logs[0].current_a is None:
        return {}
    sides = (params.right, params.left)
    r = np.array([d.wheel_radius_m for d in sides])
    w = params.half_track_m
    m, j = params.total_mass_kg, params.total_yaw_inertia_kgm2
    rr = np.outer(r, r)
    mass = m / 4.0 * rr + j / (4.0 * w * w) * rr * np.array([[1.0, -1.0], [-1.0, 1.0]]) \
        + np.diag([d.wheel_inertia_kgm2 for d in sides])
    rows: list[list[np.ndarray]] = [[], []]
    rhs: list[list[np.ndarray]] = [[], []]
    for log in logs:
        t, om, i = log.time_s, log.wheel_speed_rad_s, log.current_a
        if t.size < 12:
            continue
        acc = (om[5:] - om[:-5]) / (t[5:] - t[:-5])[:, None]
        mid = slice(2, t.size - 3)
        torque = acc @ mass.T                          # wheel torques, (N-5, 2)
        for k, d in enumerate(sides):
            g = d.gear_efficiency * d.gear_ratio
            wm = om[mid, k]
            rows[k].append(np.column_stack([i[mid, k], -d.gear_ratio * wm, -np.sign(wm)]))
            rhs[k].append((torque[:, k] + d.wheel_damping_nms * wm) / g)
    out: dict[str, float] = {}
    for k, side in enumerate(("right", "left")):
        if not rows[k]:
            continue
        est, *_ = np.linalg.lstsq(np.vstack(rows[k]), np.concatenate(rhs[k]), rcond=None)
        for n, v in zip(("torque_constant_nm_per_a", "viscous_friction_nms",
                         "coulomb_friction_nm"), est, strict=True):
            name = f"{side}.{n}"
            if n == "coulomb_friction_nm":
                if name in free and math.isfinite(v) and v > 0.0:
                    out[name] = float(v)
            else:
                _keep(out, name, float(v), params, free)
    return out
