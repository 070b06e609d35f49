"""An independent model of the robot, for checking the fit on logs it did not make.

Written from the paper's equations (1)–(4) directly, with scipy's ``solve_ivp`` and none of
the project's simulation code, plus what a real drive has and the fit's model only
approximates or lacks:

- **dry friction** on each motor shaft with exact stick-slip: a sliding shaft feels
  −τ_c sgn ω, a stuck one stays stuck while the torque that holds it is within ±τ_c (events
  of ``solve_ivp`` at the zero crossings and the break-aways, the mode after each from the
  instantaneous complementarity problem);
- an **input delay**: the logged voltage of sample k acts from t_k + delay;
- **PWM quantisation**: the driver applies the voltage rounded to a duty step of
  supply/``pwm_levels``;
- **encoder quantisation**: a logged wheel speed is the count difference over the last
  sample, 2π·Δcounts/(cpr·h);
- optionally **torque ripple** on each motor, A·sin(p·φ_m) (a misfit the model lacks).

Mechanics in wheel speeds from the Lagrangian of the rolling robot:
M ω̇ = τ with M = m/4·[[r_R², r_R r_L], [r_R r_L, r_L²]] + J/(4W²)·[[r_R², −r_R r_L],
[−r_R r_L, r_L²]] + diag(J_W), m and J the whole robot's mass and yaw inertia, and the wheel
torque τ_s = η i_G (K_t i − B_m i_G ω_s + e_s) (e_s the shaft friction, ripple added to it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from ddwmr_twin.io.robot_log import RobotLog
from ddwmr_twin.model.params import RobotParams

STALL_S = 1e-6
"""How long a shaft that stalls the event loop (a Zeno point of stick-slip) is held stuck
[s]: its holding torque exceeds τ_c there by a hair, for a microsecond."""


@dataclass(frozen=True)
class Extras:
    """What the independent model adds (module docstring)."""

    pwm_levels: int | None = 1000
    cpr: int | None = 4096
    current_noise_a: float = 0.0
    pose_noise_m: float = 0.0
    ripple_nm: float = 0.0
    ripple_periods: int = 6
    seed: int = 0


class _Robot:
    def __init__(self, p: RobotParams, extras: Extras) -> None:
        sides = (p.right, p.left)
        self.R = np.array([s.resistance_ohm for s in sides])
        self.L = np.array([s.inductance_h for s in sides])
        self.Ke = np.array([s.ke_vs for s in sides])
        self.Kt = np.array([s.torque_constant_nm_per_a for s in sides])
        self.B = np.array([s.viscous_friction_nms for s in sides])
        self.tau = np.array([s.coulomb_friction_nm for s in sides])
        self.ig = np.array([s.gear_ratio for s in sides])
        self.eta = np.array([s.gear_efficiency for s in sides])
        r = np.array([s.wheel_radius_m for s in sides])
        jw = np.array([s.wheel_inertia_kgm2 for s in sides])
        w = p.half_track_m
        m = p.chassis_mass_kg + sum(s.wheel_mass_kg for s in sides)
        j = p.chassis_yaw_inertia_kgm2 + sum(s.wheel_mass_kg * w * w + 0.5 * s.wheel_inertia_kgm2
                                             for s in sides)
        rr = np.outer(r, r)
        flip = np.array([[1.0, -1.0], [-1.0, 1.0]])
        self.M = m / 4.0 * rr + j / (4.0 * w * w) * rr * flip + np.diag(jw)
        self.Minv = np.linalg.inv(self.M)
        self.r, self.w = r, w
        self.ripple = extras.ripple_nm
        self.periods = extras.ripple_periods

    def torque(self, i: np.ndarray, om: np.ndarray, phi: np.ndarray,
               e: np.ndarray) -> np.ndarray:
        """Wheel torques for shaft friction e."""
        rip = self.ripple * np.sin(self.periods * self.ig * phi) if self.ripple else 0.0
        return self.eta * self.ig * (self.Kt * i - self.B * self.ig * om + e + rip)

    def holding(self, mode: tuple[int, int], y: np.ndarray) -> np.ndarray:
        """Shaft friction of ``mode``: sliding −τσ, stuck whatever keeps ω̇ = 0."""
        i, om, phi = y[0:2], y[2:4], y[4:6]
        e = np.array([-self.tau[k] * mode[k] for k in range(2)], float)
        stuck = [k for k in range(2) if mode[k] == 0]
        if not stuck:
            return e
        # M ω̇ = τ(e), ω̇_S = 0; τ is affine in e: τ = τ0 + D e, D = diag(η i_G)
        d = self.eta * self.ig
        tau0 = self.torque(i, om, phi, np.zeros(2))
        if len(stuck) == 2:
            return -tau0 / d
        s = stuck[0]
        o = 1 - s
        # ω̇ = M⁻¹ (τ0 + D e); row s of M⁻¹ (τ0 + D e) = 0 for e_s
        row = self.Minv[s]
        e[s] = -(row @ tau0 + row[o] * d[o] * e[o]) / (row[s] * d[s])
        return e

    def rhs(self, mode: tuple[int, int], u: np.ndarray):
        def f(t: float, y: np.ndarray) -> np.ndarray:
            i, om, phi, th = y[0:2], y[2:4], y[4:6], y[8]
            e = self.holding(mode, y)
            di = (u - self.R * i - self.Ke * self.ig * om) / self.L
            dom = self.Minv @ self.torque(i, om, phi, e)
            for k in range(2):
                if mode[k] == 0:
                    dom[k] = 0.0
            nu = 0.5 * (self.r[0] * om[0] + self.r[1] * om[1])
            yaw = (self.r[0] * om[0] - self.r[1] * om[1]) / (2.0 * self.w)
            return np.concatenate([di, dom, om, [nu * math.cos(th), nu * math.sin(th), yaw]])
        return f

    def mode_at(self, y: np.ndarray, u: np.ndarray, forced: dict[int, int]) -> tuple[int, int]:
        fixed = []
        for k in range(2):
            if k in forced:
                fixed.append(forced[k])
            elif y[2 + k] != 0.0:
                fixed.append(int(math.copysign(1.0, y[2 + k])))
            else:
                fixed.append(None)
        for a in ((fixed[0],) if fixed[0] is not None else (0, 1, -1)):
            for b in ((fixed[1],) if fixed[1] is not None else (0, 1, -1)):
                mode = (a, b)
                e = self.holding(mode, y)
                ok = True
                acc = self.rhs(mode, u)(0.0, y)[2:4]
                for k in range(2):
                    if fixed[k] is not None:
                        continue
                    if mode[k] == 0 and abs(e[k]) > self.tau[k] * (1 + 1e-9):
                        ok = False
                    if mode[k] != 0 and not acc[k] * mode[k] > 0.0:
                        ok = False
                if ok:
                    return mode
        return (fixed[0] or 0, fixed[1] or 0)

    def events(self, mode: tuple[int, int], u: np.ndarray):
        evs = []
        for k in range(2):
            if mode[k] != 0:
                def cross(t, y, k=k):
                    return y[2 + k]
                cross.terminal = True
                cross.direction = -mode[k]
                evs.append(cross)
            else:
                def brk(t, y, k=k):
                    return abs(self.holding(mode, y)[k]) - self.tau[k]
                brk.terminal = True
                brk.direction = 1
                evs.append(brk)
        return evs


def simulate(truth: RobotParams, time_s: np.ndarray, u_logged: np.ndarray, *,
             extras: Extras = Extras()) -> RobotLog:
    """The log of ``truth`` driven by the logged voltages ``u_logged`` (N, 2) at ``time_s``
    (uniform), from rest (module docstring)."""
    rob = _Robot(truth, extras)
    rng = np.random.default_rng(extras.seed)
    h = float(time_s[1] - time_s[0])
    delay = truth.input_delay_s
    supply = truth.supply_voltage_v
    applied = u_logged.copy()
    if extras.pwm_levels:
        step = supply / extras.pwm_levels
        applied = np.round(applied / step) * step
    # switch times of the applied voltage: t_k + delay
    n = time_s.size
    y = np.zeros(9)
    states = np.zeros((n, 9))
    mode = None
    switch = time_s + delay
    t = time_s[0]
    k_in = -1                     # index of the acting voltage (−1: 0 V before any)
    for k in range(1, n):
        t_end = time_s[k]
        while t < t_end - 1e-15:
            nxt = switch[k_in + 1] if k_in + 1 < n else math.inf
            seg_end = min(t_end, nxt)
            u = applied[k_in] if k_in >= 0 else np.zeros(2)
            stalls = 0
            while t < seg_end - 1e-15:
                if mode is None:
                    mode = rob.mode_at(y, u, {})
                if stalls >= 2:
                    # a shaft at rest on the verge of breaking away, whose acceleration
                    # reverses at once: slip ends where it begins (no progress, a Zeno
                    # point); held stuck over STALL_S, then its mode is chosen afresh
                    mode = tuple(0 if y[2 + j] == 0.0 else mode[j] for j in range(2))
                    sol = solve_ivp(rob.rhs(mode, u), (t, min(seg_end, t + STALL_S)), y,
                                    method="DOP853", rtol=1e-10, atol=1e-12)
                    y, t, mode, stalls = sol.y[:, -1].copy(), float(sol.t[-1]), None, 0
                    continue
                t_was = t
                sol = solve_ivp(rob.rhs(mode, u), (t, seg_end), y, method="DOP853",
                                rtol=1e-10, atol=1e-12, events=rob.events(mode, u))
                y = sol.y[:, -1].copy()
                t = float(sol.t[-1])
                stalls = stalls + 1 if sol.status == 1 and t - t_was <= 1e-12 else 0
                if sol.status == 1:           # an event: which one
                    forced = {j: mode[j] for j in range(2) if mode[j] != 0}
                    for j, te in enumerate(sol.t_events):
                        if te.size:
                            if mode[j] != 0:
                                y[2 + j] = 0.0
                                forced.pop(j, None)
                            else:
                                e = rob.holding(mode, y)[j]
                                forced[j] = -int(math.copysign(1.0, e))
                    mode = rob.mode_at(y, u, forced)
                for j in range(2):
                    if mode[j] == 0:
                        y[2 + j] = 0.0
            if seg_end >= nxt - 1e-15 and nxt <= t_end + 1e-15:
                k_in += 1
                mode = None if mode is None else mode
        states[k] = y
    speeds = states[:, 2:4].copy()
    if extras.cpr:
        counts = np.floor(states[:, 4:6] * extras.cpr / (2.0 * math.pi))
        speeds = np.zeros_like(speeds)
        speeds[1:] = np.diff(counts, axis=0) * 2.0 * math.pi / (extras.cpr * h)
    currents = states[:, 0:2] + extras.current_noise_a * rng.standard_normal((n, 2))
    pose = states[:, 6:9] + np.column_stack([extras.pose_noise_m * rng.standard_normal((n, 2)),
                                             np.zeros(n)])
    return RobotLog(time_s=time_s, voltage_v=u_logged, wheel_speed_rad_s=speeds,
                    current_a=currents, pose=pose, source="independent model")


def multisine(duration_s: float, rate_hz: float, *, amplitude_v: float, seed: int,
              band_hz: tuple[float, float] = (0.2, 8.0)) -> tuple[np.ndarray, np.ndarray]:
    """A zero-mean multisine per side (tones alternating between the sides, random phases,
    amplitudes falling as 1/f), faded in and out over 0.5 s: (time_s, u (N, 2))."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(duration_s * rate_hz) + 1) / rate_hz
    f0 = 1.0 / duration_s
    freqs = np.arange(max(1, round(band_hz[0] / f0)), round(band_hz[1] / f0) + 1) * f0
    u = np.zeros((t.size, 2))
    for j, f in enumerate(freqs):
        u[:, j % 2] += np.cos(2 * math.pi * f * t + rng.uniform(0, 2 * math.pi)) / max(f, 0.5)
    u /= np.max(np.abs(u), axis=0)
    fade = np.clip(np.minimum(t, t[-1] - t) / 0.5, 0.0, 1.0)
    return t, amplitude_v * u * fade[:, None]
