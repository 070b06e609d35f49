"""compare-controllers: one scenario, each controller, the same plant samples; the table,
JSON, recording and figures; bad input and failing controllers."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ddwmr_twin.cli.main import main
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.metrics import scenario_metrics
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict
from ddwmr_twin.studies.compare import (
    SPREAD_FIGURES,
    compare_controllers,
    compare_sample,
    comparison_metrics,
    with_controller,
)
from ddwmr_twin.studies.sample import run_sample, spec_for

TIMING = ("wall_time_s", "controller_update_s")


def _strip(m: dict) -> dict:
    return {k: v for k, v in m.items() if k not in TIMING}


def test_json_has_single_run_metrics_per_controller_and_the_sample_spread(tmp_path, capsys):
    out = tmp_path / "cmp.json"
    assert main(["compare-controllers", "circle", "--plant", "analytic", "--duration", "2",
                 "--controllers", "paper,kanayama", "--samples", "2", "--seed", "3",
                 "--json", str(out), "--no-progress"]) == 0
    table = capsys.readouterr().out
    assert "position RMSE [mm]" in table and "paper" in table and "kanayama" in table
    j = json.loads(out.read_text())
    assert set(j["controllers"]) == {"paper", "kanayama"}
    assert (j["samples"], j["seed"], j["spread"]) == (2, 3, 0.1)
    sc = load_scenario("circle").with_changes(duration_s=2.0)
    single = scenario_metrics(sc, run(sc, plant="analytic"))
    for name, entry in j["controllers"].items():
        assert set(single) <= set(entry), name          # every key of a single run
        assert entry["controller"] == name and entry["diverged"] is False
        for key in ("max_error", "voltage_saturation_s", "voltage_saturation_fraction",
                    "controller_update_s"):
            assert key in entry
        assert entry["samples"]["stable_fraction"] == 1.0
        for key, _ in SPREAD_FIGURES:
            s = entry["samples"][key]
            if key.startswith("steady"):     # the 2 s runs end before the window (5 s)
                assert s == {"min": None, "median": None, "p95": None, "max": None}
                continue
            if key == "settling_time_s" and s["min"] is None:
                continue                     # no sample settled in 2 s: null, not a number
            if key.startswith("fault"):      # no faults in this scenario
                assert s["min"] is None and key not in entry
                continue
            assert None not in s.values(), (name, key)
            assert s["min"] <= s["median"] <= s["p95"] <= s["max"], (name, key)
    # the paper's entry is the paper's single run, bit for bit (timings aside)
    again = json.loads(json.dumps(comparison_metrics(sc, run(sc, plant="analytic",
                                                             time_controller=True))))
    paper = j["controllers"]["paper"]
    assert {k: paper[k] for k in again if k not in TIMING} == _strip(again)


def test_every_controller_meets_the_same_plant_sample_as_the_study():
    """Sample k of a comparison is sample k of a Monte Carlo study of the same scenario:
    same sampled parameters and same sensor-noise seed (realistic sensors), bit for bit, for
    any controller; so two controllers' rows differ by the controllers alone."""
    sc = load_scenario("circle_realistic").with_changes(duration_s=1.0)
    spec = spec_for(sc, samples=3, seed=5)
    for ctrl in ("paper", "kanayama"):
        s = with_controller(sc, ctrl)
        mine = compare_sample(s, spec, 2, plant="analytic")["metrics"]
        study = run_sample(s, spec, 2, plant="analytic", series_rate_hz=None).metrics
        assert _strip({k: mine[k] for k in study}) == _strip(study)


def test_voltage_saturation_time_is_the_time_at_the_supply_limit():
    """A controller that commands +30 V / −30 V for the first 0.1 s, then 1 V: the drivers
    clip to ±24 V, so exactly 0.1 s (50 periods at 500 Hz) are saturated."""
    sc = scenario_from_dict({"mode": "tracking", "duration_s": 0.5,
                             "reference": {"type": "circle"}, "plant": {"type": "analytic"},
                             "controller": {"type": f"{__name__}:Burst"}})
    m = comparison_metrics(sc, run(sc, time_controller=True))
    assert m["voltage_saturation_s"] == pytest.approx(0.1, abs=1e-12)
    assert m["voltage_saturation_fraction"] == pytest.approx(0.2, abs=1e-12)
    assert m["controller_update_s"]["max"] >= m["controller_update_s"]["median"] > 0.0


class Burst:
    def __init__(self, *, params, reference, rate_hz, options):
        pass

    def update(self, t_s, reading):
        return (30.0, -30.0) if t_s < 0.1 - 1e-9 else (1.0, 1.0)


def test_recording_and_plots_have_one_robot_per_controller(tmp_path, capsys):
    rrd, plots = tmp_path / "cmp.rrd", tmp_path / "figs"
    assert main(["compare-controllers", "eight", "--plant", "analytic", "--duration", "1",
                 "--controllers", "paper,kanayama,mpc", "--record", str(rrd),
                 "--plots", str(plots), "--quiet"]) == 0
    from rerun.chunk import RrdReader

    entities = {str(ch.entity_path) for ch in RrdReader(str(rrd)).stream()}
    for name in ("paper", "kanayama", "mpc"):
        for e in (f"/plants/{name}/trail", f"/top/{name}/robot",
                  f"/plants/{name}/series/error_position"):
            assert e in entities, sorted(entities)
    assert "/info/metrics" in entities
    assert sorted(p.name for p in plots.iterdir()) == sorted(
        f"eight_{k}.png" for k in ("trajectory", "pose", "tracking_errors", "voltages",
                                   "velocities", "position_error", "controllers"))
    capsys.readouterr()


ZERO = """
class Zero:
    def __init__(self, *, params, reference, rate_hz, options):
        pass
    def update(self, t_s, reading):
        return 0.0, 0.0

class Raises:
    def __init__(self, *, params, reference, rate_hz, options):
        pass
    def update(self, t_s, reading):
        raise ValueError("bad gain")

class Spin:
    # full supply, opposite signs: the wheels run away (a controller that diverges)
    def __init__(self, *, params, reference, rate_hz, options):
        self.u = params.supply_voltage_v
    def update(self, t_s, reading):
        return self.u, -self.u
"""

ABSURD_PAPER_GAINS = """
mode = "tracking"
duration_s = 1.0
[reference]
type = "circle"
[plant]
type = "analytic"
[parameters]
supply_voltage_v = 10000.0
[controller]
"""


def test_a_diverging_controller_is_reported_and_the_command_fails(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "zero.py").write_text(ZERO)
    (tmp_path / "absurd.toml").write_text(ABSURD_PAPER_GAINS)
    out = tmp_path / "cmp.json"
    assert main(["compare-controllers", "absurd.toml", "--controllers",
                 "paper,zero.py:Spin,zero.py:Zero", "--json", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "controller Spin" in err and "diverged" in err
    j = json.loads(out.read_text())
    assert j["controllers"]["Spin"]["diverged"] is True
    assert "runaway" in j["controllers"]["Spin"]["error"]
    assert j["controllers"]["paper"]["diverged"] is False
    assert j["controllers"]["Zero"]["diverged"] is False
    assert j["controllers"]["Zero"]["final_error"]["position_m"] > 0.3   # it never moved


def test_a_raising_controller_stops_the_comparison_exit_1_nothing_written(tmp_path, capsys,
                                                                          monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "zero.py").write_text(ZERO)
    out = tmp_path / "cmp.json"
    assert main(["compare-controllers", "circle", "--plant", "analytic", "--duration", "1",
                 "--controllers", "paper,zero.py:Raises", "--json", str(out)]) == 1
    err = [ln for ln in capsys.readouterr().err.splitlines() if "error" in ln]
    assert len(err) == 1 and "zero.py:Raises" in err[0] and "t = 0.0000 s" in err[0]
    assert "ValueError: bad gain" in err[0]
    assert not out.exists()


@pytest.mark.parametrize("args, word", [
    (["circle", "--controllers", "paper,paper"], "names a controller twice"),
    (["circle", "--controllers", "paper,,mpc"], "comma-separated"),
    (["circle", "--controllers", "paper,lqg"], "--controllers 'lqg' is unknown"),
    (["circle", "--controllers", "paper,nope.py:C"], "--controllers 'nope.py:C'"),
    (["step"], "needs a tracking scenario"),
    (["circle", "--seed", "1"], "--seed needs --samples N"),
    (["circle", "--samples", "2", "--spread", "1.5"], "--spread"),
    (["circle", "--json", "/nonexistent-dir/c.json"], "does not exist"),
    (["circle", "--record", "c.txt"], ".rrd"),
    (["circle", "--bogus"], "unrecognized arguments"),
])
def test_bad_input_exit_2_one_line(tmp_path, capsys, args, word):
    assert main(["compare-controllers", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0], err


def test_options_of_the_scenario_go_to_its_own_controller_only():
    sc = scenario_from_dict({"mode": "tracking", "duration_s": 0.5,
                             "reference": {"type": "circle"}, "plant": {"type": "analytic"},
                             "controller": {"type": "kanayama", "options": {"k_x": 0.5}}})
    cmp = compare_controllers(sc, ("kanayama", "paper"))
    assert cmp.nominal["kanayama"]["result"].info["controller"]["type"] == "kanayama"
    k2 = run(sc)
    np.testing.assert_array_equal(cmp.nominal["kanayama"]["result"].x_m, k2.x_m)
    default = run(with_controller(sc.with_changes(controller=type(sc.controller)()), "kanayama"))
    assert not np.array_equal(default.x_m, k2.x_m)      # k_x = 0.5 made a difference


def test_fault_figures_come_from_the_fault_events():
    sc = scenario_from_dict({"mode": "tracking", "duration_s": 3.0,
                             "reference": {"type": "circle"}, "plant": {"type": "analytic"},
                             "initial_pose": {"x_m": 1.2, "y_m": 0.3, "theta_rad": 1.5708},
                             "faults": [{"type": "weak_motor", "time_s": 1.0, "side": "left",
                                         "voltage_factor": 0.3}]})
    m = comparison_metrics(sc, run(sc, time_controller=True))
    (event,) = m["faults"]["events"]
    assert m["fault_peak_position_m"] == event["peak_position_error_m"] > 0.0
    assert m["fault_recovery_s"] == event["recovery_time_s"]
