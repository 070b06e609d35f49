"""Nonlinear model predictive control on the unicycle + motor model, voltages as the inputs.

**Model** (the design parameters): the paper's linear motor + chassis model of eq. (1)–(4),
ż = A z + B u with z = [i_R, ω_mR, i_L, ω_mL] and [ν, ω] = C z, discretised exactly for a
zero-order hold of the voltages over the MPC step h (matrix exponential; the integral of z
over the step too), under the unicycle kinematics ẋ = ν cos θ, ẏ = ν sin θ, θ̇ = ω: over a
step θ advances by exactly ∫ω dt, and the position by the chord of the travelled distance
∫ν dt at the mid-step heading (exact for a constant-curvature step).

**Problem**, every MPC step, from the measured state (pose, currents, wheel speeds):

    min over u_0 … u_{N−1}:  Σ_k  ‖p_k − p_ref,k‖²/σ_p² + [c,s](θ_k) − [c,s](θ_ref,k)‖²/σ_θ²
                               + (ν_k − ν_ref,k)²/σ_ν² + (ω_k − ω_ref,k)²/σ_ω²
                               + ‖u_k − u_ff,k‖²/σ_u² + ‖u_k − u_{k−1}‖²/σ_Δu² + ‖s_k‖²/σ_s²
    subject to  |u_k| ≤ U_max (both voltages: the supply; hard),
                |F_wheel| ≤ f μ N (1 + s_k), |ν̇| ≤ a_max (1 + s_k), s_k ≥ 0 (soft),

with the position, heading and speeds of the prediction, the terminal position weighted
``terminal_weight`` times, u_ff the steady voltages of (ν_ref, ω_ref) on the model, and the
heading terms only where the reference moves. F_wheel = (m ν̇ ± J ω̇ / W)/2 is the ground
force each wheel needs on the rolling model, bounded to a fraction f of the friction μ N it
can carry (N its static load), so the plan does not ask for what would make a wheel slip;
ν̇ is bounded so the caster stays on the floor (it lifts above g·com_offset/r_W). Both are
averages over each MPC step (linear in the voltages) and soft, with an exact penalty, so the
problem is always feasible (a push can leave the robot beyond a bound).

**Solver**: ``"sqp"`` (default) — Gauss–Newton SQP on the least-squares cost: casadi's
algorithmic derivatives give the residuals and their Jacobian, each QP is solved by DAQP
(casadi ``conic``; dense, dual active set), each step shortened until the cost decreases
(backtracking line search), at most ``sqp_iterations`` per MPC step from the previous
solution shifted by one step (warm start); the constraints are linear in the voltages (the
motor model is linear), so every QP keeps them exactly. ``"ipopt"`` — the same
NLP to convergence by IPOPT (warm-started), slower: a reference for the SQP.

The MPC runs every ``control rate / solve_rate_hz`` control periods and holds its first
voltage in between. Every solve's wall-clock time is kept (:attr:`MpcController.solve_times_s`).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from scipy.linalg import expm

from ddwmr_twin.controllers.options import OptionReader
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import RobotParams
from ddwmr_twin.model.reading import Reading
from ddwmr_twin.model.references import Reference

__all__ = ["MpcSettings", "MpcController", "SOLVERS"]

SOLVERS = ("sqp", "ipopt")
_AT_REST_M_S = 1e-3
"""Reference speed below which the reference heading is not tracked [m/s]."""
_GRAVITY_M_S2 = 9.81
_SLACK_TOLERANCE = 1e-2
"""σ_s of the slack of the force and acceleration bounds [fraction of the bound]."""
_SLACK_PENALTY = 1e5
"""Linear (exact) penalty on the slack [per fraction of the bound]: larger than the
multiplier of the bounds in the runs we know, so the slack stays zero unless a bound cannot
be met (a push, a start from a state already beyond it)."""
_STEP_TOLERANCE_V = 1e-3
"""The SQP stops early once no voltage of the plan changes by more than this [V]."""
_LINE_SEARCH_HALVINGS = 4
"""Most halvings of an SQP step before the iteration stops (no descent)."""
_NREF = 7
"""Reference values per step: x, y, cos θ, sin θ, heading weight, ν, ω."""


@dataclass(frozen=True, kw_only=True)
class MpcSettings:
    """Options of the MPC (``[controller.options]``); tolerances σ weight the cost terms
    (a term's cost is (error / σ)²).

    Attributes:
        solve_rate_hz: MPC rate [Hz]; the control rate must be a whole multiple of it.
        horizon_steps: prediction horizon N [MPC steps].
        solver: ``"sqp"`` (Gauss–Newton SQP with DAQP) or ``"ipopt"``.
        sqp_iterations: most SQP iterations per MPC step (``"sqp"``).
        position_tolerance_m: σ_p [m].
        heading_tolerance_rad: σ_θ [rad] (on the chord of the heading error).
        speed_tolerance_m_s: σ_ν [m/s]. yaw_rate_tolerance_rad_s: σ_ω [rad/s].
        voltage_tolerance_v: σ_u on the deviation from the feed-forward voltages [V].
        voltage_step_tolerance_v: σ_Δu on the voltage change per MPC step [V].
        terminal_weight: factor on the position and heading terms of the last step [-].
        accel_max_m_s2: bound on the chassis' forward acceleration ν̇ [m/s²] (5 keeps the
            caster on the floor, which lifts above g·com_offset/r_W ≈ 7.3 m/s²).
        traction_fraction: bound on each wheel's ground force, as a fraction of the friction
            it can carry, μ·N (μ the design model's wheel friction, N the static load of one
            wheel) [-]; the force is the one the rolling model needs, (m ν̇ ± J ω̇ / W)/2.
            The bound holds for the average over an MPC step; within a step the force peaks
            about 1.5 times higher (the current's transient), and the twin's wheels slip
            from about 0.85 μ N in a spin on the spot: 0.5 keeps them rolling.
        voltage_max_v: bound on |u| [V] (default: the design model's supply voltage).
        disturbance_time_constant_s: time constant of the input-disturbance estimate (a
            voltage offset per side, from the one-step prediction error of the motor state)
            [s]; 0 switches the estimate off.
    """

    solve_rate_hz: float = 50.0
    horizon_steps: int = 25
    solver: str = "sqp"
    sqp_iterations: int = 2
    position_tolerance_m: float = 0.005
    heading_tolerance_rad: float = 0.1
    speed_tolerance_m_s: float = 0.1
    yaw_rate_tolerance_rad_s: float = 1.0
    voltage_tolerance_v: float = 20.0
    voltage_step_tolerance_v: float = 10.0
    terminal_weight: float = 4.0
    accel_max_m_s2: float = 5.0
    traction_fraction: float = 0.5
    voltage_max_v: float | None = None
    disturbance_time_constant_s: float = 0.2

    @classmethod
    def from_options(cls, options: dict[str, Any] | None) -> MpcSettings:
        """Validated settings from ``[controller.options]`` (ParameterError on bad input)."""
        r = OptionReader(options, "mpc")
        d = cls()
        pos = {"low": 0.0, "low_open": True}
        s = cls(solve_rate_hz=r.number("solve_rate_hz", d.solve_rate_hz, high=1e4, **pos),
                horizon_steps=r.integer("horizon_steps", d.horizon_steps, low=2, high=200),
                solver=r.choice("solver", d.solver, SOLVERS),
                sqp_iterations=r.integer("sqp_iterations", d.sqp_iterations, low=1, high=50),
                position_tolerance_m=r.number("position_tolerance_m", d.position_tolerance_m,
                                              high=10.0, **pos),
                heading_tolerance_rad=r.number("heading_tolerance_rad",
                                               d.heading_tolerance_rad, high=1e6, **pos),
                speed_tolerance_m_s=r.number("speed_tolerance_m_s", d.speed_tolerance_m_s,
                                             high=1e6, **pos),
                yaw_rate_tolerance_rad_s=r.number("yaw_rate_tolerance_rad_s",
                                                  d.yaw_rate_tolerance_rad_s, high=1e6, **pos),
                voltage_tolerance_v=r.number("voltage_tolerance_v", d.voltage_tolerance_v,
                                             high=1e6, **pos),
                voltage_step_tolerance_v=r.number("voltage_step_tolerance_v",
                                                  d.voltage_step_tolerance_v, high=1e6, **pos),
                terminal_weight=r.number("terminal_weight", d.terminal_weight, low=0.0,
                                         high=1e6),
                accel_max_m_s2=r.number("accel_max_m_s2", d.accel_max_m_s2, high=1e3, **pos),
                traction_fraction=r.number("traction_fraction", d.traction_fraction,
                                           high=1e3, **pos),
                voltage_max_v=r.optional_number("voltage_max_v", high=1e4, **pos),
                disturbance_time_constant_s=r.number("disturbance_time_constant_s",
                                                     d.disturbance_time_constant_s, low=0.0,
                                                     high=1e3))
        r.finish()
        return s


def _discretise(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Zero-order-hold discretisation over ``h`` [s]: z⁺ = Ad z + Bd u, and the integral
    ∫₀ʰ z dt = Φ z + Γ u (one matrix exponential of the augmented system)."""
    nz, nu = b.shape
    n = nz + nu
    big = np.zeros((2 * n, 2 * n))
    big[:nz, :nz] = a
    big[:nz, nz:n] = b
    big[n:, :n] = np.eye(n)
    e = expm(big * h)
    return e[:nz, :nz], e[:nz, nz:n], e[n:n + nz, :nz], e[n:n + nz, nz:n]


def _steady_voltage_map(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """M (2×2) with u_ss = M [ν, ω]: the constant voltages that hold the model at (ν, ω)."""
    nz, nu = b.shape
    k = np.block([[a, b], [c, np.zeros((c.shape[0], nu))]])
    rhs = np.vstack([np.zeros((nz, c.shape[0])), np.eye(c.shape[0])])
    return np.linalg.solve(k, rhs)[nz:]


class MpcController:
    """Nonlinear MPC of the voltages (see the module docstring).

    Args:
        params: the design model.
        reference: the X, Y reference.
        rate_hz: control rate [Hz] (a whole multiple of ``solve_rate_hz``).
        options: ``[controller.options]`` (:class:`MpcSettings`).

    Attributes:
        nu_ref, omega_ref: the planned ν [m/s] and ω [rad/s] at the end of the current MPC
            step (the MPC has no inner loop; these are what it expects the robot to do).
        solve_times_s: wall-clock time of every MPC solve [s].
        solve_cpu_s: CPU time of this process during every MPC solve [s] (what the solve
            costs when other processes share the cores).
        failures: number of solves whose QP or NLP did not succeed (the previous plan,
            shifted, was kept).
    """

    def __init__(self, *, params: RobotParams, reference: Reference, rate_hz: float,
                 options: dict[str, Any]) -> None:
        self.settings = s = MpcSettings.from_options(options)
        ratio = rate_hz / s.solve_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ParameterError(
                f"controller.options.solve_rate_hz = {s.solve_rate_hz:g} Hz must divide the "
                f"control rate {rate_hz:g} Hz a whole number of times (e.g. "
                f"{rate_hz / max(1, math.ceil(ratio)):g} Hz)")
        self.reference = reference
        self._every = round(ratio)
        self.step_s = h = self._every / rate_hz
        self._n = n = s.horizon_steps
        self._horizon_times = h * np.arange(1, n + 1)
        self._umax = float(params.supply_voltage_v if s.voltage_max_v is None
                           else min(s.voltage_max_v, params.supply_voltage_v))
        a, b, c = state_matrices(params)
        self._ratio = (params.right.gear_ratio, params.left.gear_ratio)
        ad, bd, phi, gam = _discretise(a, b, h)
        self._ad, self._bd, self._c = ad, bd, c
        self._bd_pinv = np.linalg.pinv(bd)
        self._uff = _steady_voltage_map(a, b, c)
        w = params.half_track_m
        m, j = params.total_mass_kg, params.total_yaw_inertia_kgm2
        load = 0.5 * m * _GRAVITY_M_S2 * (1.0 - params.com_offset_m / params.caster_distance_m)
        force = s.traction_fraction * params.contact.wheel_friction * load      # [N]
        if not force > 0.0:
            raise ParameterError("the mpc's traction bound needs a load on the wheels and "
                                 f"friction: got {force:g} N (com_offset_m must be below "
                                 "caster_distance_m, wheel_friction > 0)")
        # rows of the bounded quantities, each scaled by its bound: F_R, F_L (per unit of
        # Δ(ν, ω) they are m/2 ± J/(2W) per h) and ν; |Δ row| ≤ h · bound ⇔ |Δ scaled| ≤ 1
        lim_rows = np.diag([1.0 / (force * h), 1.0 / (force * h),
                            1.0 / (s.accel_max_m_s2 * h)]) \
            @ np.array([[0.5 * m, 0.5 * j / w], [0.5 * m, -0.5 * j / w], [1.0, 0.0]]) @ c
        self.wheel_force_limit_n = force
        self._alpha = (1.0 - math.exp(-h / s.disturbance_time_constant_s)
                       if s.disturbance_time_constant_s > 0 else 0.0)
        self._build(ad, bd, phi, gam, c, lim_rows)
        self.solve_times_s: list[float] = []
        self.solve_cpu_s: list[float] = []
        self.failures = 0
        self.reset()

    @staticmethod
    def check_options(options: dict[str, Any]) -> None:
        """Raise ParameterError if ``options`` are not valid MPC options."""
        MpcSettings.from_options(options)

    # ------------------------------------------------------------------ problem set-up
    def _build(self, ad: np.ndarray, bd: np.ndarray, phi: np.ndarray, gam: np.ndarray,
               c: np.ndarray, lim_rows: np.ndarray) -> None:
        s, n = self.settings, self._n
        self._slack_h = 1.0 / _SLACK_TOLERANCE ** 2
        x0 = ca.SX.sym("x0", 7)                  # x, y, θ, z (4)
        uu = ca.SX.sym("u", 2 * n)
        pr = ca.SX.sym("p", _NREF * n + 4)       # reference per step, u_prev (2), d (2)
        d = pr[_NREF * n + 2:]
        u_prev = pr[_NREF * n:_NREF * n + 2]
        px, py, th = x0[0], x0[1], x0[2]
        z = x0[3:]
        res = []
        for k in range(n):
            u = uu[2 * k:2 * k + 2]
            ue = u + d
            zi = ca.mtimes(phi, z) + ca.mtimes(gam, ue)
            dist = ca.dot(c[0], zi)
            dth = ca.dot(c[1], zi)
            mid = th + 0.5 * dth
            chord = dist * (1.0 - dth * dth / 24.0)
            px = px + chord * ca.cos(mid)
            py = py + chord * ca.sin(mid)
            th = th + dth
            z = ca.mtimes(ad, z) + ca.mtimes(bd, ue)
            ref = pr[_NREF * k:_NREF * (k + 1)]
            wt = math.sqrt(s.terminal_weight) if k == n - 1 else 1.0
            nu, om = ca.dot(c[0], z), ca.dot(c[1], z)
            uff = ca.mtimes(self._uff, ca.vertcat(ref[5], ref[6]))
            res += [wt * (px - ref[0]) / s.position_tolerance_m,
                    wt * (py - ref[1]) / s.position_tolerance_m,
                    wt * ref[4] * (ca.cos(th) - ref[2]) / s.heading_tolerance_rad,
                    wt * ref[4] * (ca.sin(th) - ref[3]) / s.heading_tolerance_rad,
                    (nu - ref[5]) / s.speed_tolerance_m_s,
                    (om - ref[6]) / s.yaw_rate_tolerance_rad_s,
                    (u - uff) / s.voltage_tolerance_v,
                    (u - (u_prev if k == 0 else uu[2 * k - 2:2 * k])) / s.voltage_step_tolerance_v]
        r = ca.vertcat(*res)
        residuals = ca.Function("mpc_residuals", [x0, uu, pr], [ca.jacobian(r, uu), r])
        self._cost_of = ca.Function("mpc_cost", [x0, uu, pr], [0.5 * ca.dot(r, r)])
        # The Gauss-Newton QP of one SQP iteration, in the variables [ΔU (2n), slack (n)]:
        # H = blkdiag(JᵀJ, 1/σ_s²), g = [Jᵀr, ρ]; JᵀJ as a sparse matrix product of the
        # numeric Jacobian (far cheaper than a symbolic JᵀJ), all inside casadi so that only
        # vectors cross into Python (converting a NumPy matrix costs more than the QP).
        mx0, mu, mp = ca.MX.sym("x0", 7), ca.MX.sym("u", 2 * n), ca.MX.sym("p", pr.shape[0])
        jm, rm = residuals(mx0, mu, mp)
        hess = ca.diagcat(ca.densify(ca.mtimes(jm.T, jm)) + 1e-9 * ca.DM.eye(2 * n),
                          self._slack_h * ca.DM.eye(n))
        self._f = ca.Function("mpc_gn_qp", [mx0, mu, mp],
                              [hess, ca.vertcat(ca.mtimes(jm.T, rm),
                                                _SLACK_PENALTY * ca.DM.ones(n))])
        # The bounded quantities along the horizon (scaled momenta of the wheel forces and
        # ν) are linear in (z0, U + D): Q = Ψ z0 + Θ (U + D), 3 per step; their changes
        # ΔQ_k = Q_k − Q_{k−1} (Q_{−1} measured) are bounded by 1 + s_k, one slack s_k ≥ 0
        # per step.
        psi = np.zeros((3 * n, 4))
        theta = np.zeros((3 * n, 2 * n))
        for k in range(n):
            psi[3 * k:3 * k + 3] = lim_rows @ np.linalg.matrix_power(ad, k + 1)
            for j in range(k + 1):
                theta[3 * k:3 * k + 3, 2 * j:2 * j + 2] = \
                    lim_rows @ np.linalg.matrix_power(ad, k - j) @ bd
        diff = np.eye(3 * n) - np.eye(3 * n, k=-3)
        self._psi, self._theta, self._diff, self._lim_rows = psi, theta, diff, lim_rows
        self._g_u = diff @ theta                            # ΔQ per U
        self._bound = np.ones(3 * n)
        slack = np.kron(np.eye(n), np.ones((3, 1)))
        self._a = ca.DM(np.vstack([np.hstack([self._g_u, slack]),      # ΔQ + s ≥ −a h
                                   np.hstack([self._g_u, -slack])]))   # ΔQ − s ≤  a h
        nv = 3 * n                                          # variables: ΔU (2n), slack (n)
        if s.solver == "sqp":
            self._qp = ca.conic("mpc_qp", "daqp", {"h": ca.Sparsity.dense(nv, nv),
                                                   "a": ca.Sparsity.dense(6 * n, nv)},
                                {"error_on_fail": False})
        else:
            self._build_ipopt(uu, x0, pr, r)

    def _build_ipopt(self, uu: Any, x0: Any, pr: Any, r: Any) -> None:
        n = self._n
        sl = ca.SX.sym("s", n)
        dq0 = ca.SX.sym("dq0", 3 * n)                       # the U-independent part of ΔQ
        dq = ca.mtimes(ca.DM(self._g_u), uu) + dq0
        sl3 = ca.repmat(sl.T, 3, 1).reshape((3 * n, 1))
        f = 0.5 * ca.dot(r, r) + 0.5 * self._slack_h * ca.dot(sl, sl) \
            + _SLACK_PENALTY * ca.sum1(sl)
        nlp = {"x": ca.vertcat(uu, sl), "p": ca.vertcat(x0, pr, dq0), "f": f,
               "g": ca.vertcat(dq + sl3, dq - sl3)}
        self._nlp = ca.nlpsol("mpc_nlp", "ipopt", nlp, {
            "print_time": False, "error_on_fail": False,
            "ipopt": {"print_level": 0, "sb": "yes", "warm_start_init_point": "yes",
                      "tol": 1e-8, "max_iter": 200}})
        self._lam_x = np.zeros(3 * n)
        self._lam_g = np.zeros(6 * n)

    # ------------------------------------------------------------------ running
    def reset(self) -> None:
        """Robot at rest: zero plan, zero disturbance estimate, first solve at the next
        update."""
        n = self._n
        self._plan = np.zeros(2 * n)
        self._u = np.zeros(2)
        self._d = np.zeros(2)
        self._z_pred: np.ndarray | None = None
        self._tick = 0
        self.nu_ref = 0.0
        self.omega_ref = 0.0

    def _refs(self, t: float) -> np.ndarray:
        """Reference values of the N steps after ``t``: x, y, cos θ, sin θ, heading weight,
        ν, ω per step (heading weight 0 and the heading unused where the reference rests)."""
        times = t + self._horizon_times
        evaluate = getattr(self.reference, "evaluate", None)
        if evaluate is not None:
            x, y, dx, dy, ddx, ddy = (np.asarray(v, dtype=float) for v in evaluate(times))
        else:
            x, y, dx, dy, ddx, ddy = np.array([self.reference.sample(float(tk))
                                               for tk in times], dtype=float).T
        v = np.hypot(dx, dy)
        moving = v > _AT_REST_M_S
        vs = np.where(moving, v, 1.0)
        out = np.empty((self._n, _NREF))
        out[:, 0], out[:, 1] = x, y
        out[:, 2] = np.where(moving, dx / vs, 1.0)
        out[:, 3] = np.where(moving, dy / vs, 0.0)
        out[:, 4] = moving
        out[:, 5] = np.where(moving, v, 0.0)
        out[:, 6] = np.where(moving, (dx * ddy - dy * ddx) / (vs * vs), 0.0)
        return out.ravel()

    def update(self, t_s: float, reading: Reading) -> tuple[float, float]:
        """Voltages (u_right_v, u_left_v) [V]; a new MPC solve every ``solve_rate_hz``."""
        tick = self._tick
        self._tick = tick + 1
        if tick % self._every:
            return float(self._u[0]), float(self._u[1])
        z = np.array([reading.current_right_a,
                      reading.wheel_speed_right_rad_s * self._ratio[0],
                      reading.current_left_a,
                      reading.wheel_speed_left_rad_s * self._ratio[1]])
        if self._z_pred is not None and self._alpha > 0.0:
            self._d = self._d + self._alpha * (self._bd_pinv @ (z - self._z_pred))
            self._d = np.clip(self._d, -self._umax, self._umax)
        c0, p0 = time.perf_counter(), time.process_time()
        x0 = np.concatenate([[reading.x_m, reading.y_m, reading.theta_rad], z])
        p = np.concatenate([self._refs(t_s), self._u, self._d])
        plan = np.concatenate([self._plan[2:], self._plan[-2:]])      # warm start: shift
        plan = np.clip(plan, -self._umax, self._umax)
        dq0 = self._dq0(z)
        if self.settings.solver == "sqp":
            plan = self._sqp(x0, plan, p, dq0)
        else:
            plan = self._ipopt(x0, plan, p, dq0)
        self.solve_times_s.append(time.perf_counter() - c0)
        self.solve_cpu_s.append(time.process_time() - p0)
        self._plan = plan
        self._u = plan[:2].copy()
        self._z_pred = self._ad @ z + self._bd @ (self._u + self._d)
        self.nu_ref, self.omega_ref = (float(v) for v in self._c @ self._z_pred)
        return float(self._u[0]), float(self._u[1])

    def _dq0(self, z: np.ndarray) -> np.ndarray:
        """The part of the bounded speed changes ΔQ that does not depend on the plan: from
        the measured motor state and the disturbance estimate."""
        n = self._n
        q = self._psi @ z + self._theta @ np.tile(self._d, n)
        q_prev = np.concatenate([self._lim_rows @ z, np.zeros(3 * n - 3)])
        return self._diff @ q - q_prev

    def cost(self, x0: np.ndarray, plan: np.ndarray, p: np.ndarray, dq0: np.ndarray) -> float:
        """The NLP's cost of ``plan`` (with the least slack it needs)."""
        n = self._n
        excess = np.abs(self._g_u @ plan + dq0) - self._bound
        slack = np.maximum(0.0, excess.reshape(n, 3).max(axis=1))
        return float(self._cost_of(x0, plan, p)) + 0.5 * self._slack_h * float(slack @ slack) \
            + _SLACK_PENALTY * float(slack.sum())

    def _sqp(self, x0: np.ndarray, plan: np.ndarray, p: np.ndarray,
             dq0: np.ndarray) -> np.ndarray:
        """Gauss–Newton SQP: a QP per iteration, its step shortened (halved up to
        :data:`_LINE_SEARCH_HALVINGS` times) until the NLP's cost decreases."""
        n, lim, bound = self._n, self._umax, self._bound
        zeros, infs = np.zeros(n), np.full(3 * n, np.inf)
        cost = self.cost(x0, plan, p, dq0)
        for _ in range(self.settings.sqp_iterations):
            hess, grad = self._f(x0, plan, p)
            dq = self._g_u @ plan + dq0
            sol = self._qp(h=hess, g=grad, a=self._a,
                           lbx=np.concatenate([-lim - plan, zeros]),
                           ubx=np.concatenate([lim - plan, infs[:n]]),
                           lba=np.concatenate([-bound - dq, -infs]),
                           uba=np.concatenate([infs, bound - dq]))
            step = np.asarray(sol["x"]).ravel()[:2 * n]
            if not self._qp.stats().get("success", False) or not np.all(np.isfinite(step)):
                self.failures += 1
                break
            for _ in range(_LINE_SEARCH_HALVINGS + 1):
                trial = np.clip(plan + step, -lim, lim)
                trial_cost = self.cost(x0, trial, p, dq0)
                if trial_cost < cost:
                    break
                step = 0.5 * step
            else:
                break                                # no descent along the step: converged
            plan, cost = trial, trial_cost
            if np.max(np.abs(step)) < _STEP_TOLERANCE_V:
                break
        return plan

    def _ipopt(self, x0: np.ndarray, plan: np.ndarray, p: np.ndarray,
               dq0: np.ndarray) -> np.ndarray:
        n, lim, bound = self._n, self._umax, self._bound
        sol = self._nlp(x0=np.concatenate([plan, np.zeros(n)]), p=np.concatenate([x0, p, dq0]),
                        lbx=np.concatenate([np.full(2 * n, -lim), np.zeros(n)]),
                        ubx=np.concatenate([np.full(2 * n, lim), np.full(n, np.inf)]),
                        lbg=np.concatenate([-bound, np.full(3 * n, -np.inf)]),
                        ubg=np.concatenate([np.full(3 * n, np.inf), bound]),
                        lam_x0=self._lam_x, lam_g0=self._lam_g)
        if not self._nlp.stats().get("success", False):
            self.failures += 1
            return plan
        self._lam_x = np.asarray(sol["lam_x"]).ravel()
        self._lam_g = np.asarray(sol["lam_g"]).ravel()
        return np.clip(np.asarray(sol["x"]).ravel()[:2 * n], -lim, lim)
