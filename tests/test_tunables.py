"""The tunables a controller declares, the unit-cube map the search works on, the inner loop's
stability margins on a plant sample, and the objectives (no simulation)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from ddwmr_twin.controllers.cascaded import CascadedController, InnerLoop
from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.controllers.kanayama import KanayamaController
from ddwmr_twin.controllers.margins import InnerLoopModel, inner_loop_margins, input_split
from ddwmr_twin.controllers.tunables import Tunable, TuningSpace, space_of
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import state_matrices
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.tuning.objective import UNSTABLE_SCORE, Objective

# ---------------------------------------------------------------------------- tunables


def test_paper_controller_declares_its_poles_on_a_log_scale() -> None:
    sp = CascadedController.tunables(ControllerConfig())
    assert sp.names == ("outer_poles[0]", "outer_poles[1]", *(f"inner_poles[{i}]"
                                                              for i in range(6)))
    assert sp.initial() == (-5.0, -6.0, -50.0, -52.0, -80.0, -84.0, -120.0, -124.0)
    assert all(t.scale == "log" and t.low < t.initial < t.high < 0.0 for t in sp.tunables)
    # the inner loop's range stops at half the Nyquist bound pi*rate/2 (785 rad/s at 500 Hz)
    assert -sp.tunables[2].low == pytest.approx(math.pi * 500.0 / 2.0)
    # the start maps to itself
    assert sp.values(sp.initial_unit()) == sp.initial()


def test_four_outer_poles_are_two_sets_and_lqr_weights_skip_the_zero_ones() -> None:
    cfg = ControllerConfig(outer_poles=(-4.0, -5.0, -6.0, -7.0), inner_design="lqr")
    sp = CascadedController.tunables(cfg)
    groups = [t.group for t in sp.tunables[:4]]
    assert groups == ["outer_x", "outer_x", "outer_y", "outer_y"]
    lqr = [t for t in sp.tunables if t.key == "lqr_q"]
    assert [t.index for t in lqr] == [0, 1, 3, 5]     # q = (4e4, 1e4, 0, 1e-3, 0, 1e-3)
    assert all(t.low == pytest.approx(t.initial * 1e-3) for t in lqr)
    # within a set the poles are kept sorted slowest first; the sets stay apart
    unsorted = ControllerConfig(outer_poles=(-9.0, -3.0, -8.0, -2.0), inner_design="lqr")
    sp2 = CascadedController.tunables(unsorted)
    assert sp2.values(sp2.initial_unit())[:4] == (-3.0, -9.0, -2.0, -8.0)
    # the second coordinate of a set is the ratio to the first: moving the first moves both
    u = list(sp2.initial_unit())
    u[0] = min(1.0, u[0] + 0.1)
    moved = sp2.values(u)
    assert moved[1] / moved[0] == pytest.approx(3.0, rel=1e-4) and moved[0] != -3.0
    assert moved[2:4] == (-2.0, -8.0)


def test_kanayama_declares_its_gains_as_options() -> None:
    cfg = ControllerConfig(type="kanayama", options={"k_x": 7.0})
    sp = KanayamaController.tunables(cfg)
    assert sp.names[:3] == ("options.k_x", "options.k_y", "options.k_theta")
    assert sp.tunables[0].initial == 7.0 and sp.tunables[0].high == 70.0
    new = sp.apply(cfg, [3.0, 20.0, 9.0, -60.0, -55.0, -90.0, -85.0, -130.0, -125.0])
    assert new.options["k_x"] == 3.0 and new.options["k_theta"] == 9.0
    assert new.options["inner_poles"] == [-60.0, -55.0, -90.0, -85.0, -130.0, -125.0]
    KanayamaController.check_options(new.options)      # valid options of the controller


def test_unit_map_inverts_and_rounds_to_five_digits() -> None:
    for t in (Tunable(key="k", initial=-7.0, low=-100.0, high=-0.5),
              Tunable(key="k", initial=2.0, low=0.1, high=40.0),
              Tunable(key="k", initial=0.3, low=-1.0, high=1.0, scale="linear")):
        for v in (t.low, t.initial, t.high, 0.5 * (t.low + t.high)):
            assert t.from_unit(t.to_unit(v)) == pytest.approx(v, rel=1e-12)
        assert t.from_unit(-3.0) == pytest.approx(t.low) and t.from_unit(4.0) == t.high
    sp = TuningSpace((Tunable(key="k", initial=1.0, low=0.1, high=10.0),))
    (v,) = sp.values([0.123456789])
    assert v == float(f"{v:.5g}") and v == pytest.approx(10 ** (-1 + 2 * 0.123456789), 1e-4)


def test_bad_declarations_are_refused() -> None:
    with pytest.raises(ParameterError, match="must not contain 0"):
        Tunable(key="k", initial=1.0, low=-1.0, high=2.0)
    with pytest.raises(ParameterError, match="outside"):
        Tunable(key="k", initial=5.0, low=0.1, high=2.0)
    with pytest.raises(ParameterError, match="scale"):
        Tunable(key="k", initial=1.0, low=0.1, high=2.0, scale="cubic")
    with pytest.raises(ParameterError, match="declares no tunables"):
        space_of(object, ControllerConfig(type="mpc"))
    with pytest.raises(ParameterError, match="too slow"):    # a pole beyond Nyquist
        CascadedController.tunables(ControllerConfig()).apply(
            ControllerConfig(), [-5.0, -6.0, -50.0, -52.0, -80.0, -84.0, -120.0, -2000.0])


# ----------------------------------------------------------------------------- margins


def _model(cfg: ControllerConfig | None = None, latency: int = 0) -> InnerLoopModel:
    return InnerLoopModel.of(InnerLoop(cfg or ControllerConfig(), PAPER_PARAMS,
                                       latency_periods=latency), PAPER_PARAMS)


@pytest.mark.parametrize("latency", [0, 1, 2])
def test_on_the_design_model_the_inner_loop_has_the_designed_poles(latency: int) -> None:
    cfg = ControllerConfig()
    z = np.linalg.eigvals(_model(cfg, latency).closed_loop(PAPER_PARAMS))
    want = np.exp(np.array(cfg.inner_poles) * cfg.period_s)
    got = np.sort(np.abs(z))[::-1][:6]          # the predictor's own modes are at 0
    np.testing.assert_allclose(got, np.sort(want)[::-1], rtol=1e-9)
    assert np.sort(np.abs(z))[:2 * latency].max(initial=0.0) < 1e-6


def test_fractional_input_delay_is_the_zoh_of_the_delayed_input() -> None:
    """Oracle: the plant integrated in 2000 exact sub-steps with the input switching at the
    delayed instant equals A_d x + B_late u_now + B_early u_before."""
    a, b, _ = state_matrices(PAPER_PARAMS)
    ts, frac = 0.002, 0.37
    ad, b_late, b_early = input_split(a, b, ts, frac)
    x0 = np.array([1.0, -20.0, 0.5, 30.0])
    u_now, u_before = np.array([3.0, -2.0]), np.array([-7.0, 11.0])
    n = 2000
    h = ts / n
    big = np.zeros((6, 6))
    big[:4, :4], big[:4, 4:] = a * h, b * h
    e = expm(big)
    x = x0.copy()
    for i in range(n):
        u = u_before if (i + 0.5) * h < frac * ts else u_now
        x = e[:4, :4] @ x + e[:4, 4:] @ u
    np.testing.assert_allclose(ad @ x0 + b_late @ u_now + b_early @ u_before, x,
                               rtol=1e-9, atol=1e-9)


def test_integer_delay_loop_equals_a_time_domain_simulation() -> None:
    """Oracle: the closed loop with two extra periods of delay, simulated step by step with
    its own delay line, follows the closed-loop matrix exactly."""
    cfg = ControllerConfig()
    inner = InnerLoop(cfg, PAPER_PARAMS)
    m = InnerLoopModel.of(inner, PAPER_PARAMS)
    plant = UncertaintySpec(seed=4).sample_params(PAPER_PARAMS, 0)
    cl = m.closed_loop(plant, extra_delay_s=2 * cfg.period_s)
    a, b, _ = state_matrices(plant)
    ad, bd, _ = input_split(a, b, cfg.period_s, 0.0)
    c0 = state_matrices(PAPER_PARAMS)[2]
    xi, x = np.array([0.01, -0.02]), np.array([0.5, 3.0, -0.2, 1.0])
    line = [np.zeros(2), np.zeros(2)]                        # u[k-1], u[k-2]
    s = np.concatenate([xi, x, *line])
    for _ in range(40):
        u = -inner.k1 @ xi - inner.k2 @ x
        xi, x = xi - cfg.period_s * c0 @ x, ad @ x + bd @ line[1]
        line = [u, line[0]]
        s = cl @ s
        np.testing.assert_allclose(s, np.concatenate([xi, x, *line]), rtol=1e-9, atol=1e-12)


def test_margins_bracket_the_loss_of_stability() -> None:
    m = _model()
    plant = UncertaintySpec(seed=2).sample_params(PAPER_PARAMS, 3)
    got = inner_loop_margins(m, plant)
    assert got["spectral_radius"] < 1.0
    g, tau = got["gain_margin_up"], got["delay_margin_s"]
    assert m.spectral_radius(plant, gain=g * (1 - 1e-4)) < 1.0 <= m.spectral_radius(
        plant, gain=g * (1 + 1e-4))
    assert m.spectral_radius(plant, extra_delay_s=tau * (1 - 1e-4)) < 1.0 <= \
        m.spectral_radius(plant, extra_delay_s=tau * (1 + 1e-4))
    # with integral action the loop stays stable for any gain down to 1/100
    assert got["gain_margin_down"] == 0.0
    # faster inner poles: less delay margin (the same plant)
    fast = _model(ControllerConfig(inner_poles=(-150, -156, -240, -252, -360, -372)))
    assert inner_loop_margins(fast, plant)["delay_margin_s"] < tau


def test_a_loop_unstable_on_a_plant_has_no_margin() -> None:
    # dead-beat-fast poles designed on Table 2, on a plant with half the inductance
    m = _model(ControllerConfig(inner_poles=(-700, -710, -720, -730, -740, -750)))
    plant = PAPER_PARAMS.with_overrides({"drive": {"inductance_h": 0.0172 * 0.2}})
    got = inner_loop_margins(m, plant)
    assert got["spectral_radius"] >= 1.0 and got["delay_margin_s"] == 0.0


# -------------------------------------------------------------------------- objectives

def _fig(x: float, y: float, *, stable: bool = True, energy: float = 50.0,
         rmse: float = 0.06) -> dict:
    return {"stable": stable, "rrmse_x": x, "rrmse_y": y, "rrmse_theta": 3.0,
            "position_rmse_m": rmse, "energy_j": energy}


def test_objectives_score_and_aggregate_as_documented() -> None:
    figs = [_fig(5.0, 8.0), _fig(6.0, 9.0, rmse=0.07), _fig(4.0, 7.0, energy=40.0)]
    assert Objective("rrmse").aggregate(figs) == pytest.approx((6.5 + 7.5 + 5.5) / 3)
    assert Objective("p95").aggregate(figs) == pytest.approx(np.percentile([6.5, 7.5, 5.5],
                                                                          95))
    assert Objective("rmse").aggregate(figs) == pytest.approx(1e3 * (0.06 + 0.07 + 0.06) / 3)
    ew = Objective("energy-weighted", 0.25).with_reference(_fig(5.0, 8.0, energy=50.0))
    assert ew.score(_fig(4.0, 7.0, energy=40.0)) == pytest.approx(0.75 * 5.5 / 6.5
                                                                  + 0.25 * 40 / 50)
    bad = [*figs, _fig(1.0, 1.0, stable=False)]
    assert Objective("rrmse").scores(bad)[-1] == UNSTABLE_SCORE
    with pytest.raises(ParameterError, match="energy-weighted"):
        Objective("energy-weighted").with_reference(_fig(5.0, 8.0, stable=False))
    with pytest.raises(ParameterError, match="unknown"):
        Objective("fastest")
