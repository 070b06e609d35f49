"""References: analytic derivatives against central finite differences."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddwmr_twin.errors import ScenarioError
from ddwmr_twin.model.references import Lissajous, WaypointSpline, circle, eight, heading_of

H = 1e-5  # finite-difference step [s]; central-difference error ~ H² · |d³x/dt³| ≈ 1e-10


def _fd_check(ref, times):
    for t in times:
        s = ref.sample(t)
        p_plus, p_minus = ref.sample(t + H), ref.sample(t - H)
        # first derivative of position, and of velocity, by central differences
        np.testing.assert_allclose([s.dx, s.dy], [(p_plus.x - p_minus.x) / (2 * H),
                                                  (p_plus.y - p_minus.y) / (2 * H)], atol=1e-7)
        np.testing.assert_allclose([s.ddx, s.ddy], [(p_plus.dx - p_minus.dx) / (2 * H),
                                                    (p_plus.dy - p_minus.dy) / (2 * H)],
                                   atol=1e-6)


def test_circle_matches_eq_24_and_derivatives():
    ref = circle()
    t = np.linspace(0, 30, 7)
    x, y, *_ = ref.evaluate(t)
    np.testing.assert_allclose(x, 0.5 + 0.7 * np.cos(2 * np.pi * t / 30), atol=1e-12)
    np.testing.assert_allclose(y, 0.3 + 0.7 * np.sin(2 * np.pi * t / 30), atol=1e-12)
    _fd_check(ref, [0.1, 3.3, 17.0, 29.9])


def test_eight_matches_eq_26_and_derivatives():
    ref = eight()
    t = np.linspace(0, 30, 7)
    x, y, *_ = ref.evaluate(t)
    np.testing.assert_allclose(x, 0.5 + 0.7 * np.sin(2 * np.pi * t / 30), atol=1e-12)
    np.testing.assert_allclose(y, 0.3 + 0.7 * np.sin(4 * np.pi * t / 30), atol=1e-12)
    _fd_check(ref, [0.1, 7.5, 15.2, 29.0])


def test_lissajous_sample_equals_evaluate():
    ref = Lissajous(center_m=(1.0, -2.0), amplitude_m=(0.3, 0.5), angular_rate_rad_s=(0.4, 1.2),
                    phase_rad=(0.2, -1.0))
    t = np.array([0.0, 1.3, 8.8])
    arrays = ref.evaluate(t)
    for i, ti in enumerate(t):
        np.testing.assert_allclose(ref.sample(float(ti)), [a[i] for a in arrays], atol=1e-14)
    _fd_check(ref, [0.5, 4.0])


def test_spline_interpolates_is_c2_and_rests_at_ends():
    times = np.array([0.0, 2.0, 5.0, 9.0])
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 2.0], [0.0, 1.0]])
    ref = WaypointSpline(times, pts)
    for ti, p in zip(times, pts, strict=True):
        s = ref.sample(float(ti) + (1e-12 if ti == 0 else -1e-12))
        np.testing.assert_allclose([s.x, s.y], p, atol=1e-9)
    _fd_check(ref, [0.7, 3.1, 6.6])
    # C²: second derivative continuous across the interior knots
    for k in times[1:-1]:
        a, b = ref.sample(k - 1e-9), ref.sample(k + 1e-9)
        np.testing.assert_allclose([a.ddx, a.ddy], [b.ddx, b.ddy], atol=1e-6)
    s0, s1 = ref.sample(-1.0), ref.sample(20.0)
    assert (s0.dx, s0.dy, s1.dx, s1.dy) == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("times, pts, word", [
    ([0.0], [[0, 0]], "at least 2"),
    ([0.0, 1.0], [[0, 0]], "pairs"),
    ([0.0, 0.0], [[0, 0], [1, 1]], "increasing"),
    ([0.0, math.nan], [[0, 0], [1, 1]], "finite"),
])
def test_spline_rejects_bad_waypoints(times, pts, word):
    with pytest.raises(ScenarioError, match=word):
        WaypointSpline(np.array(times), np.array(pts, dtype=float))


def test_heading_unwraps_and_holds_through_rest():
    t = np.linspace(0, 30, 3001)
    _, _, dx, dy, _, _ = circle().evaluate(t)
    th = heading_of(dx, dy)
    np.testing.assert_allclose(th, np.pi / 2 + 2 * np.pi * t / 30, atol=1e-9)
    held = heading_of(np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(held, [np.pi / 4] * 3)
