"""Long runs stay stable with bounded errors and memory, and repeat bit for bit.

The full hour on the MuJoCo twin is ``benchmarks/long_run.py`` (about 3 minutes a run); here
ten minutes on the analytic plant and two on the twin, with the realistic sensor chain.
"""

from __future__ import annotations

import math
import tracemalloc

import numpy as np

from ddwmr_twin import load_scenario, run
from ddwmr_twin.sim.sensors import REALISTIC

ARRAYS = ("x_m", "y_m", "theta_rad", "nu_m_s", "omega_rad_s", "voltage_v", "current_a",
          "wheel_speed_rad_s")


def _eight(duration_s: float):
    sc = load_scenario("eight").with_changes(duration_s=duration_s)
    return sc.with_changes(extra={**sc.extra, "sensors": REALISTIC})


def _errors(res, start_s: float = 5.0):
    t = res.time_s
    ep = np.hypot(res.x_m - res.x_ref_m, res.y_m - res.y_ref_m)
    et = np.abs(np.remainder(res.theta_rad - res.theta_ref_rad + math.pi, 2 * math.pi)
                - math.pi)
    return t, ep, et, t >= start_s


def test_ten_minutes_stable_bounded_and_repeatable():
    sc = _eight(600.0)
    a = run(sc, plant="analytic")
    b = run(sc, plant="analytic")
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    t, ep, et, ss = _errors(a)
    assert ep[ss].max() < 5e-3 and et[ss].max() < 0.1
    early = ss & (t < 65.0)
    late = t >= t[-1] - 60.0
    assert ep[late].max() < 1.5 * ep[early].max()          # no drift
    assert abs(a.theta_rad[-1] - a.theta_ref_rad[-1]) < 0.1  # unwrapped heading: no lost turns


def test_two_minutes_on_the_twin():
    res = run(_eight(120.0))
    _, ep, et, ss = _errors(res)
    assert ep[ss].max() < 5e-3 and et[ss].max() < 0.1
    assert np.all(np.isfinite(res.voltage_v))


def _traced_peak(duration_s: float) -> tuple[int, int]:
    tracemalloc.start()
    try:
        res = run(_eight(duration_s), plant="analytic")
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    arrays = sum(v.nbytes for v in vars(res).values() if isinstance(v, np.ndarray))
    arrays += sum(v.nbytes for v in res.info["measured"].values())
    return peak, arrays


def test_memory_grows_like_the_arrays():
    """Traced peak memory grows with the run like its result arrays (NumPy blocks), not like
    a Python tuple per control tick (≈ 5× the arrays)."""
    run(_eight(1.0), plant="analytic")               # one-time allocations (caches, imports)
    p1, a1 = _traced_peak(20.0)
    p2, a2 = _traced_peak(40.0)
    assert p2 - p1 < 2.0 * (a2 - a1), ((p2 - p1) / 2**20, (a2 - a1) / 2**20)
