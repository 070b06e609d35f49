"""The fast path of studies: runs batched in mujoco.batch, the controller vectorised.

The batched path repeats the per-run loop's arithmetic operation for operation, so its
results are asserted *equal* (bit for bit) to the per-run path's, not close: any difference at
all is a bug. Against the Python motor layer (another implementation of the same equations,
stepped one physics step at a time), the study's figures are asserted to the issue's 1e-9
relative.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from study_json import without_wall_clock

from ddwmr_twin.controllers import registry
from ddwmr_twin.controllers.batched import BatchedCascaded, supports
from ddwmr_twin.controllers.batched_limits import BatchedDriveLimits
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.references import eight as eight_ref
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.sim import divergence
from ddwmr_twin.sim.batch_loop import run_batch, unsupported_reason
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict
from ddwmr_twin.studies import batched as sb
from ddwmr_twin.studies import runner as mc
from ddwmr_twin.studies.sample import simulate_sample, spec_for

REPO = Path(__file__).resolve().parent.parent
ARRAYS = ("time_s", "x_m", "y_m", "theta_rad", "x_ref_m", "y_ref_m", "theta_ref_rad", "nu_m_s",
          "omega_rad_s", "nu_ref_m_s", "omega_ref_rad_s", "voltage_v", "current_a",
          "wheel_speed_rad_s", "back_emf_v", "wheel_slip_m_s")


def _eight(duration_s: float = 2.0, **plant):
    sc = load_scenario("eight")
    return sc.with_changes(duration_s=duration_s,
                           plant=dataclasses.replace(sc.plant, **plant))


def _same_outcomes(a, b) -> None:
    """Two studies' runs equal bit for bit (metrics, stability, errors, series)."""
    for x, y in zip((a.nominal, *a.outcomes), (b.nominal, *b.outcomes), strict=True):
        assert (x.index, x.stable, x.diverged, x.error, x.failed) == \
            (y.index, y.stable, y.diverged, y.error, y.failed)
        assert x.metrics == y.metrics, x.index
        if x.series is None or y.series is None:
            assert x.series is y.series
            continue
        for f in dataclasses.fields(x.series):
            assert np.array_equal(getattr(x.series, f.name), getattr(y.series, f.name),
                                  equal_nan=True), (x.index, f.name)


# ------------------------------------------------------------------ the vectorised controller

def _random_readings(rng: np.random.Generator, n: int, t: float, ref) -> list[Reading]:
    """Readings scattered around the reference: far, near (within the goal radius) and very
    near (within the stop radius), fast and slow, currents large enough to saturate the
    voltages now and then."""
    rx, ry = ref.sample(t)[:2]
    out = []
    for _ in range(n):
        u = rng.random()
        spread = 0.004 if u < 0.3 else (0.03 if u < 0.55 else 0.5)
        out.append(Reading(rx + spread * rng.standard_normal(), ry + spread * rng.standard_normal(),
                           float(rng.uniform(-7.0, 7.0)), float(rng.uniform(-12.0, 12.0)),
                           float(rng.uniform(-12.0, 12.0)), float(rng.uniform(-3.0, 3.0)),
                           float(rng.uniform(-3.0, 3.0))))
    return out


@pytest.mark.parametrize("settings", [
    {},
    {"velocity_feedback": "command"},
    {"velocity_feedback": "measured", "allow_reverse": True},
    {"inner_design": "lqr", "stop_radius_m": 0.05, "goal_radius_m": 0.2, "accel_max_m_s2": 0.5},
])
def test_batched_controller_gives_the_scalar_voltages_bit_for_bit(settings):
    cfg = ControllerConfig(**settings)
    rng = np.random.default_rng(5)
    n = 40
    # a reference that moves, then rests (the holding branch), then moves again
    moving = eight_ref()

    class Pausing:
        def sample(self, t):
            return moving.sample(t) if not 0.02 < t < 0.05 else (*moving.sample(0.02)[:2],
                                                                   0.0, 0.0, 0.0, 0.0)

    ref = Pausing()
    scalars = [CascadedController(PAPER_PARAMS, ref, cfg) for _ in range(n)]
    batched = BatchedCascaded(scalars[0], n)
    for c in scalars:
        c.reset()
    saturated = limited = approached = 0
    for k in range(40):
        t = k * cfg.period_s
        readings = _random_readings(rng, n, t, ref)
        want = [c.update(t, r) for c, r in zip(scalars, readings, strict=True)]
        cols = [np.array(v) for v in zip(*readings, strict=True)]
        u_r, u_l = batched.update(t, *cols)
        assert u_r.tolist() == [u[0] for u in want]
        assert u_l.tolist() == [u[1] for u in want]
        assert batched.nu_ref.tolist() == [c.nu_ref for c in scalars]
        assert batched.omega_ref.tolist() == [c.omega_ref for c in scalars]
        saturated += sum(c.inner.saturated for c in scalars)
        limited += sum(c.outer.holding for c in scalars)
        approached += sum(c.outer.approaching for c in scalars)
    assert saturated > 0         # the anti-windup branch was taken and matched
    assert limited > 0           # so was the holding branch
    assert approached > 0        # and the approach of a goal come to rest


def test_batched_drive_limits_equal_the_scalar_bounds():
    scalar = CascadedController(PAPER_PARAMS, eight_ref()).limits
    lim = BatchedDriveLimits(scalar)
    rng = np.random.default_rng(3)
    a, al = rng.normal(0, 5, 500), rng.normal(0, 40, 500)
    nu, om = rng.uniform(-1.5, 1.5, 500), rng.uniform(-5, 5, 500)
    got_a, got_al = lim.bound(a, al, nu, om)
    want = [scalar.bound(*v) for v in zip(a.tolist(), al.tolist(), nu.tolist(), om.tolist(),
                                          strict=True)]
    assert got_a.tolist() == [w[0] for w in want]
    assert got_al.tolist() == [w[1] for w in want]
    assert np.count_nonzero(got_a != a) > 100     # most requests were scaled down


def test_only_the_paper_controller_without_latency_is_batched():
    sc = load_scenario("eight")
    ctrl, _ = registry.build(sc)
    assert supports(ctrl)
    late, _ = registry.build(sc, latency_periods=2)
    assert not supports(late)
    with pytest.raises(ValueError):
        BatchedCascaded(late, 3)


# ------------------------------------------------------------------ runs: batch vs one by one

SPLINE = scenario_from_dict({
    "name": "spline-rest", "mode": "tracking", "duration_s": 3.0,
    "initial_pose": {"x_m": 0.0, "y_m": -0.05, "theta_rad": 0.3},
    "reference": {"type": "spline", "times_s": [0.0, 1.0, 2.0],
                  "waypoints_m": [[0.0, 0.0], [0.3, 0.2], [0.5, 0.1]]}})
LISSAJOUS = scenario_from_dict({
    "name": "liss", "mode": "tracking", "duration_s": 1.5,
    "initial_pose": {"x_m": 0.2, "y_m": 0.0, "theta_rad": 3.0},
    "reference": {"type": "lissajous", "center_m": [0.0, 0.0], "amplitude_m": [0.4, 0.3],
                  "angular_rate_rad_s": [0.6, 1.2], "phase_rad": [0.5, 0.0]}})


@pytest.mark.parametrize("scenario", [
    pytest.param(lambda: _eight(2.0), id="eight"),
    pytest.param(lambda: load_scenario("circle").with_changes(duration_s=1.5), id="circle"),
    pytest.param(lambda: SPLINE, id="spline-to-rest"),
    pytest.param(lambda: LISSAJOUS, id="lissajous-facing-away"),
    pytest.param(lambda: load_scenario("step").with_changes(duration_s=1.0), id="open-loop"),
    pytest.param(lambda: _eight(1.0, integrator="rk4"), id="eight-rk4"),
])
def test_batched_runs_equal_the_per_run_loop_bit_for_bit(scenario):
    sc = scenario()
    assert unsupported_reason(sc) is None
    spec = spec_for(sc, samples=3, seed=4)
    params = [None, *(spec.sample_params(sc.params, k) for k in range(3))]
    for k, got in zip([None, 0, 1, 2], run_batch(sc, params), strict=True):
        assert got is not None
        want = simulate_sample(sc, spec, k)
        for name in ARRAYS:
            assert np.array_equal(getattr(got, name), getattr(want, name), equal_nan=True), \
                (k, name)
        assert got.info["actuator"] == want.info["actuator"] == "plugin"
        assert got.info.get("controller") == want.info.get("controller")
        assert got.physics_timestep_s == want.physics_timestep_s


def test_a_run_that_fails_a_check_leaves_the_batch_and_gets_its_exact_outcome(monkeypatch):
    """With the runaway bound between the runs' peak wheel speeds (their parameters differ),
    some runs diverge in the batch: each is rerun alone and gets the per-run loop's outcome
    and message, the others finish in the batch."""
    sc = _eight(3.0)
    spec = spec_for(sc, samples=4, seed=2)
    params = [None, *(spec.sample_params(sc.params, k) for k in range(4))]
    peaks = [float(np.abs(r.wheel_speed_rad_s).max()) for r in run_batch(sc, params)]
    monkeypatch.setattr(divergence, "RUNAWAY_WHEEL_SPEED_RAD_S", float(np.median(peaks)))
    batched = mc.run_study(sc, samples=4, seed=2, series_rate_hz=None)
    alone = mc.run_study(sc, samples=4, seed=2, series_rate_hz=None, batch=False)
    _same_outcomes(batched, alone)
    assert sum(o.diverged for o in alone.outcomes) >= 1
    assert any(not o.diverged for o in (alone.nominal, *alone.outcomes))


def test_a_run_whose_wheel_slides_leaves_the_batch_and_gets_its_exact_outcome():
    """Full-scale voltage reversals make the wheels slide; the per-run plant then steps those
    periods finely, which a batch cannot: each sliding run is rerun alone and gets the per-run
    loop's result bit for bit."""
    sc = scenario_from_dict({"name": "reversal", "mode": "open_loop", "duration_s": 1.5,
                             "open_loop": {"segments": [
                                 {"until_s": 1.0, "voltage_v": [24.0, 24.0]},
                                 {"until_s": 1.5, "voltage_v": [-24.0, 24.0]}]}})
    spec = spec_for(sc, samples=2, seed=3)
    params = [None, *(spec.sample_params(sc.params, k) for k in range(2))]
    assert all(r is None for r in run_batch(sc, params))      # all slide, all leave
    batched = mc.run_study(sc, samples=2, seed=3, series_rate_hz=50.0)
    alone = mc.run_study(sc, samples=2, seed=3, series_rate_hz=50.0, batch=False)
    _same_outcomes(batched, alone)
    assert simulate_sample(sc, spec, 0).info["fine_periods"] > 0


# ------------------------------------------------------------------ studies

@pytest.fixture(scope="module")
def per_sample():
    return mc.run_study(_eight(2.0), samples=5, seed=7, series_rate_hz=50.0, batch=False)


def test_a_batched_study_equals_the_per_sample_study_bit_for_bit(per_sample):
    sc = _eight(2.0)
    assert sb.units_for(sc, [None, *range(5)], plant=None, workers=1) is not None
    batched = mc.run_study(sc, samples=5, seed=7, series_rate_hz=50.0)
    _same_outcomes(batched, per_sample)
    assert without_wall_clock(batched.summary()) == without_wall_clock(per_sample.summary())
    with mc.process_executor(2) as pool:
        two = mc.run_study(sc, samples=5, seed=7, series_rate_hz=50.0, executor=pool,
                           workers=2)
    _same_outcomes(two, per_sample)


def test_statistics_equal_the_python_layer_study_bit_for_bit(per_sample):
    """The plugin repeats the Python motor layer's arithmetic operation for operation: a
    batched study (plugin) and a per-sample study on the Python layer give every statistic
    equal (measured: all 149 numbers equal; the test allowed 1e-9 relative before)."""
    python = mc.run_study(_eight(2.0, actuator="python"), samples=5, seed=7,
                          series_rate_hz=None)
    batched = mc.run_study(_eight(2.0), samples=5, seed=7, series_rate_hz=None)
    a = _numbers(without_wall_clock(batched.summary()))
    b = _numbers(without_wall_clock(python.summary()))
    assert set(a) == set(b)
    for key, y in b.items():
        x = a[key]
        assert x == y or (math.isnan(x) and math.isnan(y)), (key, x, y)


def _numbers(d, pre: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    items = d.items() if isinstance(d, dict) else enumerate(d) if isinstance(d, list) else ()
    for k, v in items:
        if isinstance(v, (dict, list)):
            out.update(_numbers(v, f"{pre}{k}."))
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[f"{pre}{k}"] = float(v)
    return out


@pytest.mark.parametrize("change, word", [
    ({"plant": "analytic"}, "analytic"),
    ({"actuator": "python"}, "python"),
    ({"sensors": True}, "sensor"),
    ({"controller": "kanayama"}, "kanayama"),
])
def test_what_cannot_be_batched_runs_sample_by_sample(change, word):
    sc = _eight(0.5)
    if "plant" in change:
        sc = sc.with_changes(plant=dataclasses.replace(sc.plant, type=change["plant"]))
    if "actuator" in change:
        sc = sc.with_changes(plant=dataclasses.replace(sc.plant, actuator=change["actuator"]))
    if "sensors" in change:
        sc = load_scenario("eight_realistic").with_changes(duration_s=0.5)
    if "controller" in change:
        sc = sc.with_changes(controller=dataclasses.replace(sc.controller,
                                                            type=change["controller"]))
    why = sb.unsupported_reason(sc)
    assert why is not None and word in why
    assert sb.units_for(sc, [None, 0], plant=None, workers=2) is None
    a = mc.run_study(sc, samples=2, seed=1, series_rate_hz=None)
    b = mc.run_study(sc, samples=2, seed=1, series_rate_hz=None, batch=False)
    _same_outcomes(a, b)


def test_faults_run_sample_by_sample():
    sc = load_scenario("fault_push")
    assert "faults" in (sb.unsupported_reason(sc) or "")


def test_units_share_the_work_and_keep_within_the_memory_budget(monkeypatch):
    sc = _eight(30.0)
    jobs = [None, *range(100)]
    units = sb.plan_units(sc, jobs, workers=2)
    assert len(units) == 2 and sorted(map(len, units)) == [50, 51]
    assert sorted(units[0] + units[1], key=lambda k: -1 if k is None else k) == jobs
    monkeypatch.setattr(sb, "MEMORY_BUDGET_BYTES", 20 * 2**20)    # ~11 runs of 30 s
    units = sb.plan_units(sc, jobs, workers=2)
    assert len(units) % 2 == 0 and max(map(len, units)) <= 11
    assert sb.plan_units(sc, [3], workers=4) == [(3,)]


# ------------------------------------------------------------------ journal, resume, workers

def _interrupt_second(real, calls, *args, **kwargs):
    calls.append(1)
    if len(calls) == 2:
        raise KeyboardInterrupt
    return real(*args, **kwargs)


def test_an_interrupted_batched_study_keeps_its_finished_units_and_resumes(
        per_sample, tmp_path, monkeypatch):
    sc = _eight(2.0)
    monkeypatch.setattr(sb, "MEMORY_BUDGET_BYTES", 2 * 1001 * 15 * 8)    # units of 2 runs
    path = tmp_path / "study.samples.jsonl"
    calls: list[int] = []
    monkeypatch.setattr(mc, "run_unit", functools.partial(_interrupt_second, sb.run_unit, calls))
    with pytest.raises(mc.StudyInterrupted) as got:
        mc.run_study(sc, samples=5, seed=7, series_rate_hz=50.0, journal=path)
    assert got.value.finished == 2                # the first unit's two runs are kept
    monkeypatch.undo()
    resumed = mc.run_study(sc, samples=5, seed=7, series_rate_hz=50.0, journal=path,
                           resume=True)
    _same_outcomes(resumed, per_sample)


def _die_in_unit(flag_dir: str, victim, real, scenario, spec, jobs, **kwargs):
    """Kill this worker the first time it runs the unit holding ``victim``."""
    flag = Path(flag_dir) / "died"
    if victim in jobs and not flag.exists():
        flag.write_text("1")
        os.kill(os.getpid(), signal.SIGKILL)
    return real(scenario, spec, jobs, **kwargs)


def test_a_worker_killed_in_a_batched_unit_is_replaced_and_the_unit_rerun(
        per_sample, tmp_path, monkeypatch):
    sc = _eight(2.0)
    monkeypatch.setattr(mc, "run_unit",
                        functools.partial(_die_in_unit, str(tmp_path), 3, sb.run_unit))
    with mc.process_executor(2) as pool:
        study = mc.run_study(sc, samples=5, seed=7, series_rate_hz=50.0, executor=pool,
                             workers=2)
        assert pool.replacements == 1
    _same_outcomes(study, per_sample)
    assert not any(o.failed for o in study.outcomes)


def test_cli_no_batch_gives_the_same_json(tmp_path):
    from ddwmr_twin.cli.main import main

    common = ["eight", "--duration", "1", "--samples", "3", "--seed", "2", "--no-progress",
              "--quiet"]
    assert main([*common, "--json", str(tmp_path / "a.json")]) == 0
    assert main([*common, "--no-batch", "--json", str(tmp_path / "b.json")]) == 0
    a = json.loads((tmp_path / "a.json").read_text())
    b = json.loads((tmp_path / "b.json").read_text())
    assert without_wall_clock(a) == without_wall_clock(b)
    assert math.isfinite(a["rrmse_percent"]["x"]["max"])
