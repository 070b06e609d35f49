"""The batched controller and drive limits (``controllers/batched*.py``) are hand-vectorised
copies of the scalar ones; these differential tests hold them equal, bit for bit, over random
robots, settings, references and states, and count that every branch of the scalar law was
reached while they were compared (so a branch the copies could drift apart in is exercised):

- outer loop: tracking, holding a resting reference, a command behind a robot at rest (turn
  on the spot, or wait for the reference), the speed clip at ±speed_max, reversing;
- drive limits: the quick path and the scaled one (traction, supply, caps);
- inner loop: inside the supply and saturated (anti-windup).

What stays hand-mirrored: ``BatchedCascaded._outer``/``update`` and ``BatchedDriveLimits``
repeat the scalar arithmetic elementwise (NumPy ``where`` over the scalar branches, Python's
own ``math`` per element), because a study needs every robot's voltage bit-equal to the
per-run loop's; these tests are what keeps them so.
"""

from __future__ import annotations

import copy
import inspect
import math
import sys
from collections import Counter

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ddwmr_twin.calibration.trials import drawn_robot
from ddwmr_twin.controllers.batched import BatchedCascaded
from ddwmr_twin.controllers.batched_limits import BatchedDriveLimits
from ddwmr_twin.controllers.cascaded import CascadedController, InnerLoop, OuterLoop
from ddwmr_twin.controllers.config import ControllerConfig
from ddwmr_twin.controllers.limits import DriveLimits
from ddwmr_twin.model.reading import Reading
from ddwmr_twin.model.references import WaypointSpline, circle, eight

BRANCHES = {
    # branch -> (function, a line of its body, as in the source)
    "holding": (OuterLoop.update, "w_des = self._k_align * err"),
    "behind, turn": (OuterLoop.update,
                     "w_des = self._wmax if a_normal >= 0.0 else -self._wmax"),
    "behind, wait": (OuterLoop.update, "w_des = 0.0"),
    "tracking": (OuterLoop.update, "w_des = a_normal / den"),
    "limits scaled": (DriveLimits.bound, "a = self.scale(a, 0.0, nu, omega) * a"),
    "limits quick": (DriveLimits.bound, "return a, alpha"),
    "saturated": (InnerLoop.update, "self.saturated = True"),
    "inside supply": (InnerLoop.update, "self.saturated = False"),
}


def _line_of(func, text: str) -> tuple[object, int]:
    lines, first = inspect.getsourcelines(func)
    hits = [first + i for i, ln in enumerate(lines) if ln.strip() == text]
    assert len(hits) == 1, (func.__qualname__, text, hits)
    return func.__code__, hits[0]


class BranchCounter:
    """Counts, with ``sys.settrace``, how often the marker line of each of :data:`BRANCHES`
    runs in the scalar code."""

    def __init__(self) -> None:
        self.where = {name: _line_of(f, text) for name, (f, text) in BRANCHES.items()}
        self._codes = {code for code, _ in self.where.values()}
        self._lines: Counter = Counter()

    def _local(self, frame, event, arg):
        if event == "line":
            self._lines[(frame.f_code, frame.f_lineno)] += 1
        return self._local

    def _global(self, frame, event, arg):
        return self._local if frame.f_code in self._codes else None

    def __enter__(self) -> BranchCounter:
        self._previous = sys.gettrace()
        sys.settrace(self._global)
        return self

    def __exit__(self, *exc) -> None:
        sys.settrace(self._previous)

    def counts(self) -> dict[str, int]:
        return {name: self._lines[w] for name, w in self.where.items()}


class Pausing:
    """``ref``, at rest between ``t0`` and ``t1`` [s] (the holding branch)."""

    def __init__(self, ref, t0: float, t1: float) -> None:
        self.ref, self.t0, self.t1 = ref, t0, t1

    def sample(self, t: float):
        if self.t0 < t < self.t1:
            return (*self.ref.sample(self.t0)[:2], 0.0, 0.0, 0.0, 0.0)
        return self.ref.sample(t)


def _reference(kind: int):
    if kind == 0:
        return Pausing(eight(), 0.02, 0.06)
    if kind == 1:
        return circle(radius_m=0.4, period_s=6.0)
    return WaypointSpline(np.array([0.0, 0.04, 0.1]),
                          np.array([[0.0, 0.0], [0.05, 0.02], [0.06, 0.03]]))


def _config(rng: np.random.Generator) -> ControllerConfig:
    reverse = bool(rng.random() < 0.4)
    return ControllerConfig(
        velocity_feedback=str(rng.choice(["model", "command", "measured"])),
        allow_reverse=reverse,
        stop_radius_m=float(rng.choice([0.005, 0.05, 0.3])),
        speed_max_m_s=float(rng.choice([0.05, 0.3, 1.2])),
        accel_max_m_s2=None if rng.random() < 0.5 else float(rng.uniform(0.2, 3.0)),
        inner_design=str(rng.choice(["place", "lqr"])))


def _readings(rng: np.random.Generator, n: int, ref, t: float) -> list[Reading]:
    rx, ry = ref.sample(t)[:2]
    out = []
    for _ in range(n):
        spread = float(rng.choice([0.002, 0.05, 0.6]))
        out.append(Reading(rx + spread * rng.standard_normal(),
                           ry + spread * rng.standard_normal(),
                           float(rng.uniform(-7.0, 7.0)), float(rng.uniform(-30.0, 30.0)),
                           float(rng.uniform(-30.0, 30.0)), float(rng.uniform(-4.0, 4.0)),
                           float(rng.uniform(-4.0, 4.0))))
    return out


def _compare(seed: int, *, n: int = 12, ticks: int = 40) -> dict[str, int]:
    """One random robot, settings and reference; ``n`` robots with random readings for
    ``ticks`` periods; the batched controller equal to ``n`` scalar ones. Returns the values
    the branch counters cannot see (speed clip, reversing)."""
    rng = np.random.default_rng(seed)
    params = drawn_robot(seed, spread=0.3)
    cfg = _config(rng)
    ref = _reference(int(rng.integers(0, 3)))
    first = CascadedController(params, ref, cfg)       # one design, n copies of its state
    scalars = [first, *(copy.deepcopy(first) for _ in range(n - 1))]
    batched = BatchedCascaded(scalars[0], n)
    seen = Counter()
    for k in range(ticks):
        t = k * cfg.period_s
        readings = _readings(rng, n, ref, t)
        want = [c.update(t, r) for c, r in zip(scalars, readings, strict=True)]
        cols = [np.array(v) for v in zip(*readings, strict=True)]
        u_r, u_l = batched.update(t, *cols)
        assert u_r.tolist() == [u[0] for u in want], (seed, k)
        assert u_l.tolist() == [u[1] for u in want], (seed, k)
        assert batched.nu_ref.tolist() == [c.nu_ref for c in scalars], (seed, k)
        assert batched.omega_ref.tolist() == [c.omega_ref for c in scalars], (seed, k)
        vmax = cfg.speed_max_m_s
        seen["speed clip"] += sum(abs(c.outer.nu) == vmax for c in scalars)
        seen["reversing"] += sum(c.outer.nu < 0.0 for c in scalars)
    return seen


def test_batched_controller_equals_the_scalar_one_and_every_branch_is_reached():
    with BranchCounter() as counter:
        seen = Counter()
        for seed in range(10):
            seen.update(_compare(seed))
    counts = {**counter.counts(), **seen}
    missing = sorted(name for name, c in counts.items() if c == 0)
    assert missing == [], counts


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(min_value=0, max_value=2**31 - 1))
def test_batched_controller_equals_the_scalar_one_on_random_robots(seed):
    _compare(seed, n=6, ticks=20)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(min_value=0, max_value=2**31 - 1),
       vf=st.floats(min_value=0.2, max_value=1.0), tf=st.floats(min_value=0.1, max_value=1.0),
       cap=st.one_of(st.none(), st.floats(min_value=0.1, max_value=20.0)))
def test_batched_drive_limits_equal_the_scalar_ones_on_random_robots(seed, vf, tf, cap):
    rng = np.random.default_rng(seed)
    lim = DriveLimits(drawn_robot(seed, spread=0.3), traction_fraction=tf, voltage_fraction=vf,
                      accel_max_m_s2=cap, yaw_accel_max_rad_s2=None if cap is None else 10 * cap)
    top = lim.top_speed_m_s
    n = 64
    a, al = rng.normal(0, 6, n), rng.normal(0, 60, n)
    nu, om = rng.uniform(-1.2 * top, 1.2 * top, n), rng.uniform(-6, 6, n)
    a[:4], al[:4] = 0.0, 0.0                         # zero requests, and one NaN
    a[4] = math.nan
    got_a, got_al = BatchedDriveLimits(lim).bound(a, al, nu, om)
    want = [lim.bound(*v) for v in zip(a.tolist(), al.tolist(), nu.tolist(), om.tolist(),
                                       strict=True)]
    np.testing.assert_array_equal(got_a, [w[0] for w in want])
    np.testing.assert_array_equal(got_al, [w[1] for w in want])
