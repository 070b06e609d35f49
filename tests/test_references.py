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


# ------------------------------------------------------------------ found by mutation testing
# (benchmarks/mutation.py model --files references.py): each test below kills mutants that
# survived the tests above; docs/testing.md lists the equivalent ones.

def _nearest_heading_oracle(dx: np.ndarray, dy: np.ndarray, eps: float) -> np.ndarray:
    """Brute force: each sample takes the heading of the nearest moving sample (speed above
    ``eps``; a tie goes to the later one), unwrapped."""
    moving = [i for i in range(dx.size) if math.hypot(dx[i], dy[i]) > eps]
    use = [min(moving, key=lambda j: (abs(j - i), -j)) for i in range(dx.size)]
    return np.unwrap(np.arctan2(dy[use], dx[use]))


def test_heading_at_rest_takes_the_nearest_moving_sample_later_on_a_tie():
    rng = np.random.default_rng(8)
    for _ in range(200):
        n = int(rng.integers(1, 14))
        rest = rng.random(n) < 0.6
        dx, dy = rng.standard_normal(n), rng.standard_normal(n)
        dx[rest], dy[rest] = 0.0, 0.0
        if rest.all():
            continue
        np.testing.assert_array_equal(heading_of(dx, dy), _nearest_heading_oracle(dx, dy, 1e-9))


def test_a_speed_of_exactly_speed_eps_is_at_rest():
    eps = 1e-9
    # sample 1 points backwards at exactly eps: at rest, it takes sample 2's heading (0)
    th = heading_of(np.array([0.0, -eps, 1.0, 0.0]), np.array([0.0, 0.0, 0.0, 1.0]),
                    speed_eps=eps)
    np.testing.assert_allclose(th, [0.0, 0.0, 0.0, np.pi / 2], atol=0)


def test_a_series_that_never_moves_has_heading_zero_as_floats():
    th = heading_of([0, 0, 0], [0, 0, 0])
    assert th.dtype == float and th.shape == (3,) and not th.any()


@pytest.mark.parametrize("value", [True, "1", math.nan, math.inf, None])
def test_circle_refuses_a_radius_that_is_not_a_finite_number(value):
    with pytest.raises(ScenarioError,
                       match=r"^reference radius_m must be a finite number, got "):
        circle(radius_m=value)


@pytest.mark.parametrize("kwargs", [{"radius_m": 0.0}, {"radius_m": -1.0}, {"period_s": 0.0},
                                    {"period_s": -2.0}])
def test_circle_refuses_a_radius_or_period_not_above_zero(kwargs):
    with pytest.raises(ScenarioError, match=r"^circle radius_m and period_s must be > 0, got "):
        circle(**kwargs)


def test_circle_and_eight_accept_a_short_period_and_name_a_bad_one():
    assert circle(period_s=0.5).angular_rate_rad_s == (4 * math.pi, 4 * math.pi)
    assert eight(period_s=0.5).angular_rate_rad_s == (4 * math.pi, 8 * math.pi)
    with pytest.raises(ScenarioError, match=r"^reference period_s must be a finite number"):
        circle(period_s=math.nan)
    with pytest.raises(ScenarioError, match=r"^reference period_s must be a finite number"):
        eight(period_s="30")
    with pytest.raises(ScenarioError, match=r"^eight period_s must be > 0, got 0"):
        eight(period_s=0.0)


def test_clockwise_circle_is_the_mirror_of_eq_24():
    ref = circle(clockwise=True, period_s=30.0)
    t = np.linspace(0, 30, 7)
    x, y, *_ = ref.evaluate(t)
    np.testing.assert_allclose(x, 0.5 + 0.7 * np.cos(2 * np.pi * t / 30), atol=1e-12)
    np.testing.assert_allclose(y, 0.3 - 0.7 * np.sin(2 * np.pi * t / 30), atol=1e-12)


@pytest.mark.parametrize("field, value, word", [
    ("amplitude_m", (0.1, 0.2, 0.3), "pair"), ("center_m", 1.0, "pair"),
    ("phase_rad", (0.0, math.nan), "finite")])
def test_lissajous_refuses_a_field_that_is_not_a_pair_of_finite_numbers(field, value, word):
    kwargs = {"center_m": (0.0, 0.0), "amplitude_m": (1.0, 1.0),
              "angular_rate_rad_s": (1.0, 1.0), field: value}
    with pytest.raises(ScenarioError, match=rf"^reference {field} must be a {word}"):
        Lissajous(**kwargs)


def test_spline_holds_its_end_waypoints_at_rest_before_at_and_after_its_times():
    times = np.array([1.0, 2.0, 5.0])
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 2.0]])
    ref = WaypointSpline(times, pts)
    for t, p in ((0.0, pts[0]), (1.0, pts[0]), (5.0, pts[-1]), (7.0, pts[-1])):
        assert tuple(ref.sample(t)) == (p[0], p[1], 0.0, 0.0, 0.0, 0.0), t
    # evaluate agrees with sample everywhere, the ends and the knots included
    t = np.array([0.0, 1.0, 1.5, 2.0, 3.3, 5.0, 6.0])
    arrays = ref.evaluate(t)
    for i, ti in enumerate(t):
        assert tuple(float(a[i]) for a in arrays) == pytest.approx(tuple(ref.sample(ti)),
                                                                   abs=1e-15), ti


def test_spline_accepts_waypoints_less_than_a_second_apart_and_names_bad_ones():
    ref = WaypointSpline(np.array([0.0, 0.25, 0.5]), np.array([[0.0, 0.0], [0.1, 0.0],
                                                                [0.2, 0.1]]))
    assert ref.sample(0.25).x == pytest.approx(0.1, abs=1e-15)
    with pytest.raises(ScenarioError, match=r"^spline waypoint times must be strictly "
                                            r"increasing$"):
        WaypointSpline(np.array([0.0, 0.0]), np.zeros((2, 2)))
    with pytest.raises(ScenarioError, match=r"^spline times and waypoints must be finite "
                                            r"numbers$"):
        WaypointSpline(np.array([0.0, 1.0]), np.array([[0.0, 0.0], [math.inf, 0.0]]))


def test_spline_keeps_integer_waypoints_as_floats():
    ref = WaypointSpline([0, 1, 3], [[0, 0], [1, 0], [2, 1]])
    assert ref.times_s.dtype == float and ref.points_m.dtype == float
    assert ref.sample(3).x == 2.0 and isinstance(ref.sample(3).x, float)
