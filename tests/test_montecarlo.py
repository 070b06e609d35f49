"""Monte Carlo studies: reproducibility across executors, replay, CLI, sinks, Dask."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import json
import threading

import numpy as np
import pytest
from study_json import without_wall_clock

from ddwmr_twin.api import scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import SimulationError
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.studies import runner as mc
from ddwmr_twin.studies import sample as mc_sample


@pytest.fixture(scope="module")
def eight5():
    """The paper's eight, 5 s, analytic plant (the point is not MuJoCo-specific)."""
    sc = load_scenario("eight")
    return sc.with_changes(duration_s=5.0, plant=dataclasses.replace(sc.plant, type="analytic"))


@pytest.fixture(scope="module")
def sequential(eight5):
    return mc.run_study(eight5, samples=4, seed=11, series_rate_hz=50.0)


def test_one_and_two_workers_give_identical_statistics(eight5, sequential):
    with mc.process_executor(2) as pool:
        assert isinstance(pool, mc.ProcessPool)
        parallel = mc.run_study(eight5, samples=4, seed=11, executor=pool, workers=2)
    a, b = without_wall_clock(sequential.summary()), without_wall_clock(parallel.summary())
    assert a == b
    assert a["samples"] == 4 and a["stable_fraction"] == 1.0
    for axis in ("x", "y", "theta"):
        r = a["rrmse_percent"][axis]
        assert r["min"] <= r["median"] <= r["p95"] <= r["max"]
        assert set(r) == {"nominal", "min", "median", "p95", "max"}
    assert a["worst_sample"] in range(4)
    assert "paper" not in a  # 5 s of the eight is not the paper's 30 s set-up
    with mc.process_executor(1) as none:
        assert none is None


class _ReverseExecutor(cf.Executor):
    """Holds the jobs until ``total`` are submitted, then runs them on one thread, the last
    submitted first: the completion order is reversed by construction (an event: the last
    submission), not by delays that a loaded machine could reorder."""

    def __init__(self, total: int) -> None:
        self._jobs: list[tuple[cf.Future, object, tuple, dict]] = []
        self._lock = threading.Lock()
        self._total = total

    def submit(self, fn, /, *args, **kwargs):
        fut: cf.Future = cf.Future()
        with self._lock:
            self._jobs.append((fut, fn, args, kwargs))
            ready = len(self._jobs) == self._total
        if ready:
            threading.Thread(target=self._run_reversed, daemon=True).start()
        return fut

    def _run_reversed(self) -> None:
        for fut, fn, args, kwargs in reversed(self._jobs):
            try:
                fut.set_result(fn(*args, **kwargs))
            except BaseException as exc:     # handed to the study, as any executor does
                fut.set_exception(exc)


@pytest.mark.filterwarnings("ignore:Convergence was not reached")  # control.place, benign
def test_sample_k_does_not_depend_on_completion_order(eight5, sequential, monkeypatch):
    order: list[int | None] = []
    real = mc_sample.run_sample

    def spy(*args, **kwargs):
        out = real(*args, **kwargs)
        order.append(out.index)
        return out

    monkeypatch.setattr(mc, "run_sample", spy)
    study = mc.run_study(eight5, samples=4, seed=11, executor=_ReverseExecutor(total=5))
    monkeypatch.undo()
    assert order == [3, 2, 1, 0, None]  # they did finish in reverse order
    assert without_wall_clock(study.summary()) == without_wall_clock(sequential.summary())
    # and a lone work unit gives the same sample
    alone = mc_sample.run_sample(eight5, study.spec, 2)
    assert alone.metrics == study.outcomes[2].metrics
    assert alone.factors == study.outcomes[2].factors


def test_replay_equals_study_sample_bit_for_bit_on_mujoco():
    sc = load_scenario("eight").with_changes(duration_s=1.0)
    study = mc.run_study(sc, samples=2, seed=5, series_rate_hz=None)
    assert study.plant == "mujoco"
    for k in range(2):
        result = mc_sample.simulate_sample(sc, study.spec, k)
        m = scenario_metrics(sc, result)
        m.pop("wall_time_s")
        assert m == study.outcomes[k].metrics  # exact float equality


def test_cli_replay_equals_the_study_sample(tmp_path, capsys):
    common = ["eight", "--plant", "analytic", "--duration", "3", "--seed", "2",
              "--no-progress", "--quiet"]
    assert main([*common, "--samples", "3", "--workers", "2",
                 "--json", str(tmp_path / "study.json")]) == 0
    assert main([*common, "--samples", "3", "--sample", "1",
                 "--json", str(tmp_path / "one.json")]) == 0
    study = json.loads((tmp_path / "study.json").read_text())
    one = json.loads((tmp_path / "one.json").read_text())
    row = study["per_sample"][1]
    assert row["sample"] == 1
    assert one["rrmse_percent"] == row["rrmse_percent"]
    assert one["final_error"]["position_m"] == row["final_position_error_m"]
    assert one["max_abs_voltage_v"] == row["max_abs_voltage_v"]
    assert one["sample"]["factors"] == row["factors"]
    assert one["sample"]["index"] == 1 and one["sample"]["stable"] is True
    assert capsys.readouterr().err == ""


def _one_line_exit_2(argv, capsys, word):
    code = main(argv)
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1, err
    assert word in err
    assert "Traceback" not in err


@pytest.mark.parametrize("extra, word", [
    (["--samples", "2", "--spread", "1.5"], "--spread = 1.5 must be below 1"),
    (["--samples", "2", "--spread", "nan"], "--spread"),
    (["--samples", "0"], "--samples"),
    (["--samples", "2", "--workers", "0"], "--workers"),
    (["--samples", "2", "--distribution", "cauchy"], "--distribution"),
    (["--samples", "2", "--sampler", "sobol"], "--sampler"),
    (["--samples", "3", "--sample", "3"], "--sample 3 is not in the study"),
    (["--sample", "-1"], "--sample"),
    (["--samples", "2", "--compare"], "--compare cannot be combined"),
])
def test_bad_cli_values_exit_2_one_line(tmp_path, capsys, extra, word):
    out = tmp_path / "m.json"
    plant = [] if "--compare" in extra else ["--plant", "analytic"]
    _one_line_exit_2(["eight", *plant, "--duration", "1", "--no-progress",
                      "--json", str(out), *extra], capsys, word)
    assert not out.exists()


@pytest.mark.parametrize("table, word", [
    ("spread = nan", "uncertainty.spread must be finite"),
    ("bogus = 1", "unknown key 'uncertainty.bogus'"),
    ("parameters = ['K_x']", "uncertainty.parameters[0] 'K_x' is unknown"),
    ("samples = -4", "uncertainty.samples"),
])
def test_bad_uncertainty_table_exit_2_one_line(tmp_path, capsys, table, word):
    p = tmp_path / "s.toml"
    p.write_text("mode = 'tracking'\nduration_s = 1.0\n[reference]\ntype = 'circle'\n"
                 f"[plant]\ntype = 'analytic'\n[uncertainty]\n{table}\n")
    _one_line_exit_2([str(p), "--samples", "2", "--no-progress"], capsys, word)


def test_file_table_is_used_and_cli_overrides_it(tmp_path, capsys):
    p = tmp_path / "s.toml"
    p.write_text("mode = 'tracking'\nduration_s = 2.0\n[reference]\ntype = 'circle'\n"
                 "[plant]\ntype = 'analytic'\n[uncertainty]\nspread = 0.05\nsamples = 2\n"
                 "seed = 9\nsampler = 'lhs'\nparameters = ['K_t', 'R_a']\n")
    out = tmp_path / "m.json"
    assert main([str(p), "--sample", "0", "--json", str(out), "--quiet"]) == 0
    s = json.loads(out.read_text())["sample"]
    assert (s["samples"], s["seed"], s["spread"], s["sampler"]) == (2, 9, 0.05, "lhs")
    assert set(s["factors"]) == {"right.resistance_ohm", "right.torque_constant_nm_per_a",
                                 "left.resistance_ohm", "left.torque_constant_nm_per_a"}
    assert main([str(p), "--samples", "3", "--spread", "0.02", "--seed", "4", "--no-progress",
                 "--json", str(out), "--quiet"]) == 0
    s = json.loads(out.read_text())
    assert (s["samples"], s["seed"], s["spread"], s["sampler"]) == (3, 4, 0.02, "lhs")
    assert all(abs(f - 1.0) <= 0.02 + 1e-12 for r in s["per_sample"]
               for f in r["factors"].values())
    capsys.readouterr()


def test_open_loop_step_family(capsys):
    sc = load_scenario("step")
    sc = sc.with_changes(duration_s=1.0, plant=dataclasses.replace(sc.plant, type="analytic"))
    s = mc.run_study(sc, samples=5, seed=3, series_rate_hz=None).summary()
    assert s["stable_fraction"] == 1.0 and "rrmse_percent" not in s
    for key in ("v_peak", "v_final", "omega_peak", "omega_final"):
        r = s["step_response"][key]
        assert set(r) == {"nominal", "min", "max"} and r["min"] <= r["max"]
    assert 0.025 < s["step_response"]["v_peak"]["nominal"] < 0.037
    assert s["paper"]["step_response"]["v"] == {"nominal": 0.0317, "min": 0.0271,
                                                "max": 0.0372}
    assert s["worst_sample"] in range(5)


def test_divergence_and_large_final_error_count_as_unstable(eight5, monkeypatch):
    real = mc_sample.simulate_sample

    def sometimes_diverges(scenario, spec, k, *, plant=None):
        if k == 1:
            raise SimulationError("simulation diverged at t = 0.1 s: x_m = nan", time_s=0.1,
                                  state="x_m")
        return real(scenario, spec, k, plant=plant)

    monkeypatch.setattr(mc_sample, "simulate_sample", sometimes_diverges)
    spec = UncertaintySpec(samples=3, seed=0, max_final_error_m=1e-9)
    s = mc.run_study(eight5, spec=spec, series_rate_hz=None).summary()
    assert s["diverged_samples"] == [1]
    assert s["unstable_samples"] == [0, 1, 2]  # the others end > 1e-9 m off the path
    assert s["stable_fraction"] == 0.0
    assert s["worst_sample"] == 1
    assert s["per_sample"][1]["diverged"] and "diverged" in s["per_sample"][1]["error"]
    assert s["rrmse_percent"]["x"]["min"] is not None  # statistics of the runs that finished


def test_recording_and_plots(tmp_path, capsys):
    rrd = tmp_path / "mc.rrd"
    plots = tmp_path / "plots"
    assert main(["eight", "--plant", "analytic", "--duration", "2", "--samples", "3",
                 "--no-progress", "--quiet", "--record", str(rrd), "--plots", str(plots)]) == 0
    assert rrd.stat().st_size > 0
    names = sorted(p.name for p in plots.iterdir())
    assert names == ["mc_paths.png", "mc_rrmse.png", "mc_velocity.png", "mc_voltage.png"]
    from rerun.chunk import RrdReader

    entities = {str(ch.entity_path) for ch in RrdReader(str(rrd)).stream()}
    for e in ("/study/top/samples", "/study/top/nominal", "/study/series/nu",
              "/study/series/omega", "/study/series/voltage_right", "/study/metrics",
              "/study/per_sample/rrmse_theta"):
        assert e in entities, sorted(entities)
    assert not list(tmp_path.glob(".*.part"))
    capsys.readouterr()


def test_envelopes_bound_every_sample(eight5, sequential):
    from ddwmr_twin.studies.summary import envelopes

    env = envelopes(sequential)
    for o in sequential.outcomes:
        assert np.all(env["nu"]["min"] <= o.series.nu_m_s)
        assert np.all(o.series.voltage_v[:, 1] <= env["voltage_left"]["max"])
    assert env["time_s"]["t"][1] == pytest.approx(0.02)  # decimated to 50 Hz


def test_dask_local_cluster_gives_identical_statistics(eight5, sequential):
    import distributed  # the test extra installs dask[distributed]: a plain import

    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        study = mc.run_study(eight5, samples=4, seed=11, executor=client.get_executor(),
                             series_rate_hz=50.0)
    assert without_wall_clock(study.summary()) == without_wall_clock(sequential.summary())


def test_replay_with_an_undefined_metric_writes_null_not_a_traceback(tmp_path, capsys):
    # A spline along Y only: X_ref ≡ 0, so RMS(X_ref) = 0 and the X RRMSE of eq. (25) is
    # undefined (NaN). The replay of a sample must write it as null in strict JSON.
    scen = tmp_path / "y_only.toml"
    scen.write_text('mode = "tracking"\nduration_s = 1.0\n'
                    '[initial_pose]\nx_m = 0.0\ny_m = 0.0\ntheta_rad = 1.5707963267948966\n'
                    '[reference]\ntype = "spline"\ntimes_s = [0.0, 1.0]\n'
                    'waypoints_m = [[0.0, 0.0], [0.0, 0.2]]\n[plant]\ntype = "analytic"\n')
    out = tmp_path / "s0.json"
    code = main([str(scen), "--samples", "2", "--sample", "0", "--json", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 0, err
    assert "Traceback" not in err
    data = json.loads(out.read_text())          # strict: NaN would not parse as null
    assert data["rrmse_percent"]["x"] is None
    assert data["rrmse_percent"]["y"] is not None
    assert data["sample"]["index"] == 0


def test_study_stability_threshold_defaults_to_the_scenarios_tracking_threshold():
    """One threshold for a run's "tracking" and a study's "stable": a spec that does not set
    max_final_error_m takes metrics.max_final_error_m; one that sets it keeps its own."""
    spec_for = mc_sample.spec_for
    scenario = load_scenario("eight")
    loose = scenario.with_changes(metrics=dataclasses.replace(scenario.metrics,
                                                              max_final_error_m=0.5))
    assert spec_for(loose).max_final_error_m == 0.5
    assert spec_for(scenario).max_final_error_m == scenario.metrics.max_final_error_m
    own = UncertaintySpec(samples=3, max_final_error_m=0.02)
    assert spec_for(loose, own).max_final_error_m == 0.02
