"""What a study summary claims: the paper's column only for the paper's own set-ups, rank
correlations with p-values and no ranking below the count that can carry one, "N/N stable",
and a defined worst sample in open loop."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import numpy as np
import pytest
from scipy import stats

from ddwmr_twin.cli.main import main
from ddwmr_twin.io.resources import scenario_dir
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict
from ddwmr_twin.sinks.rerun.study import study_markdown
from ddwmr_twin.studies import runner as mc
from ddwmr_twin.studies.paper import paper_setup
from ddwmr_twin.studies.sensitivity import (
    ALPHA,
    MIN_EFFECT_RHO,
    POWER,
    min_samples,
    rank_correlations,
)


def _from_file(name: str, **changes) -> object:
    with open(scenario_dir() / f"{name}.toml", "rb") as f:
        data = tomllib.load(f)
    for key, value in changes.items():
        table, _, sub = key.partition(".")
        if sub:
            data.setdefault(table, {})[sub] = value
        else:
            data[key] = value
    return scenario_from_dict(data, name=f"{name}_changed")


# ---------------------------------------------------------------- the paper's set-ups


@pytest.mark.parametrize("name, kind", [("circle", "circle"), ("eight", "eight"),
                                        ("eight_mc", "eight")])
def test_the_paper_set_ups_get_the_paper_column(name, kind):
    paper = paper_setup(load_scenario(name))
    assert paper is not None and paper["reference"] == kind


def test_the_paper_step_gets_fig_12():
    assert paper_setup(load_scenario("step"))["figure"].startswith("Fig. 12")


@pytest.mark.parametrize("changes", [
    {"duration_s": 4.0},                                          # a 4 s eight
    {"reference.amplitude_m": [0.3, 0.2]},                        # a smaller eight
    {"reference.center_m": [0.0, 0.0]},
    {"reference.period_s": 20.0},
    {"initial_pose.x_m": 0.0},                                    # another start
    {"initial_pose.theta_rad": math.pi / 2},                      # another heading
    {"initial_pose.theta_rad": 2.0 * math.pi},                    # not the paper's θ0 = 0
    {"parameters": {"chassis_mass_kg": 18.0}},                    # another robot
    {"sensors": {"mode": "realistic"}},                           # not the paper's sensors
])
def test_other_set_ups_get_no_paper_column(changes):
    assert paper_setup(_from_file("eight", **changes)) is None


def test_faults_are_not_the_paper_set_up():
    assert paper_setup(load_scenario("fault_push")) is None
    assert paper_setup(load_scenario("circle_realistic")) is None


def test_the_path_decides_not_the_name():
    """The paper's eight written as a Lissajous curve is the paper's eight; a clockwise circle
    is not the paper's circle."""
    w = 2.0 * math.pi / 30.0
    sc = _from_file("eight", reference={"type": "lissajous", "center_m": [0.5, 0.3],
                                        "amplitude_m": [0.7, 0.7],
                                        "angular_rate_rad_s": [w, 2.0 * w]})
    assert paper_setup(sc)["reference"] == "eight"
    assert paper_setup(_from_file("circle", **{"reference.clockwise": True})) is None
    assert paper_setup(_from_file("circle", **{"reference.clockwise": False})) is not None


@pytest.mark.parametrize("segments, duration", [
    ([{"until_s": 3.0, "voltage_v": [0.0, 1.0]}], 3.0),           # the left motor
    ([{"until_s": 3.0, "voltage_v": [1.0, 1.0]}], 3.0),           # both motors
    ([{"until_s": 0.1, "voltage_v": [1.0, 0.0]}], 0.1),           # too short to settle
    ([{"until_s": 1.0, "voltage_v": [1.0, 0.0]},
      {"until_s": 3.0, "voltage_v": [2.0, 0.0]}], 3.0),           # two steps
])
def test_other_open_loop_runs_are_not_fig_12(segments, duration):
    sc = _from_file("step", duration_s=duration, open_loop={"segments": segments})
    assert paper_setup(sc) is None


def test_a_4_s_eight_study_prints_no_paper_column(capsys):
    sc = load_scenario("eight")
    args = ["eight", "--plant", "analytic", "--duration", "4", "--samples", "2",
            "--no-progress"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "paper" not in out and "5.25" not in out
    assert sc.duration_s == 30.0  # the built-in is untouched


# -------------------------------------------------------------------- sensitivity


def test_min_samples_is_the_smallest_count_with_the_stated_power():
    """Fisher-z power of a rank correlation |ρ| = ρ_min at the Bonferroni level α / P,
    var(z) = 1.06 / (N − 3): N_min is the first N where it reaches POWER."""
    for p in (1, 8, 16):
        z_a = stats.norm.ppf(1.0 - ALPHA / (2.0 * p))

        def power(n: int, z_a: float = z_a) -> float:
            return float(stats.norm.cdf(math.atanh(MIN_EFFECT_RHO)
                                        * math.sqrt((n - 3) / 1.06) - z_a))

        n = min_samples(p)
        assert power(n) >= POWER > power(n - 1)
    assert min_samples(16) > 8   # the 8-sample study of the issue is held back


def _planted(n: int, seed: int = 2) -> tuple[list[str], np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = 1.0 + 0.1 * rng.uniform(-1.0, 1.0, (n, 16))
    y = -4.0 * f[:, 3] + 0.5 * rng.normal(size=n) * 0.1   # parameter 3 drives the output
    return [f"p{j}" for j in range(16)], f, y


def test_a_planted_driver_is_found_and_noise_is_not():
    names, f, y = _planted(100)
    r = rank_correlations(names, f, y, seed=5)
    assert r["ranked"] and r["parameters"] == 16 and r["samples"] == 100
    top = r["rows"][0]
    assert top["parameter"] == "p3" and top["rho"] < -0.8 and top["significant"]
    assert top["p_adjusted"] == pytest.approx(min(1.0, 16 * top["p_value"]))
    # the other 15 are noise: with the family-wise level 5 %, none should pass here
    assert [d["parameter"] for d in r["rows"] if d["significant"]] == ["p3"]
    assert rank_correlations(names, f, y, seed=5) == r     # same inputs, same p-values


def test_permutation_p_value_agrees_with_scipy():
    rng = np.random.default_rng(7)
    f = rng.uniform(size=(60, 1))
    y = 0.3 * f[:, 0] + rng.uniform(size=60)
    mine = rank_correlations(["a"], f, y, seed=1)
    if not mine["ranked"]:
        pytest.fail("60 samples of one parameter must be ranked")
    yr = stats.rankdata(y)

    def spearman(x: np.ndarray, axis: int = -1) -> np.ndarray:   # ρ of each resample
        xr = stats.rankdata(x, axis=axis)
        xc = xr - xr.mean(axis=axis, keepdims=True)
        yc = yr - yr.mean()
        return (xc * yc).sum(axis=axis) / np.sqrt((xc * xc).sum(axis=axis) * (yc @ yc))

    ref = stats.permutation_test((f[:, 0],), spearman, permutation_type="pairings",
                                 vectorized=True, n_resamples=9999, rng=3).pvalue
    p = mine["rows"][0]["p_value"]
    # two Monte Carlo estimates of one p: within 4 binomial standard errors of 9999 draws
    assert abs(p - ref) < 4.0 * math.sqrt(2.0 * ref * (1.0 - ref) / 9999) + 2e-4
    assert mine["rows"][0]["rho"] == pytest.approx(stats.spearmanr(f[:, 0], y).statistic)


def test_ranking_is_held_back_below_min_samples():
    names, f, y = _planted(8)
    r = rank_correlations(names, f, y)
    assert not r["ranked"] and r["rows"] == [] and r["min_samples"] == min_samples(16)
    assert "held back: 8 samples < 54" in r["note"]


# ------------------------------------------------------------------------ printing


@pytest.fixture(scope="module")
def small_study():
    sc = load_scenario("eight")
    # 4 s: long enough for every sample to reach the path (final error within 0.1 m)
    sc = sc.with_changes(duration_s=4.0, plant=dataclasses.replace(sc.plant, type="analytic"))
    return mc.run_study(sc, samples=8, seed=1, series_rate_hz=None).summary()


def test_study_printout(small_study, capsys):
    assert main(["eight", "--plant", "analytic", "--duration", "4", "--samples", "8",
                 "--seed", "1", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "  8/8 stable (" in out
    assert "sensitivity: held back: 8 samples < 54" in out
    assert "most correlated" not in out
    k = small_study["worst_sample"]
    assert f"worst sample: {k} (largest RRMSE X + Y + theta" in out


def test_study_markdown_says_n_of_n_stable(small_study):
    md = study_markdown(small_study)
    assert "**8/8 stable**" in md and "Stable fraction" not in md
    assert "held back" in md


def test_open_loop_worst_sample_is_defined(capsys):
    assert main(["step", "--plant", "analytic", "--duration", "0.5", "--samples", "4",
                 "--seed", "2", "--no-progress"]) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if "farthest from nominal" in ln)
    assert "peak v" in line and "peak omega" in line and "--sample" in line
    assert "worst sample" not in out
