"""The controller alone: sampled design (poles, rate bound, latency), zero steady-state error,
saturation with anti-windup, the drive limits, the design model it is given, bad settings."""

from __future__ import annotations

import dataclasses
import math

import control
import numpy as np
import pytest
import scipy.linalg
from steady_voltage import steady_voltage

from ddwmr_twin.controllers import cascaded
from ddwmr_twin.controllers.cascaded import (
    CascadedController,
    ControllerConfig,
    InnerLoop,
    OuterLoop,
)
from ddwmr_twin.controllers.config import min_rate_hz
from ddwmr_twin.controllers.design import place
from ddwmr_twin.controllers.limits import GRAVITY_M_S2, DriveLimits
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.references import circle
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Pose

# ------------------------------------------------------------------------- sampled design


@pytest.mark.parametrize("rate_hz", [1000.0, 500.0, 100.0, 40.0])
def test_outer_loop_discrete_poles_are_exp_sT_and_k_fl_has_eq15_structure(rate_hz):
    cfg = ControllerConfig(rate_hz=rate_hz, outer_poles=(-2.0, -3.0, -4.0, -6.0))
    outer = OuterLoop(cfg, circle())
    ts = cfg.period_s
    phi = np.array([[1.0, ts], [0.0, 1.0]])           # ZOH double integrator, by hand
    gam = np.array([[ts * ts / 2.0], [ts]])
    for block, poles in ((outer.k_fl[0, :2], (-2.0, -3.0)), (outer.k_fl[1, 2:], (-4.0, -6.0))):
        z = np.linalg.eigvals(phi - gam @ block.reshape(1, 2))
        np.testing.assert_allclose(np.sort(z.real), np.sort(np.exp(np.array(poles) * ts)),
                                   rtol=0, atol=1e-12)
    assert outer.k_fl[0, 2] == outer.k_fl[0, 3] == outer.k_fl[1, 0] == outer.k_fl[1, 1] == 0


@pytest.mark.parametrize("rate_hz", [1000.0, 500.0, 100.0, 40.0])
def test_inner_loop_discrete_poles_are_exp_sT(rate_hz):
    cfg = ControllerConfig(rate_hz=rate_hz)
    inner = InnerLoop(cfg, PAPER_PARAMS)
    ts = cfg.period_s
    # the augmented system rebuilt independently: ZOH of eq. (4) by the matrix exponential
    a, b, c = state_matrices(PAPER_PARAMS)
    big = np.zeros((6, 6))
    big[:4, :4], big[:4, 4:] = a * ts, b * ts
    e = scipy.linalg.expm(big)
    phi = np.block([[np.eye(2), -ts * c], [np.zeros((4, 2)), e[:4, :4]]])
    gam = np.vstack([np.zeros((2, 2)), e[:4, 4:]])
    z = np.linalg.eigvals(phi - gam @ np.hstack([inner.k1, inner.k2]))
    np.testing.assert_allclose(np.sort(z.real), np.sort(np.exp(np.array(cfg.inner_poles) * ts)),
                               rtol=0, atol=1e-9)
    np.testing.assert_allclose(z.imag, 0.0, atol=1e-9)


def test_sampled_gains_tend_to_the_continuous_design():
    """As T → 0 the sampled design approaches the paper's continuous one (eq. 21 placed in s):
    the gains differ by O(|s|T), 124 rad/s × 10 µs ≈ 0.1 %."""
    cfg = ControllerConfig(rate_hz=1e5)
    inner = InnerLoop(cfg, PAPER_PARAMS)
    a, b, c = state_matrices(PAPER_PARAMS)
    aa = np.block([[np.zeros((2, 2)), -c], [np.zeros((4, 2)), a]])
    ba = np.vstack([np.zeros((2, 2)), b])
    k = place(aa, ba, list(cfg.inner_poles))
    np.testing.assert_allclose(np.hstack([inner.k1, inner.k2]), k, rtol=5e-3,
                               atol=5e-3 * np.abs(k).max())


def test_lqr_is_the_discrete_riccati_solution():
    cfg = ControllerConfig(inner_design="lqr")
    inner = InnerLoop(cfg, PAPER_PARAMS)
    phi, gam = inner.augmented
    k, _, _ = control.dlqr(phi, gam, np.diag(cfg.lqr_q), cfg.lqr_r * np.eye(2))
    np.testing.assert_allclose(np.hstack([inner.k1, inner.k2]), k, rtol=1e-12)
    assert np.all(np.abs(inner.design.poles_z) < 1.0)


def test_lowest_rate_is_the_nyquist_bound_of_the_fastest_pole():
    poles = ControllerConfig().outer_poles + ControllerConfig().inner_poles
    low = min_rate_hz(poles)
    assert low == pytest.approx(124.0 / math.pi)
    ControllerConfig(rate_hz=math.ceil(low))                # just above: accepted
    with pytest.raises(ParameterError, match=r"rate_hz = 25 Hz .*-124.* 39\.47 Hz"):
        ControllerConfig(rate_hz=25.0)
    with pytest.raises(ParameterError, match="LQR closed-loop poles"):
        CascadedController(PAPER_PARAMS, circle(),
                           ControllerConfig(inner_design="lqr", rate_hz=20.0))


@pytest.mark.parametrize("nu_ref, omega_ref", [(0.3, 0.0), (0.0, 0.8), (0.2, -0.5)])
@pytest.mark.parametrize("rate_hz", [500.0, 50.0])
def test_zero_steady_state_error_to_steps_on_the_linear_model(nu_ref, omega_ref, rate_hz):
    """Integral action: constant ν_ref, ω_ref are tracked exactly by the sampled loop."""
    cfg = ControllerConfig(rate_hz=rate_hz)
    inner = InnerLoop(cfg, PAPER_PARAMS)
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    for _ in range(int(2.0 * cfg.rate_hz)):          # 2 s ≫ the slowest inner pole (20 ms)
        u = inner.update(nu_ref, omega_ref, plant.read())
        plant.set_voltage(*u)
        plant.advance(cfg.period_s)
    nu, omega = plant.body_velocity()
    assert nu == pytest.approx(nu_ref, abs=1e-9)
    assert omega == pytest.approx(omega_ref, abs=1e-9)


def _latency_step(latency: int, compensate: bool, rate_hz: float = 100.0) -> np.ndarray:
    """ν of the analytic plant after a 0.3 m/s step when each voltage is applied ``latency``
    periods late; the inner loop predicts over the latency if ``compensate``."""
    cfg = ControllerConfig(rate_hz=rate_hz)
    inner = InnerLoop(cfg, PAPER_PARAMS, latency_periods=latency if compensate else 0)
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    queue = [(0.0, 0.0)] * latency
    nu = []
    for _ in range(int(1.0 * rate_hz)):
        queue.append(inner.update(0.3, 0.0, plant.read()))
        plant.set_voltage(*queue.pop(0))
        plant.advance(cfg.period_s)
        nu.append(plant.body_velocity()[0])
    return np.array(nu)


def test_latency_predictor_keeps_the_designed_response():
    """With one period of latency at 100 Hz the predictor restores the response of the loop
    without latency exactly (from rest both first apply 0 V; the integrator is the
    controller's own, undelayed), where the plain gains ring far more."""
    free = _latency_step(0, False)
    comp = _latency_step(1, True)
    plain = _latency_step(1, False)
    np.testing.assert_allclose(comp, free, rtol=0, atol=1e-9)
    assert np.abs(plain - 0.3)[20:].max() > 10.0 * np.abs(comp - 0.3)[20:].max()


# ------------------------------------------------------------------ saturation, anti-windup


class _Windup(InnerLoop):
    """The inner loop without its anti-windup (the integrator always integrates)."""

    def update(self, nu_ref, omega_ref, reading):
        xi = list(self.xi)
        u = super().update(nu_ref, omega_ref, reading)
        if self.saturated:
            ts, c = self._ts, self._cm
            wr = reading.wheel_speed_right_rad_s * self._ratio[0]
            wl = reading.wheel_speed_left_rad_s * self._ratio[1]
            self.xi = [xi[0] + ts * (nu_ref - (c[0] * wr + c[1] * wl)),
                       xi[1] + ts * (omega_ref - (c[2] * wr + c[3] * wl))]
        return u


def _saturating_run(loop_cls) -> tuple[np.ndarray, np.ndarray]:
    """1 s at ν_ref = 1.5 m/s (above the 24 V top speed, so the supply saturates), then
    0.5 m/s for 2 s; returns ν [m/s] and the saturated flags per period."""
    cfg = ControllerConfig()
    inner = loop_cls(cfg, PAPER_PARAMS)
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    nu, sat = [], []
    for k in range(int(3.0 * cfg.rate_hz)):
        u = inner.update(1.5 if k < cfg.rate_hz else 0.5, 0.0, plant.read())
        assert max(abs(u[0]), abs(u[1])) <= PAPER_PARAMS.supply_voltage_v
        sat.append(inner.saturated)
        plant.set_voltage(*u)
        plant.advance(cfg.period_s)
        nu.append(plant.body_velocity()[0])
    return np.array(nu), np.array(sat)


def test_saturation_with_anti_windup_recovers_without_overshoot():
    top = DriveLimits(PAPER_PARAMS, traction_fraction=1.0, voltage_fraction=1.0).top_speed_m_s
    assert top < 1.5                                   # the request is out of reach
    n1 = 500
    nu, sat = _saturating_run(InnerLoop)
    assert sat[:n1].mean() > 0.5                       # it does saturate, most of the phase
    assert nu[n1 - 1] == pytest.approx(top, rel=1e-3)  # at the supply's top speed
    assert not sat[-100:].any()
    settle = _settle_time(nu[n1:], 0.5)
    # the drop from top speed to 0.5 m/s: the linear loop's own transient, its slowest pole
    # (50 rad/s) taking the 0.75 m/s step into 1 cm/s in ln(75)/50 = 0.09 s, plus the few
    # periods the drop itself saturates
    assert settle <= 0.15 and nu[n1:].min() > 0.5 - 0.01
    nu_w, sat_w = _saturating_run(_Windup)
    # a wound-up integrator (1 s of 0.25 m/s error) holds the voltage saturated long after
    assert sat_w[n1:].sum() > 20 * sat[n1:].sum()
    assert _settle_time(nu_w[n1:], 0.5) > 3.0 * settle


def _settle_time(nu: np.ndarray, target: float, band: float = 0.01, ts: float = 0.002) -> float:
    """Time after which ``nu`` stays within ``band`` of ``target`` [s]."""
    return float((np.nonzero(np.abs(nu - target) > band)[0][-1] + 1) * ts)


# ------------------------------------------------------------------------- drive limits


def test_drive_limits_are_derived_from_the_parameters():
    p = PAPER_PARAMS
    g, d, c, h = GRAVITY_M_S2, p.com_offset_m, p.caster_distance_m, p.right.wheel_radius_m
    f = 0.8
    lim = DriveLimits(p, traction_fraction=f, voltage_fraction=1.0)
    n0 = p.chassis_mass_kg * g * (c - d) / (2 * c) + p.right.wheel_mass_kg * g
    assert lim.traction_force_n == pytest.approx(f * p.contact.wheel_friction * n0)
    # forward: the caster lifts first (g d / h = 7.27 m/s² < the friction's 12 m/s²)
    assert lim.accel_forward_max_m_s2 == pytest.approx(f * g * d / h)
    # yaw at rest: the traction alone, J α / (2 W) per wheel
    j, w = p.total_yaw_inertia_kgm2, p.half_track_m
    assert lim.yaw_accel_max_rad_s2 == pytest.approx(
        2 * w * f * p.contact.wheel_friction * n0 / j)
    # top speed: the steady voltage at zero acceleration equals the supply (eq. 4's DC gain)
    gain = control.dcgain(control.ss(*state_matrices(p), np.zeros((2, 2))))
    assert lim.top_speed_m_s == pytest.approx(p.supply_voltage_v * (gain[0, 0] + gain[0, 1]),
                                              rel=1e-9)


def test_bound_keeps_commands_within_traction_and_supply():
    p = PAPER_PARAMS
    lim = DriveLimits(p, traction_fraction=0.8, voltage_fraction=0.9)
    rng = np.random.default_rng(3)
    m, j, w = p.total_mass_kg, p.total_yaw_inertia_kgm2, p.half_track_m
    for a, al, nu, om in rng.uniform([-20, -300, 0, -4], [20, 300, 1.0, 4], size=(500, 4)):
        a2, al2 = lim.bound(a, al, nu, om)
        assert abs(a2) <= abs(a) + 1e-12 and abs(al2) <= abs(al) + 1e-12
        assert a2 * a >= 0 and al2 * al >= 0             # never reversed
        n = lim._n0[0] + lim._n1 * a2 - 0.5 * abs(m * nu * om)
        for sign in (1.0, -1.0):
            force = 0.5 * (m * a2 + sign * j * al2 / w)
            assert abs(force) <= max(n, 0.0) + 1e-9
        # the supply: the steady voltage (the linear model's) within f_v·U, or no worse
        # than at λ = 0 where (ν, ω) alone exceeds it
        u, u0 = steady_voltage(p, a2, al2, nu, om), steady_voltage(p, 0.0, 0.0, nu, om)
        for k in range(2):
            assert abs(u[k]) <= max(0.9 * p.supply_voltage_v, abs(u0[k])) * (1 + 1e-9)


# ------------------------------------------------------------------------- design model


def test_run_and_studies_give_the_controller_the_design_model(monkeypatch):
    """run() designs the controller on scenario.controller_params (never the plant's sample),
    and so does a study's sample."""
    from ddwmr_twin import load_scenario, run
    from ddwmr_twin.model.uncertainty import UncertaintySpec
    from ddwmr_twin.studies.sample import simulate_sample

    seen = []
    real = cascaded.CascadedController.__init__

    def spy(self, nominal, *args, **kwargs):
        seen.append(nominal)
        real(self, nominal, *args, **kwargs)

    monkeypatch.setattr(cascaded.CascadedController, "__init__", spy)
    sc = load_scenario("heavy_payload_mismatch").with_changes(duration_s=0.02)
    assert sc.params.chassis_mass_kg == 40.0 and sc.controller_params == PAPER_PARAMS
    res = run(sc, plant="analytic")
    assert seen[-1] is res.info["nominal"] and seen[-1] == PAPER_PARAMS
    assert res.info["params"].chassis_mass_kg == 40.0
    spec = UncertaintySpec(samples=2, seed=5)
    simulate_sample(sc, spec, 1, plant="analytic")
    assert seen[-1] == PAPER_PARAMS                           # not the sample
    matched = sc.with_changes(controller_model={})
    run(matched, plant="analytic")
    assert seen[-1] == matched.params                          # default: the plant's


@pytest.mark.parametrize("field, value, word", [
    ("rate_hz", 0.0, "rate_hz"), ("outer_poles", (-1.0,), "outer_poles"),
    ("outer_poles", (-1.0, 2.0), "negative"), ("inner_poles", (-1.0,) * 5, "inner_poles"),
    ("inner_design", "pid", "inner_design"), ("omega_max_rad_s", float("nan"), "omega_max"),
    ("velocity_feedback", "guess", "velocity_feedback"), ("lqr_q", (1.0,), "lqr_q"),
    ("traction_fraction", 0.0, "traction_fraction"), ("voltage_fraction", 1.5,
                                                      "voltage_fraction"),
    ("accel_max_m_s2", -1.0, "accel_max"), ("yaw_accel_max_rad_s2", 0.0, "yaw_accel_max"),
    ("rate_hz", 30.0, "too slow"),
])
def test_bad_controller_settings_are_refused_by_name(field, value, word):
    with pytest.raises(ParameterError, match=word):
        ControllerConfig(**{field: value})


def test_latency_must_be_a_whole_number():
    with pytest.raises(ParameterError, match="latency_periods"):
        InnerLoop(ControllerConfig(), PAPER_PARAMS, latency_periods=-1)
    with pytest.raises(ParameterError, match="latency_periods"):
        InnerLoop(ControllerConfig(), dataclasses.replace(PAPER_PARAMS), latency_periods=1.5)


def test_a_design_is_shared_for_equal_arguments_only_and_read_only() -> None:
    """inner_design computes a design once per process for the same config and nominal
    model (issue 23: a study's runs all design on one nominal model), never for a model one
    bit away, and its arrays cannot be changed by one of the controllers sharing it."""
    from ddwmr_twin.controllers import design as design_mod
    from ddwmr_twin.controllers.config import ControllerConfig

    cfg = ControllerConfig()
    first = design_mod.inner_design(cfg, PAPER_PARAMS)
    assert design_mod.inner_design(cfg, PAPER_PARAMS) is first
    r = PAPER_PARAMS.right.resistance_ohm
    nudged = dataclasses.replace(PAPER_PARAMS, right=dataclasses.replace(
        PAPER_PARAMS.right, resistance_ohm=math.nextafter(r, math.inf)))
    other = design_mod.inner_design(cfg, nudged)
    assert other is not first
    fresh = design_mod._inner_design(cfg, PAPER_PARAMS)       # computed again: equal
    assert np.array_equal(fresh.k1, first.k1) and np.array_equal(fresh.k2, first.k2)
    with pytest.raises(ValueError):
        first.k1[0, 0] = 0.0
