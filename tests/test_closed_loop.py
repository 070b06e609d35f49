"""The paper's set-ups (§4.1) on both plants, and twin-vs-analytic agreement."""

from __future__ import annotations

import pytest

from ddwmr_twin import compare_plants, load_scenario, scenario_metrics

# Paper §4.1 RRMSE [%]. The eight's θ figure (2.83 %) leaves ~0.07 rad RMS for a start
# 1.1 rad off the reference heading; we require the issue's ≤ 4.5 % there (see README).
PAPER = {"circle": {"x": 7.2, "y": 7.46, "theta": 3.61},
         "eight": {"x": 5.25, "y": 8.19, "theta": 4.5}}


@pytest.fixture(scope="module", params=["circle", "eight"])
def runs(request):
    sc = load_scenario(request.param)
    twin, analytic, agreement = compare_plants(sc)
    return request.param, scenario_metrics(sc, twin), scenario_metrics(sc, analytic), agreement


def test_rrmse_at_or_below_the_paper_on_both_plants(runs):
    name, twin, analytic, _ = runs
    for m in (twin, analytic):
        for axis, limit in PAPER[name].items():
            assert m["rrmse_percent"][axis] <= limit, (m["plant"], axis, m["rrmse_percent"])
        assert m["max_abs_voltage_v"] <= 24.0 + 1e-9


def test_steady_state_errors(runs):
    _, twin, analytic, _ = runs
    for m in (twin, analytic):
        assert m["steady_rmse"]["position_m"] <= 2e-3
        assert m["steady_rmse"]["theta_rad"] <= 5e-3


def test_twin_agrees_with_the_analytic_model(runs):
    """Contact compliance (~0.1 mm penetration), the centre-of-mass offset toward the caster
    and the caster's load transfer are what separate the twin from the rolling-without-slip
    model; the issue bounds their closed-loop effect at 5 mm RMS."""
    _, _, _, agreement = runs
    assert agreement["position_rms_m"] <= 5e-3
