"""The batched fast path of studies: the vectorised controller equals the scalar one bit for
bit, and a batched study equals the per-sample study (same outcomes, same statistics)."""

from __future__ import annotations

import concurrent.futures as cf
import copy
import dataclasses
import math

import numpy as np
import pytest

from ddwmr_twin.controllers.batched import BatchedController
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict
from ddwmr_twin.studies import batched
from ddwmr_twin.studies import runner as mc


def _spline_at_rest() -> dict:
    return {"type": "spline", "times_s": [0.0, 0.4], "waypoints_m": [[0.0, 0.0],
                                                                    [0.002, 0.001]]}


@pytest.mark.parametrize(("feedback", "reverse", "ref"), [
    ("model", False, "eight"), ("measured", True, "eight"), ("command", False, "circle"),
    ("model", False, "spline")])
def test_batched_controller_equals_scalar_bit_for_bit(feedback: str, reverse: bool,
                                                      ref: str) -> None:
    """Random readings, drawn so that every branch occurs: saturation (large currents and
    speeds), turning on the spot (robot behind the reference), the stop near a reference at
    rest (the spline), the 1/ν regularisation near rest."""
    if ref == "spline":
        sc = scenario_from_dict({"mode": "tracking", "duration_s": 1.0,
                                 "reference": _spline_at_rest()})
    else:
        sc = load_scenario(ref)
    cfg = ControllerConfig(velocity_feedback=feedback, allow_reverse=reverse)
    proto = CascadedController(PAPER_PARAMS, sc.reference, cfg)
    n = 48
    rng = np.random.default_rng(7)
    scalars = [copy.deepcopy(proto) for _ in range(n)]
    for c in scalars:
        c.reset()
    vec = BatchedController(proto, n)
    saturated = turned = stopped = 0
    for k in range(120):
        t = 0.002 * k * (3 if ref != "spline" else 1) + (0.5 if ref == "spline" else 0.0)
        scale = rng.choice([1e-3, 0.05, 1.0, 30.0], size=n)
        x = sc.reference.sample(t)[0] + rng.normal(0, 1, n) * scale
        y = sc.reference.sample(t)[1] + rng.normal(0, 1, n) * scale
        th = rng.uniform(-7, 7, n)
        ws = rng.normal(0, 5, (n, 2)) * scale[:, None]
        cur = rng.normal(0, 3, (n, 2)) * scale[:, None]
        ur, ul = vec.update(t, x, y, th, ws[:, 0], ws[:, 1], cur[:, 0], cur[:, 1])
        for j, c in enumerate(scalars):
            r = Reading(float(x[j]), float(y[j]), float(th[j]), float(ws[j, 0]),
                        float(ws[j, 1]), float(cur[j, 0]), float(cur[j, 1]))
            u = c.update(t, r)
            assert (u[0], u[1]) == (ur[j], ul[j]), (k, j)
            assert (c.nu_ref, c.omega_ref) == (vec.nu_ref[j], vec.omega_ref[j]), (k, j)
            saturated += c.inner.saturated
            turned += abs(c.omega_ref) == cfg.omega_max_rad_s
            stopped += c.omega_ref == 0.0
    assert saturated > 0 and turned > 0
    assert stopped > 0 or ref != "spline"        # the stop at a reference at rest


def _per_sample(sc, spec):
    """The reference: the per-sample path (a thread pool is not batched)."""
    with cf.ThreadPoolExecutor(max_workers=1) as pool:
        return mc.run_study(sc, spec=spec, executor=pool, series_rate_hz=50.0)


def _same_outcomes(a, b) -> None:
    for oa, ob in zip((a.nominal, *a.outcomes), (b.nominal, *b.outcomes), strict=True):
        assert (oa.index, oa.stable, oa.diverged, oa.error) == \
            (ob.index, ob.stable, ob.diverged, ob.error)
        assert oa.metrics == ob.metrics
        if oa.series is not None or ob.series is not None:
            for f in ("time_s", "x_m", "y_m", "theta_rad", "nu_m_s", "omega_rad_s",
                      "voltage_v"):
                np.testing.assert_array_equal(getattr(oa.series, f), getattr(ob.series, f))


def _numbers(d, out=None, pre=""):
    out = {} if out is None else out
    for k, v in d.items():
        if isinstance(v, dict):
            _numbers(v, out, f"{pre}{k}.")
        elif isinstance(v, float):
            out[pre + k] = v
    return out


def _same_statistics(a, b, rel: float = 1e-9) -> None:
    sa, sb = _numbers(a.summary(per_sample=False)), _numbers(b.summary(per_sample=False))
    sa.pop("wall_time_s")
    sb.pop("wall_time_s")
    assert sa.keys() == sb.keys()
    for k in sa:
        assert math.isclose(sa[k], sb[k], rel_tol=rel, abs_tol=1e-300) or \
            (math.isnan(sa[k]) and math.isnan(sb[k])), k


@pytest.mark.parametrize("name", ["eight", "step"])
def test_batched_study_equals_the_per_sample_study(name: str) -> None:
    sc = load_scenario(name)
    sc = sc.with_changes(duration_s=min(sc.duration_s, 3.0))
    spec = UncertaintySpec(samples=5, seed=3, spread=0.1)
    assert batched.unsupported_reason(sc) is None
    fast = mc.run_study(sc, spec=spec, series_rate_hz=50.0)
    ref = _per_sample(sc, spec)
    _same_outcomes(fast, ref)
    _same_statistics(fast, ref)


def test_threads_processes_and_chunks_do_not_change_a_batched_study(monkeypatch) -> None:
    sc = load_scenario("eight").with_changes(duration_s=1.0)
    spec = UncertaintySpec(samples=5, seed=4, spread=0.1)
    one = mc.run_study(sc, spec=spec)                            # one batch, this thread
    nominal, outcomes = batched.run_batched(sc, spec, series_rate_hz=50.0, threads=2)
    threads = dataclasses.replace(one, nominal=nominal, outcomes=outcomes)
    with mc.process_executor(2) as pool:                         # a batch per process
        procs = mc.run_study(sc, spec=spec, executor=pool, workers=2)
    ticks = round(sc.duration_s * sc.controller.rate_hz) + 1
    monkeypatch.setattr(batched, "MEMORY_BUDGET_BYTES", 2 * ticks * 13 * 8)  # chunks of 2
    chunked = mc.run_study(sc, spec=spec)
    for other in (threads, procs, chunked):
        _same_outcomes(one, other)


def test_diverging_samples_leave_the_batch_with_their_exact_outcome(monkeypatch) -> None:
    """A runaway limit between the samples' peak wheel speeds makes some diverge: in the batch
    they are detected and rerun alone, so outcome and message equal the per-sample study's."""
    sc = load_scenario("eight").with_changes(duration_s=1.0)
    spec = UncertaintySpec(samples=8, seed=5, spread=0.1)
    runs = [loop.run(sc, params=spec.sample_params(sc.params, k)) for k in range(8)]
    speed = sorted(float(np.max(np.abs(r.wheel_speed_rad_s))) for r in runs)
    limit = 0.5 * (speed[3] + speed[4])              # half the samples exceed it
    monkeypatch.setattr(loop, "RUNAWAY_WHEEL_SPEED_RAD_S", limit)
    fast = mc.run_study(sc, spec=spec, series_rate_hz=50.0)
    ref = _per_sample(sc, spec)
    _same_outcomes(fast, ref)
    diverged = [o for o in fast.outcomes if o.diverged]
    assert 0 < len(diverged) < 8
    assert all("runaway" in o.error for o in diverged)


@pytest.mark.parametrize(("change", "word"), [
    ({"plant": "analytic"}, "analytic"), ({"actuator": "python"}, "python"),
    ({"sensors": "realistic"}, "sensor"), ({"faults": True}, "faults")])
def test_what_the_batched_path_does_not_take(change: dict, word: str) -> None:
    if "sensors" in change or "faults" in change:
        table = {"mode": "tracking", "duration_s": 1.0,
                 "reference": {"type": "circle", "center_m": [0, 0], "radius_m": 0.5,
                               "period_s": 10.0}}
        if "sensors" in change:
            table["sensors"] = {"mode": "realistic"}
        else:
            table["faults"] = [{"type": "push", "time_s": 0.5, "force_n": [10.0, 0.0],
                                "duration_s": 0.1}]
        sc = scenario_from_dict(table)
        assert word in batched.unsupported_reason(sc)
        return
    sc = load_scenario("eight")
    if "plant" in change:
        assert word in batched.unsupported_reason(sc, change["plant"])
    else:
        sc = sc.with_changes(plant=dataclasses.replace(sc.plant, actuator=change["actuator"]))
        assert word in batched.unsupported_reason(sc)
