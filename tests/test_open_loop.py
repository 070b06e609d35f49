"""Open-loop runs: the MuJoCo twin against the analytic model, its two actuator backends against
each other, its timestep convergence, and the paper's Fig. 12 step response.

Profile: u = (6 V, 6 V) for 2 s, then (6 V, 3 V) until 6 s, then (0, 0) until 10 s, held over
2 ms control periods. All runs are shared through module-scoped fixtures (about 5 s in all).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass

import control
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ddwmr_twin.model.linear_model import motor_chassis_ss
from ddwmr_twin.model.names import DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Plant, Pose
from ddwmr_twin.plants.mujoco.plant import MujocoPlant

CONTROL_PERIOD_S = 0.002
N_PERIODS = 5000                                   # 10 s
SWITCHES_S = (2.0, 6.0)


def profile_voltage(k: int) -> tuple[float, float]:
    """Terminal voltages (right, left) [V] held over control period ``k``."""
    t = k * CONTROL_PERIOD_S + 1e-12
    if t < SWITCHES_S[0]:
        return 6.0, 6.0
    if t < SWITCHES_S[1]:
        return 6.0, 3.0
    return 0.0, 0.0


@dataclass(frozen=True)
class Trace:
    """Samples at the end of each control period (plus t = 0). SI units."""

    t: np.ndarray
    nu: np.ndarray
    omega: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    wheel_r: np.ndarray
    wheel_l: np.ndarray
    i_r: np.ndarray
    i_l: np.ndarray


def run(plant: Plant, voltage: Callable[[int], tuple[float, float]] = profile_voltage,
        n: int = N_PERIODS, period_s: float = CONTROL_PERIOD_S) -> Trace:
    """Drive ``plant`` open loop and sample it once per control period."""
    plant.reset(Pose(0.0, 0.0, 0.0))
    rows = np.zeros((n + 1, 10))
    for k in range(n + 1):
        if k:
            plant.set_voltage(*voltage(k - 1))
            plant.advance(period_s)
        r = plant.read()                 # read() first: see test_body_velocity_without_read
        nu, om = plant.body_velocity()
        rows[k] = (k * period_s, nu, om, r.x_m, r.y_m, r.theta_rad, r.wheel_speed_right_rad_s,
                   r.wheel_speed_left_rad_s, r.current_right_a, r.current_left_a)
    return Trace(*rows.T)


def offset_com_oracle(p: RobotParams) -> Trace:
    """The analytic robot plus the chassis CoM offset d = ``com_offset_m`` (nonlinear).

    Newton–Euler about the axle midpoint with the chassis CoM at (d, 0) in the body frame and
    no lateral slip: m ν̇ − m_B d ω² = F_R + F_L, J ω̇ + m_B d ν ω = W (F_R − F_L) (J about the
    axle midpoint, so J_Z already holds m_B d²); wheels J_W ω̇_w = τ − r F, r ω_w = ν ± W ω;
    armature and gearbox as in eq. (4). Integrated piecewise between voltage switches.
    """
    sides = (p.right, p.left)
    m, j, w = p.total_mass_kg, p.total_yaw_inertia_kgm2, p.half_track_m
    md = p.chassis_mass_kg * p.com_offset_m
    jr = [s.wheel_inertia_kgm2 / s.wheel_radius_m**2 for s in sides]
    mass = np.array([[m + jr[0] + jr[1], w * (jr[0] - jr[1])],
                     [w * (jr[0] - jr[1]), j + w * w * (jr[0] + jr[1])]])

    def rhs(_t: float, z: np.ndarray, u: tuple[float, float]) -> list[float]:
        i_r, i_l, nu, om, _x, _y, th = z
        di, force = [], []
        for s, i, v, sign in zip(sides, (i_r, i_l), u, (1.0, -1.0), strict=True):
            w_m = s.gear_ratio * (nu + sign * w * om) / s.wheel_radius_m
            di.append((v - s.resistance_ohm * i - s.ke_vs * w_m) / s.inductance_h)
            tau = s.gear_efficiency * s.gear_ratio * (s.torque_constant_nm_per_a * i
                                                      - s.viscous_friction_nms * w_m)
            force.append(tau / s.wheel_radius_m)
        b = np.array([force[0] + force[1] + md * om * om, w * (force[0] - force[1]) - md * nu * om])
        nud, omd = np.linalg.solve(mass, b)
        return [di[0], di[1], nud, omd, nu * math.cos(th), nu * math.sin(th), om]

    t_all = np.arange(N_PERIODS + 1) * CONTROL_PERIOD_S
    z0 = np.zeros(7)
    out = np.zeros((N_PERIODS + 1, 7))
    edges = (0.0, *SWITCHES_S, N_PERIODS * CONTROL_PERIOD_S)
    for a, b in itertools.pairwise(edges):
        sel = (t_all >= a - 1e-12) & (t_all <= b + 1e-12)
        u = profile_voltage(round(a / CONTROL_PERIOD_S))
        sol = solve_ivp(rhs, (a, b), z0, t_eval=t_all[sel], args=(u,), method="LSODA",
                        rtol=1e-10, atol=1e-12)
        out[sel] = sol.y.T
        z0 = sol.y[:, -1]
    i_r, i_l, nu, om, x, y, th = out.T
    wheel = [(nu + sg * w * om) / s.wheel_radius_m for s, sg in zip(sides, (1, -1), strict=True)]
    return Trace(t_all, nu, om, x, y, th, wheel[0], wheel[1], i_r, i_l)


@pytest.fixture(scope="module")
def analytic() -> Trace:
    return run(AnalyticPlant(PAPER_PARAMS))


@pytest.fixture(scope="module")
def mujoco_python() -> Trace:
    return run(MujocoPlant(PAPER_PARAMS))                  # the default: RK4 at 2 ms, ours


# MuJoCo's dcmotor is first order in the step under every integrator (measured on this
# profile, largest error in % of peak against ours at 0.025 ms: 5.7 at 2 ms, 2.9 at 1 ms, 1.5
# at 0.5 ms, 0.73 at 0.25 ms, RK4): the mapping is checked where its own splitting is small.
NATIVE_TIMESTEP_S = 2.5e-4


@pytest.fixture(scope="module")
def mujoco_native() -> Trace:
    return run(MujocoPlant(PAPER_PARAMS, actuator="native", timestep_s=NATIVE_TIMESTEP_S))


@pytest.fixture(scope="module")
def mujoco_fine() -> Trace:
    default = MujocoPlant(PAPER_PARAMS)
    return run(MujocoPlant(PAPER_PARAMS, timestep_s=default.timestep_s / 10))


@pytest.fixture(scope="module")
def oracle() -> Trace:
    return offset_com_oracle(PAPER_PARAMS)


def _peak(a: np.ndarray) -> float:
    return float(np.max(np.abs(a)))


def _rms_rel(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - ref) ** 2)) / _peak(ref))


def _max_rel(a: np.ndarray, ref: np.ndarray) -> float:
    return float(np.max(np.abs(a - ref)) / _peak(ref))


# The twin's accuracy claim against eq. (4). What separates them physically: the chassis CoM
# offset (its centripetal coupling m_B·d·ν·ω slows the turn by ≈0.5 % of ω), the soft contact
# (penetration ≈0.03 mm, 0.05 % of the rolling radius; compliance time constant 5 ms) and the
# discretisation at the default step (≤0.37 %, test_timestep_convergence). Each is below 1 %
# (measured at RK4, 2 ms: ν 0.105 %, ω 0.297 % RMS; at implicitfast, 0.25 ms: 0.11 %, 0.30 %).
# Each tolerance is under 3 times its figure.
SPEED_RMS_TOL = {"nu": 0.003, "omega": 0.008}


def test_speeds_match_analytic(mujoco_python: Trace, analytic: Trace) -> None:
    assert _rms_rel(mujoco_python.nu, analytic.nu) < SPEED_RMS_TOL["nu"]
    assert _rms_rel(mujoco_python.omega, analytic.omega) < SPEED_RMS_TOL["omega"]
    # and the profile really drives the robot: its peaks are eq. (4)'s, from python-control's
    # response of the ZOH-sampled model to the same held voltages (0.37 m/s, 0.50 rad/s)
    sysd = control.c2d(motor_chassis_ss(PAPER_PARAMS), CONTROL_PERIOD_S, method="zoh")
    u = np.array([profile_voltage(k) for k in range(N_PERIODS + 1)]).T
    resp = control.forced_response(sysd, T=analytic.t, U=u)
    nu_ref, omega_ref = np.asarray(resp.outputs)
    # sample k of the trace is taken after period k-1: the model's output k. The same exact
    # ZOH discretisation: rounding only (measured 2e-16, 3.6e-15); 1e-12 leaves room for
    # another platform's expm / BLAS summation order.
    assert _peak(analytic.nu) == pytest.approx(_peak(nu_ref), rel=1e-12)
    assert _peak(analytic.omega) == pytest.approx(_peak(omega_ref), rel=1e-12)
    assert _peak(analytic.nu) > 0.3 and _peak(analytic.omega) > 0.4


def test_pose_matches_analytic(mujoco_python: Trace, analytic: Trace) -> None:
    # Under 1 % of the 1.36 m driven and of the 1.57 rad turned (measured at RK4, 2 ms: x 4.1 mm,
    # y 2.4 mm, θ 8.9 mrad). The heading gap (≈ -0.0089 rad) is the CoM-offset coupling, and
    # the position gap follows from it: see the next test.
    assert abs(mujoco_python.x[-1] - analytic.x[-1]) < 0.01
    assert abs(mujoco_python.y[-1] - analytic.y[-1]) < 0.007
    assert abs(mujoco_python.theta[-1] - analytic.theta[-1]) < 0.01


def test_heading_gap_is_com_offset_coupling(mujoco_python: Trace, analytic: Trace,
                                            oracle: Trace) -> None:
    """With the CoM offset added to the analytic model, the heading gap nearly vanishes."""
    gap = mujoco_python.theta[-1] - analytic.theta[-1]
    explained = oracle.theta[-1] - analytic.theta[-1]
    assert explained < 0 and gap < 0                       # the coupling slows the left turn
    # Left once the CoM offset is modelled: the rolling radius shortened by the contact
    # penetration (≈0.03 mm/67.5 mm of the 1.57 rad turned ≈ 0.7 mrad) and the caster lifting
    # for ≈50 ms at launch (measured at RK4, 2 ms: 0.48 mrad): 1.4 mrad.
    assert abs(mujoco_python.theta[-1] - oracle.theta[-1]) < 1.4e-3
    # ... and 0.03 mm/67.5 mm of the 1.36 m path ≈ 0.6 mm in position (measured: x 0.51 mm,
    # y 0.85 mm): 1.5 mm and 2 mm.
    assert abs(mujoco_python.x[-1] - oracle.x[-1]) < 1.5e-3
    assert abs(mujoco_python.y[-1] - oracle.y[-1]) < 2e-3


# Ours and MuJoCo's dcmotor integrate the same continuous model (the mapping of
# docs/model.md is exact); MuJoCo's splits the electrical and mechanical updates within a
# step, a first-order error of about dt·|λ| = 0.25 ms × 60 rad/s = 1.5 % (|λ| ≈ 60 rad/s: the
# poles of eq. (4)), ours being second order (≤0.37 %). Measured at NATIVE_TIMESTEP_S against
# ours at the default, largest |Δ| in % of the peak: currents 0.93 / 0.91, wheel speeds 0.97,
# ν 0.32, ω 0.51 (ν and ω average the two sides' errors); each tolerance under 3 times it.
BACKEND_TOL = {"i_r": 0.02, "i_l": 0.02, "wheel_r": 0.02, "wheel_l": 0.02, "nu": 0.009,
               "omega": 0.015}


@pytest.mark.parametrize("signal", sorted(BACKEND_TOL))
def test_native_backend_matches_python(mujoco_native: Trace, mujoco_python: Trace,
                                       signal: str) -> None:
    a, b = getattr(mujoco_native, signal), getattr(mujoco_python, signal)
    assert _max_rel(a, b) < BACKEND_TOL[signal]


# The default step (RK4, 2 ms; our motor second order in the step) against a tenth of it, on
# this profile of voltage steps. The largest errors are right after the launch from rest,
# where the wheels spin up against the tyre-floor contact (a spring-damper of time constant
# τ = solref[0] = 5 ms, the fastest mode one 2 ms step has to resolve). Measured, largest |Δ|
# in % of the peak: ν 0.082, ω 0.164, currents 0.236 / 0.218, wheel speeds 0.373; RMS: wheel
# speeds 0.0122 / 0.0113 %. Each tolerance is under 3 times its figure (the previous design's,
# at 0.25 ms: 1 % for all and 2.5 % for the wheel speeds' largest error, first order).
CONVERGENCE_MAX_TOL = {"nu": 0.0024, "omega": 0.0048, "i_r": 0.007, "i_l": 0.0065,
                       "wheel_r": 0.01, "wheel_l": 0.01}
WHEEL_SPEED_RMS_TOL = 3.4e-4


def test_timestep_convergence(mujoco_python: Trace, mujoco_fine: Trace) -> None:
    # A run at a tenth of the timestep stands in for the exact solution (RK4 and the motor's
    # second-order step: its own error is about a hundredth of the default's).
    for signal, tol in CONVERGENCE_MAX_TOL.items():
        a, ref = getattr(mujoco_python, signal), getattr(mujoco_fine, signal)
        assert _max_rel(a, ref) < tol, signal
    for signal in ("wheel_r", "wheel_l"):
        a, ref = getattr(mujoco_python, signal), getattr(mujoco_fine, signal)
        assert _rms_rel(a, ref) < WHEEL_SPEED_RMS_TOL, signal


# ---------------------------------------------------------------------------------------------
# Paper Fig. 12: open-loop step u_aR = 1 V, u_aL = 0
# ---------------------------------------------------------------------------------------------

STEP_PERIOD_S = 0.001
STEP_N = 4000                    # 4 s: the slowest pole decays as e^{-22 t}, e^{-88} at the end


def step_figures(plant: Plant) -> dict[str, float]:
    """Peak and final ν [m/s] and ω [rad/s] of the 1 V right-motor step."""
    tr = run(plant, voltage=lambda _k: (1.0, 0.0), n=STEP_N, period_s=STEP_PERIOD_S)
    return dict(peak_nu=float(tr.nu.max()), final_nu=float(tr.nu[-1]),
                peak_omega=float(tr.omega.max()), final_omega=float(tr.omega[-1]))


@pytest.fixture(scope="module")
def step_analytic() -> dict[str, float]:
    return step_figures(AnalyticPlant(PAPER_PARAMS))


@pytest.fixture(scope="module")
def step_mujoco() -> dict[str, float]:
    # the largest physics step not above the default that divides the 1 ms period
    return step_figures(MujocoPlant(PAPER_PARAMS,
                                    timestep_s=min(DEFAULT_TIMESTEP_S, STEP_PERIOD_S)))


def test_step_final_values_are_dc_gain(step_analytic: dict[str, float],
                                       step_mujoco: dict[str, float]) -> None:
    gain = control.dcgain(motor_chassis_ss(PAPER_PARAMS))
    # exact discretisation, the transient decayed to e^-88: rounding only (measured 7e-15,
    # 4e-15); 1e-12 leaves room for another platform's expm / linear solve
    assert step_analytic["final_nu"] == pytest.approx(gain[0, 0], rel=1e-12)
    assert step_analytic["final_omega"] == pytest.approx(gain[1, 0], rel=1e-12)
    # Steady turn about the left wheel (ν/ω = W): only the rolling radius (penetration,
    # 0.05 %) and the CoM coupling (m_B d ν ω ≈ 1.6 mN·m) separate the twin (measured:
    # ν 0.039 %, ω 0.083 %).
    assert step_mujoco["final_nu"] == pytest.approx(gain[0, 0], rel=1.1e-3)
    assert step_mujoco["final_omega"] == pytest.approx(gain[1, 0], rel=2.4e-3)


def test_step_peaks(step_analytic: dict[str, float], step_mujoco: dict[str, float]) -> None:
    print("\nFig. 12 step 1 V:", {"analytic": step_analytic, "mujoco": step_mujoco})
    # The twin's transient budget (as for the backends): the 5 ms contact compliance is a
    # series spring in the traction path that eq. (4) lacks and lowers the peaks slightly
    # (measured: ν 0.52 %, ω 0.74 %).
    for key, rel in (("peak_nu", 0.015), ("peak_omega", 0.02)):
        assert step_mujoco[key] == pytest.approx(step_analytic[key], rel=rel), key
    # The paper's nominal 0.0317 m/s and 0.159 rad/s come from a robot whose total m and J
    # it does not give; ours must at least fall inside its ±10 %-parameter spread of Fig. 12.
    assert 0.0271 <= step_analytic["peak_nu"] <= 0.0372
    assert 0.138 <= step_analytic["peak_omega"] <= 0.186


def test_body_velocity_without_read() -> None:
    plant = MujocoPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.set_voltage(6.0, 3.0)
    plant.advance(3.0)                                     # turns by well over 0.5 rad
    nu_stale, _ = plant.body_velocity()
    plant.read()
    nu, _ = plant.body_velocity()
    assert nu_stale == nu            # from the same sensor data: equal (was 1e-9 relative)
