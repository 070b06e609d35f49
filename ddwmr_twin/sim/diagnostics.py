"""Warnings a practitioner wants about a finished run: what the tracking figures do not say.

:func:`run_warnings` looks at a :class:`~ddwmr_twin.sim.result.SimulationResult` (the plant's
true state, per control tick) and returns a list of warnings, each a dict ``{kind, time_s,
value, limit, unit, hint}`` (``time_s`` [s]: when it was worst, or for a duration when its
longest stretch began). Every threshold has a physical reason, written beside it and in
docs/warnings.md with the figures it was set against; the paper's circle and eight raise none.

========================  ====================================================================
kind                      what is checked
========================  ====================================================================
``voltage_chatter``       reversals of a terminal voltage across ±50 % of the supply, per
                          second (worst 1 s window, either wheel)
``voltage_saturation``    the longest stretch with a terminal voltage at the supply
``wheel_slip``            largest sliding speed of a drive wheel's contact (MuJoCo plant)
``tipping``               smallest tipping margin from the chassis' accelerations: caster
                          lift, drive-wheel lift under braking, roll over a wheel-caster line
``current_limit``         the armature current at the plant's ``current_limit_a``
``model_mismatch``        the design model's one-period prediction error of the motor speeds
                          (the inner loop's model), relative to how much they changed,
                          RMS over the run
``reference_too_fast``    the reference asks for more wheel speed than the supply gives, or
                          more acceleration than the wheels' friction carries
========================  ====================================================================
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from ddwmr_twin.controllers.batched_limits import BatchedDriveLimits
from ddwmr_twin.controllers.limits import GRAVITY_M_S2, DriveLimits
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario

__all__ = ["run_warnings", "run_figures", "Figure", "CHECKS", "CHATTER_LEVEL",
           "CHATTER_PER_S", "SATURATION_S", "SLIP_M_S", "TIPPING_MARGIN", "MISMATCH_RATIO",
           "ACCEL_SMOOTHING_S"]

CHATTER_LEVEL = 0.5
"""A reversal is counted when a voltage goes from above +50 % of the supply to below −50 %
(or back): a full swing of the drive, not the small sign changes of a robot holding still."""
CHATTER_PER_S = 10.0
"""Reversals per second (either wheel, worst 1 s window) above which the voltage chatters:
five full swings a second, a period of 0.2 s, faster than anything the outer loop (its poles
5 and 6 rad/s, time constants 0.17–0.2 s) or a path asks for. Measured
(``benchmarks/warning_figures.py``): 0 on the paper's runs and their ±10 % samples, at most
2–3 per second on legitimate hard manoeuvres (a dash, the MPC turning on the spot), 31–331
per second when the drive fights a plant it does not know or a wheel that slides."""
SATURATION_S = 1.0
"""Longest stretch [s] with a voltage at the supply above which the supply, not the
controller, sets the motion: longer than any launch from rest (the robot reaches 90 % of its
top speed in 0.05–0.1 s at full voltage; the MPC's deliberate full-voltage launch onto the
eight holds it 0.68–0.70 s), so the reference or the load asks more than the supply gives.
Measured: the paper's runs at most 2 ms, a 3× heavier robot with its payload spread out
2.1 s (with chatter and slip)."""
SLIP_M_S = 0.05
"""Sliding speed of a drive wheel's contact [m/s] above which the wheel slips: MuJoCo's soft
contact creeps by a few mm/s on every rolling run (the paper's runs 4.3 mm/s, their ±10 %
samples at most 5.2 mm/s, the MPC 5.6 mm/s, a 25 kg payload 6.0 mm/s); ten times that is
sliding, which the controller's model (rolling without slip) does not have. Measured when
sliding: 0.14–10.5 m/s."""
TIPPING_MARGIN = 0.1
"""Smallest tipping margin (the share of a support's static load it keeps, estimated from
the drive wheels' forces: :func:`_tipping`) below which the robot is about to tip. The
controller's own bounds keep 20 % by design (``traction_fraction`` 0.8 of the caster-lift
acceleration); the estimate is quasi-static and MuJoCo's contact dynamics dip 0.05–0.06
below it at a launch (the eight: 0.264 estimated, MuJoCo's caster load 0.21; its ±10 %
samples down to 0.115, MuJoCo 0.05), so 0.1 estimated is about 5 % of the caster's load
left in MuJoCo. Measured beyond: a centre of mass 2 cm ahead of the axle where the design
assumes 5 cm, −0.58 (MuJoCo's caster off the floor for 0.5 s)."""
MISMATCH_RATIO = 0.5
"""Relative one-period prediction error of the motor speeds above which the design model does
not describe the plant: it explains less than half of how they change each period, so the
loop gains the design placed are off by about as much. Measured: the paper's runs on the
twin 0.12–0.13 (the twin's contacts and wheel inertias; 0 on the analytic plant, which is
the model), realistic sensors 0.08–0.10, other controllers 0.11–0.12, ±10 % plant samples
up to 0.27; a 25 kg payload the design does not know 1.08, a 3× heavier robot 0.99–1.85,
and 0.99 when a wheel slides (a push, a slippery patch)."""
ACCEL_SMOOTHING_S = 0.02
"""The accelerations of the tipping margin are averaged over this [s] (about the inner
loop's slowest time constant, 1/50 s): the contacts' jitter within a few physics steps does
not tip a robot."""
_AT_SUPPLY = 1.0 - 1e-6
_AT_CURRENT_LIMIT = 1.0 - 1e-3
"""A current within 0.1 % of the limit is at it (the motor model clips it there)."""
_STEER_SPEED_M_S = 0.05
"""Below this path speed [m/s] (the controller's ν_min) the reference's yaw rate is not
judged: the robot turns there on the spot, within its own yaw-rate bound."""


class Figure(NamedTuple):
    """One check's figure over a run: its ``value`` (in the check's unit), when it was worst
    (``time_s`` [s]) and the sentence a warning would say."""

    value: float
    time_s: float
    hint: str


def _params(result: SimulationResult, scenario: Scenario) -> RobotParams:
    p = result.info.get("params")
    return p if isinstance(p, RobotParams) else scenario.params


def _chatter(result: SimulationResult, supply_v: float) -> Figure | None:
    """Hysteresis reversals across ±CHATTER_LEVEL of the supply, worst 1 s window."""
    level = CHATTER_LEVEL * supply_v
    t = result.time_s
    worst, t_worst, total = 0, 0.0, 0
    for side in range(2):
        u = result.voltage_v[:, side]
        state = np.where(u >= level, 1, np.where(u <= -level, -1, 0))
        k = np.nonzero(state)[0]
        if k.size < 2:
            continue
        flips = k[1:][np.diff(state[k]) != 0]          # ticks where the sign flipped
        total += flips.size
        if flips.size == 0:
            continue
        tf = t[flips]
        count = np.searchsorted(tf, tf + 1.0, side="left") - np.arange(tf.size)
        i = int(np.argmax(count))
        if count[i] > worst:
            worst, t_worst = int(count[i]), float(tf[i])
    return Figure(float(worst), t_worst,
                  f"the terminal voltage swung between ±{level:g} V {worst} times in the "
                  f"second from {t_worst:.2f} s ({total} times in all): the drive fights "
                  "the plant; a design model far from the plant ([controller_model]), "
                  "wheel slip or a control rate too low for it")


def _saturation(result: SimulationResult, supply_v: float) -> Figure | None:
    """The longest stretch [s] with a terminal voltage at the supply."""
    at = (np.abs(result.voltage_v) >= supply_v * _AT_SUPPLY).any(axis=1)[:-1]
    n = at.size
    if n == 0:
        return None
    if not at.any():
        return Figure(0.0, 0.0, "no voltage reached the supply")
    dt = float(result.time_s[1] - result.time_s[0])
    edges = np.diff(np.concatenate(([0], at.astype(np.int8), [0])))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    k = int(np.argmax(ends - starts))
    longest, t_start = float((ends - starts)[k] * dt), float(result.time_s[starts[k]])
    return Figure(longest, t_start,
                  f"a voltage stayed at the supply ±{supply_v:g} V for {longest:.2f} s from "
                  f"{t_start:.2f} s ({at.sum() * dt:.2f} s in all, {100 * at.mean():.1f} % of "
                  "the run): the supply, not the controller, set the motion there (an inner "
                  "loop with state feedback runs open while clipped); the reference or the "
                  "load asks more than the supply gives")


def _slip(result: SimulationResult) -> Figure | None:
    slip = result.wheel_slip_m_s
    if slip is None or not np.isfinite(slip).any():
        return None
    per_tick = np.nanmax(np.where(np.isfinite(slip), slip, -np.inf), axis=1)
    k = int(np.argmax(per_tick))
    peak = float(per_tick[k])
    dt = float(result.time_s[1] - result.time_s[0]) if result.n_samples > 1 else 0.0
    slipping = float(np.sum(per_tick > SLIP_M_S) * dt)
    return Figure(peak, float(result.time_s[k]),
                  f"a drive wheel slid at up to {peak:.3g} m/s ({slipping:.2f} s above "
                  f"{SLIP_M_S:g} m/s): the wheels' friction did not carry the forces asked; "
                  "the controller's model assumes rolling without slip")


def _smoothed(x: np.ndarray, dt: float) -> np.ndarray:
    """``x`` averaged over ACCEL_SMOOTHING_S (a trailing window; shape kept)."""
    w = max(1, round(ACCEL_SMOOTHING_S / dt))
    if x.size < w or w == 1:
        return x
    c = np.cumsum(np.concatenate(([0.0], x)))
    out = np.empty_like(x)
    out[w - 1:] = (c[w:] - c[:-w]) / w
    out[:w - 1] = c[1:w] / np.arange(1, w)
    return out


def _drive_acceleration(result: SimulationResult, p: RobotParams) -> np.ndarray:
    """The forward acceleration the drive wheels' ground forces give the robot [m/s²],
    shape (N−1,): F_s = (η i_G (K_t i − B_m ω_m − τ_c sgn ω_m) − (b_W ω_m + J_W ω̇_m) / i_G)
    / r per side (the gearbox and wheel balance of eq. (2), with the motor's dry friction τ_c
    and the wheel joint's own damping b_W of a user's MJCF robot), (F_R + F_L) / m. Forces
    at the floor pitch the robot; a push at the chassis does not, so it is left out (it is
    not in these forces)."""
    dt = float(result.time_s[1] - result.time_s[0])
    total = np.zeros(result.n_samples - 1)
    for k, s in enumerate((p.right, p.left)):
        wm = result.wheel_speed_rad_s[:, k] * s.gear_ratio
        i = 0.5 * (result.current_a[:-1, k] + result.current_a[1:, k])
        wmid = 0.5 * (wm[:-1] + wm[1:])
        drive = s.torque_constant_nm_per_a * i - s.viscous_friction_nms * wmid
        tc = s.coulomb_friction_nm       # dry friction: −τ_c sgn ω_m sliding, holds when stuck
        dry = np.where(wmid != 0.0, tc * np.sign(wmid), np.clip(drive, -tc, tc))
        torque = s.gear_efficiency * s.gear_ratio * (drive - dry)
        loss = (s.wheel_damping_nms * wmid + s.wheel_inertia_kgm2 * np.diff(wm) / dt) \
            / s.gear_ratio
        total += (torque - loss) / s.wheel_radius_m
    return _smoothed(total / p.total_mass_kg, dt)


def _tipping(result: SimulationResult, p: RobotParams) -> Figure | None:
    """Margins of the three ways to tip, from the drive wheels' forces and the turn (the
    rigid-body balance of the controller's bounds, docs/controller.md: centre of mass at
    wheel-centre height h = r_W, d ahead of the axle, caster c ahead)."""
    if result.n_samples < 3:
        return None
    dt = float(result.time_s[1] - result.time_s[0])
    g = GRAVITY_M_S2
    h = 0.5 * (p.right.wheel_radius_m + p.left.wheel_radius_m)
    c, d, w = p.caster_distance_m, p.com_offset_m, p.half_track_m
    a = _drive_acceleration(result, p)
    lat = _smoothed((result.nu_m_s * result.omega_rad_s)[:-1], dt)  # centripetal [m/s²]
    margins = {}
    if d > 0.0:
        margins["the caster lifts (accelerating)"] = 1.0 - a * h / (g * d)
    margins["the drive wheels lift (braking)"] = 1.0 + a * h / (g * (c - d))
    lever = w * (c - d) / math.hypot(w, c)            # CoM to a wheel-caster line [m]
    margins["it rolls over a wheel and the caster (turning)"] = \
        1.0 - np.abs(lat) * h / (g * lever)
    worst_name, worst_k, worst = "", 0, math.inf
    for name, m in margins.items():
        k = int(np.argmin(m))
        if m[k] < worst:
            worst_name, worst_k, worst = name, k, float(m[k])
    return Figure(worst, float(result.time_s[worst_k]),
                  f"{worst_name} at {result.time_s[worst_k]:.2f} s: the support keeps "
                  f"{100 * worst:.0f} % of its static load (below 0 it leaves the floor); "
                  "the accelerations exceed what the robot's geometry carries")


def _current_limit(result: SimulationResult, p: RobotParams) -> Figure | None:
    """The largest armature current as a share of the plant's current limit (1: at it)."""
    limit = p.current_limit_a
    if limit is None:
        return None
    peak_per_tick = np.abs(result.current_a).max(axis=1)
    at = peak_per_tick >= limit * _AT_CURRENT_LIMIT
    k = int(np.argmax(at)) if at.any() else int(np.argmax(peak_per_tick))
    dt = float(result.time_s[1] - result.time_s[0]) if result.n_samples > 1 else 0.0
    return Figure(float(peak_per_tick.max()) / limit, float(result.time_s[k]),
                  f"the armature current reached the current limit {limit:g} A at "
                  f"{result.time_s[k]:.2f} s ({at.sum() * dt:.2f} s in all): the torque was "
                  "clipped, which the controller's model does not know")


def _mismatch(result: SimulationResult, nominal: RobotParams) -> Figure | None:
    """One-period prediction of the motor state x = [i_R, ω_R, i_L, ω_L] by the design model
    (zero-order hold of eq. (4) at the control period) from the plant's true x[k] and the
    applied u[k]; the error of the motor speeds relative to their change, RMS over the run
    (the worst 1 s window for its time)."""
    import scipy.linalg  # lazy: loaded by the controller's design already

    from ddwmr_twin.model.linear_model import state_matrices

    if result.n_samples < 3:
        return None
    ts = float(result.time_s[1] - result.time_s[0])
    a, b, _ = state_matrices(nominal)
    blk = np.zeros((6, 6))
    blk[:4, :4], blk[:4, 4:] = a * ts, b * ts
    e = scipy.linalg.expm(blk)
    ad, bd = e[:4, :4], e[:4, 4:]
    ratio = np.array([nominal.right.gear_ratio, nominal.left.gear_ratio])
    motor = result.wheel_speed_rad_s * ratio
    x = np.column_stack([result.current_a[:, 0], motor[:, 0], result.current_a[:, 1],
                         motor[:, 1]])
    pred = x[:-1] @ ad.T + result.voltage_v[:-1] @ bd.T
    err = (x[1:] - pred)[:, [1, 3]]
    change = (x[1:] - x[:-1])[:, [1, 3]]
    e2, c2 = np.sum(err**2, axis=1), np.sum(change**2, axis=1)
    if not c2.sum() > 0.0:
        return None
    rel = math.sqrt(float(e2.sum() / c2.sum()))
    w = max(1, round(1.0 / ts))
    ce = np.cumsum(np.concatenate(([0.0], e2)))
    k = int(np.argmax(ce[w:] - ce[:-w])) if e2.size > w else 0
    return Figure(rel, float(result.time_s[k]),
                  f"the design model predicts each period's change of the motor speeds "
                  f"with a {100 * rel:.0f} % error (RMS over the run; largest in the second "
                  f"from {result.time_s[k]:.2f} s): the plant does not move like the robot "
                  "the controller was designed on (another mass or motor: "
                  "[controller_model], [parameters]; a load the design model lacks, such as "
                  "tyres that scrub in a turn or dry friction; wheel slip; a push)")


def _reference(result: SimulationResult, scenario: Scenario, p: RobotParams) -> Figure | None:
    """The reference's wheel speeds against the top speed at the full supply, and its
    accelerations against the wheels' friction and the caster (DriveLimits of the plant at
    full friction and supply, at the reference's own speed and yaw rate)."""
    ref = scenario.reference
    if ref is None or result.n_samples < 2:
        return None
    t = result.time_s
    _, _, dx, dy, ddx, ddy = (np.asarray(v, float) for v in ref.evaluate(t))
    v = np.hypot(dx, dy)
    moving = v > 1e-9
    vs = np.where(moving, v, 1.0)
    # the yaw rate of the path's tangent, where it has one: a slow reference turning in
    # place (a cusp) is a turn on the spot, bounded by omega_max, not a yaw acceleration
    steer = v >= _STEER_SPEED_M_S
    omega = np.where(steer, (dx * ddy - dy * ddx) / np.where(steer, v, 1.0) ** 2, 0.0)
    accel = np.where(moving, (dx * ddx + dy * ddy) / vs, np.hypot(ddx, ddy))
    lim = DriveLimits(p, traction_fraction=1.0, voltage_fraction=1.0)
    wheel = v + p.half_track_m * np.abs(omega)
    speed_ratio = wheel / lim.top_speed_m_s
    dt = float(t[1] - t[0])
    alpha = np.gradient(omega, dt) if omega.size > 1 else np.zeros_like(omega)
    big = 1e6     # λ of a request this many times the reference's: its headroom / big
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = BatchedDriveLimits(lim).scale(big * accel, big * alpha,
                                            np.where(moving, v, 0.0), omega)
        accel_ratio = np.where((accel == 0.0) & (alpha == 0.0), 0.0,
                               np.where(lam > 0.0, 1.0 / (big * lam), math.inf))
    accel_ratio = np.where(speed_ratio > 1.0, 0.0, accel_ratio)  # the speed is the story
    ratio = np.maximum(speed_ratio, accel_ratio)
    k = int(np.argmax(speed_ratio)) if speed_ratio.max() > 1.0 else int(np.argmax(ratio))
    if speed_ratio[k] >= accel_ratio[k]:
        what = (f"a wheel speed of {wheel[k]:.3g} m/s (path speed {v[k]:.3g} m/s, yaw rate "
                f"{omega[k]:.3g} rad/s) where the supply gives at most "
                f"{lim.top_speed_m_s:.3g} m/s")
    else:
        what = (f"an acceleration of {accel[k]:.3g} m/s² and {alpha[k]:.3g} rad/s², "
                f"{accel_ratio[k]:.3g} times what the wheels' friction and the caster carry")
    return Figure(float(ratio[k]), float(t[k]),
                  f"at {t[k]:.2f} s the reference asks for {what}: no controller can follow "
                  "it there; slow the reference down")


_ABOVE, _BELOW = "above", "below"
CHECKS: tuple[tuple[str, float, str, str], ...] = (
    ("voltage_chatter", CHATTER_PER_S, "reversals/s", _ABOVE),
    ("voltage_saturation", SATURATION_S, "s", _ABOVE),
    ("wheel_slip", SLIP_M_S, "m/s", _ABOVE),
    ("tipping", TIPPING_MARGIN, "share of the static load kept", _BELOW),
    ("current_limit", _AT_CURRENT_LIMIT, "share of the current limit", _ABOVE + "="),
    ("model_mismatch", MISMATCH_RATIO, "relative prediction error", _ABOVE),
    ("reference_too_fast", 1.0, "ratio to the robot's limit", _ABOVE),
)
"""(kind, limit, unit, when it fires: the value above, at or above, or below the limit)."""


def run_figures(scenario: Scenario, result: SimulationResult) -> dict[str, Figure]:
    """Every check's figure over ``result`` by kind (the ones that apply: voltages and the
    model mismatch in closed loop only, the slip on a plant with contacts, the current with
    a current limit, the reference in closed loop)."""
    p = _params(result, scenario)
    closed = result.mode == "tracking"
    nominal = result.info.get("nominal")
    figs: dict[str, Figure | None] = {}
    if closed:
        figs["voltage_chatter"] = _chatter(result, p.supply_voltage_v)
        figs["voltage_saturation"] = _saturation(result, p.supply_voltage_v)
    figs["wheel_slip"] = _slip(result)
    figs["tipping"] = _tipping(result, p)
    figs["current_limit"] = _current_limit(result, p)
    if closed and isinstance(nominal, RobotParams):
        figs["model_mismatch"] = _mismatch(result, nominal)
    if closed:
        figs["reference_too_fast"] = _reference(result, scenario, p)
    return {k: v for k, v in figs.items() if v is not None}


def _fires(value: float, limit: float, when: str) -> bool:
    if math.isnan(value):
        return False
    if when == _ABOVE:
        return value > limit
    if when == _ABOVE + "=":
        return value >= limit
    return value < limit


def run_warnings(scenario: Scenario, result: SimulationResult) -> list[dict[str, Any]]:
    """The warnings of ``result``: ``{kind, time_s, value, limit, unit, hint}`` for every
    check (:data:`CHECKS`) whose figure (:func:`run_figures`) is beyond its limit, in the
    order of the table in the module docstring; an empty list when nothing is wrong."""
    figs = run_figures(scenario, result)
    out = []
    for kind, limit, unit, when in CHECKS:
        f = figs.get(kind)
        if f is not None and _fires(f.value, limit, when):
            out.append({"kind": kind, "time_s": float(f.time_s), "value": float(f.value),
                        "limit": float(limit), "unit": unit, "hint": f.hint})
    return out
