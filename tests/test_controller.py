"""The controller alone: placed poles, zero steady-state error, saturation, bad settings."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ddwmr_twin.controllers.cascaded import (
    CascadedController,
    ControllerConfig,
    InnerLoop,
    OuterLoop,
)
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.references import circle
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Pose


def test_outer_loop_poles_are_the_requested_ones_and_k_fl_has_eq15_structure():
    cfg = ControllerConfig(outer_poles=(-2.0, -3.0, -4.0, -6.0))
    outer = OuterLoop(cfg, circle())
    closed = OuterLoop.A_FL - OuterLoop.B_FL @ outer.k_fl
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(closed).real), [-6, -4, -3, -2],
                               atol=1e-9)
    assert outer.k_fl[0, 2] == outer.k_fl[0, 3] == outer.k_fl[1, 0] == outer.k_fl[1, 1] == 0


@pytest.mark.parametrize("design", ["place", "lqr"])
def test_inner_loop_closed_loop_poles(design):
    cfg = ControllerConfig(inner_design=design)
    inner = InnerLoop(cfg, PAPER_PARAMS)
    aa, ba = inner.augmented
    poles = np.linalg.eigvals(aa - ba @ np.hstack([inner.k1, inner.k2]))
    if design == "place":
        np.testing.assert_allclose(np.sort(poles.real), np.sort(cfg.inner_poles), atol=1e-6)
        np.testing.assert_allclose(poles.imag, 0.0, atol=1e-6)
    else:
        assert np.all(poles.real < 0)


@pytest.mark.parametrize("nu_ref, omega_ref", [(0.3, 0.0), (0.0, 0.8), (0.2, -0.5)])
def test_zero_steady_state_error_to_steps_on_the_linear_model(nu_ref, omega_ref):
    """Integral action: constant ν_ref, ω_ref are tracked exactly by the sampled loop."""
    cfg = ControllerConfig()
    inner = InnerLoop(cfg, PAPER_PARAMS)
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    for _ in range(int(2.0 * cfg.rate_hz)):          # 2 s ≫ the slowest inner pole (20 ms)
        u = inner.update(nu_ref, omega_ref, plant.read())
        plant.set_voltage(*u)
        plant.advance(cfg.period_s)
    nu, omega = plant.body_velocity()
    # The integrator drives the sampled error to zero; what is left is round-off.
    assert nu == pytest.approx(nu_ref, abs=1e-9)
    assert omega == pytest.approx(omega_ref, abs=1e-9)


def test_saturation_holds_voltage_within_supply_and_recovers_without_windup():
    cfg = ControllerConfig()
    inner = InnerLoop(cfg, PAPER_PARAMS)
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    speeds = []
    for k in range(int(3.0 * cfg.rate_hz)):
        ref = 1.1 if k < cfg.rate_hz else 0.2           # 1.1 m/s needs ~21 V: a hard step
        u = inner.update(ref, 0.0, plant.read())
        assert max(abs(u[0]), abs(u[1])) <= PAPER_PARAMS.supply_voltage_v
        plant.set_voltage(*u)
        plant.advance(cfg.period_s)
        speeds.append(plant.body_velocity()[0])
    speeds = np.array(speeds)
    assert inner.saturated is False
    # After the drop to 0.2 m/s a wound-up integrator would undershoot far below; the
    # anti-windup keeps the undershoot to the loop's linear transient (< 0.05 m/s).
    assert speeds[int(cfg.rate_hz):].min() > 0.15
    assert speeds[-1] == pytest.approx(0.2, abs=1e-6)


def test_controller_designed_on_nominal_params_only():
    sample = dataclasses.replace(PAPER_PARAMS, chassis_mass_kg=20.0)
    a = CascadedController(PAPER_PARAMS, circle())
    b = CascadedController(sample, circle())
    assert not np.allclose(a.inner.k2, b.inner.k2)


@pytest.mark.parametrize("field, value, word", [
    ("rate_hz", 0.0, "rate_hz"), ("outer_poles", (-1.0,), "outer_poles"),
    ("outer_poles", (-1.0, 2.0), "negative"), ("inner_poles", (-1.0,) * 5, "inner_poles"),
    ("inner_design", "pid", "inner_design"), ("omega_max_rad_s", float("nan"), "omega_max"),
    ("velocity_feedback", "guess", "velocity_feedback"), ("lqr_q", (1.0,), "lqr_q"),
])
def test_bad_controller_settings_are_refused_by_name(field, value, word):
    with pytest.raises(ParameterError, match=word):
        ControllerConfig(**{field: value})
