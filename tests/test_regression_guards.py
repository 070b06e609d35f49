"""Six one-line changes a review found the suite did not notice, each now caught by a test of
the behaviour it breaks (issue 22):

1. the batched study's supply clip on the commanded voltage (which bounds the wheel speeds);
2. the DC-motor plugin's own supply clip (MuJoCo hands it ``d->ctrl`` unclamped);
3. a 1 % error in the fit's current gain (the torque per ampere, K_t·η_G);
4. ``write_plots`` drawing only the first of several results;
5. the waypoint spline's boundary condition ("clamped": at rest at both ends);
6. the supply bound in the controller's drive limits.

Each test goes through a public entry point and checks a figure derived independently of the
code under test (the linear model's steady voltage, the clamped cubic's closed form, the
per-run loop), so it survives a refactor of the code it guards.
"""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from steady_voltage import steady_voltage

from ddwmr_twin.calibration.fit import fit_log
from ddwmr_twin.calibration.logs import log_from_result
from ddwmr_twin.calibration.trials import drawn_robot, fit_target
from ddwmr_twin.controllers.batched_limits import BatchedDriveLimits
from ddwmr_twin.controllers.limits import DriveLimits
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.model.references import WaypointSpline
from ddwmr_twin.plants.mujoco.model import build_model
from ddwmr_twin.sim import loop
from ddwmr_twin.sim.batch_loop import run_batch, unsupported_reason
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict
from ddwmr_twin.sinks.plots import run as plots_run

# ------------------------------------------------------------------ 1. batched supply clip

RAMP_STEPS, RAMP_TOP_V = 12, 36.0
BEYOND_SUPPLY = {   # a staircase to 1.5 × the paper's 24 V supply, 3 V a step every 50 ms:
    # steps small enough that no wheel slides (a sliding run leaves the batch for the per-run
    # loop's finer steps, issue 23, and would not test the batch's clip)
    "name": "beyond-supply", "mode": "open_loop", "duration_s": 0.6,
    "open_loop": {"segments": [
        {"until_s": round(0.6 * (k + 1) / RAMP_STEPS, 9),
         "voltage_v": [RAMP_TOP_V * (k + 1) / RAMP_STEPS] * 2} for k in range(RAMP_STEPS)]},
}


def test_batched_runs_clip_commands_beyond_each_plants_own_supply():
    """Open-loop commands beyond the supply: every run of a batch applies at most its own
    plant's supply (one plant at 24 V, one at 18 V), exactly as the per-run loop does, bit for
    bit; without the clip the commands would reach 36 V."""
    sc = scenario_from_dict(BEYOND_SUPPLY)
    assert unsupported_reason(sc) is None
    low = dataclasses.replace(sc.params, supply_voltage_v=18.0)
    runs = list(run_batch(sc, [None, low]))
    steps = RAMP_TOP_V * np.arange(1, RAMP_STEPS + 1) / RAMP_STEPS
    for got, p in zip(runs, [sc.params, low], strict=True):
        assert got is not None                   # it ran in the batch (no wheel slid)
        want = loop.run(sc, params=p)
        for name in ("voltage_v", "wheel_speed_rad_s", "current_a", "x_m", "theta_rad"):
            assert np.array_equal(getattr(got, name), getattr(want, name)), name
        u = got.voltage_v[:-1]               # the last row holds no command
        supply = p.supply_voltage_v
        assert np.abs(u).max() == supply        # clipped at the supply, and reached it
        assert np.mean(u == supply) > 0.25       # 36 V > 24 V from the 9th step of 12 on
        below = u[u < supply]                    # the steps under the supply pass as given
        assert np.all(np.isin(below, steps[steps < supply]))
    # the lower supply gives slower wheels: the clip acts per run, not at the nominal supply
    assert (np.abs(runs[1].wheel_speed_rad_s).max()
            < 0.9 * np.abs(runs[0].wheel_speed_rad_s).max())


# ------------------------------------------------------------------ 2. the plugin's own clip

def _drive_plugin(params: RobotParams, ctrl: tuple[float, float], steps: int) -> np.ndarray:
    m = build_model(params)
    assert m.nplugin == 2
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    d.ctrl[:] = ctrl
    out = []
    for _ in range(steps):
        mujoco.mj_step(m, d)
        out.append(np.concatenate([d.qpos, d.qvel, d.plugin_state]))
    return np.array(out)


def test_plugin_clips_a_raw_ctrl_beyond_the_supply_to_the_supply():
    """MuJoCo passes ``d->ctrl`` to the plugin as written (``ctrlrange`` clamps only its own
    actuator forces): a ctrl of 3× the supply written straight into MjData (a viewer slider,
    a user's rollout) gives the very trajectory of a ctrl at the supply, bit for bit."""
    u = PAPER_PARAMS.supply_voltage_v
    beyond = _drive_plugin(PAPER_PARAMS, (3.0 * u, -3.0 * u), 400)
    at = _drive_plugin(PAPER_PARAMS, (u, -u), 400)
    assert np.array_equal(beyond, at)
    # and the clip is the supply, not something below it: 90 % of it is another trajectory
    below = _drive_plugin(PAPER_PARAMS, (0.9 * u, -0.9 * u), 400)
    assert not np.allclose(below, at)


# ------------------------------------------------------------------ 3. the fit's current gain

NOISELESS_REL = 1.5e-5
"""A noiseless 4 s log of the analytic plant: the worst parameter comes back within 5.2e-6
relative (measured on seeds 1 and 2: K_t·η_G and B_m·η_G of the left side; the rest below
3e-6), the residual of the ZOH model against the analytic plant's integration. 1.5e-5 is 3×
that; a 1 % error anywhere in the chain is 2000× it."""


def test_noiseless_log_recovers_every_parameter_and_the_current_gain_to_1_5e_5():
    truth = drawn_robot(1, spread=0.2)
    sc = scenario_from_dict({**_excitation_dict(), "duration_s": 4.0,
                             "plant": {"type": "analytic"}}, name="excitation")
    f = fit_log(log_from_result(loop.run(sc, params=truth)))
    assert f.free, "the fit fitted nothing"
    for n in f.free:
        want = fit_target(truth, n)
        assert abs(f.estimate[n] / want - 1.0) <= NOISELESS_REL, (n, f.estimate[n], want)
    combos = {c["name"]: c["value"] for c in f.combinations}
    for side in ("right", "left"):      # the current gain: torque per ampere, K_t·η_G
        d = truth.side(side)
        got = combos[f"{side}.torque_constant_nm_per_a · {side}.gear_efficiency"]
        assert got == pytest.approx(d.torque_constant_nm_per_a * d.gear_efficiency,
                                    rel=NOISELESS_REL)


def _excitation_dict() -> dict:
    import tomllib

    from ddwmr_twin.io.resources import scenario_dir

    return tomllib.loads((scenario_dir() / "excitation.toml").read_text())


# ------------------------------------------------------------------ 4. plots of every result

def test_write_plots_draws_every_result_in_every_figure(tmp_path, monkeypatch):
    """Two plants overlaid: each figure holds each result's own series (a line whose data
    are that result's arrays), not only the first result's."""
    drawn = []
    real = plots_run.save_png

    def spy(fig, path, *, dpi):
        drawn.append((path.name, fig))
        return real(fig, path, dpi=dpi)

    monkeypatch.setattr(plots_run, "save_png", spy)
    sc = load_scenario("circle").with_changes(duration_s=1.0)
    a = loop.run(sc, plant="analytic")
    b = loop.run(sc, plant="analytic",
                 params=PAPER_PARAMS.with_overrides({"right": {"resistance_ohm": 1.5}}))
    assert not np.array_equal(a.x_m, b.x_m)
    paths = plots_run.write_plots([a, b], tmp_path)
    assert [p.name for p in paths] == [name for name, _ in drawn]

    def series(r) -> dict[str, list[tuple[np.ndarray, np.ndarray]]]:
        """(x data, y data) of the lines each figure must hold for result ``r``."""
        t = r.time_s
        return {"trajectory": [(r.x_m, r.y_m)],
                "pose": [(t, r.x_m), (t, r.y_m), (t, r.theta_rad)],
                "tracking_errors": [(t, r.x_ref_m - r.x_m), (t, r.y_ref_m - r.y_m),
                                    (t, r.theta_ref_rad - r.theta_rad)],
                "voltages": [(t, r.voltage_v[:, 0]), (t, r.voltage_v[:, 1])],
                "velocities": [(t, r.nu_m_s), (t, r.omega_rad_s)]}

    def same(line, xy: tuple[np.ndarray, np.ndarray]) -> bool:
        got = (np.asarray(line.get_xdata(), dtype=float),
               np.asarray(line.get_ydata(), dtype=float))
        return all(g.shape == w.shape and np.array_equal(g, w)
                   for g, w in zip(got, xy, strict=True))

    for name, fig in drawn:
        kind = name.removeprefix("circle_").removesuffix(".png")
        lines = [ln for ax in fig.axes for ln in ax.get_lines()]
        for k, r in enumerate((a, b)):
            for xy in series(r)[kind]:
                assert any(same(ln, xy) for ln in lines), (name, k)


# ------------------------------------------------------------------ 5. spline boundary

def test_two_waypoint_spline_is_the_clamped_cubic_at_rest_at_both_ends():
    """Through two waypoints the clamped spline is the cubic with zero end velocity,
    p0 + (p1 − p0)(3s² − 2s³), s = t/T (a natural spline would be the straight line at
    constant speed)."""
    p0, p1, big_t = np.array([0.2, -0.1]), np.array([1.4, 0.8]), 4.0
    ref = WaypointSpline(np.array([0.0, big_t]), np.array([p0, p1]))
    for t in (0.3, 1.0, 2.0, 3.1, 3.9):
        s = t / big_t
        x, y = p0 + (p1 - p0) * (3 * s * s - 2 * s ** 3)
        dx, dy = (p1 - p0) * (6 * s - 6 * s * s) / big_t
        ddx, ddy = (p1 - p0) * (6 - 12 * s) / big_t ** 2
        got = ref.sample(t)
        np.testing.assert_allclose([got.x, got.y, got.dx, got.dy, got.ddx, got.ddy],
                                   [x, y, dx, dy, ddx, ddy], rtol=1e-12, atol=1e-14)


def test_spline_velocity_vanishes_at_both_end_waypoints():
    times = np.array([0.0, 2.0, 5.0, 9.0])
    pts = np.array([[0.0, 0.0], [1.0, 0.5], [1.5, 2.0], [0.0, 1.0]])
    ref = WaypointSpline(times, pts)
    eps = 1e-9   # the velocity 1 ns inside an end: |a| · 1 ns ≈ 1e-9 m/s
    for t in (times[0] + eps, times[-1] - eps):
        s = ref.sample(float(t))
        assert abs(s.dx) < 1e-8 and abs(s.dy) < 1e-8, (t, s)
    _, _, dx, dy, _, _ = ref.evaluate(np.array([times[0] + eps, times[-1] - eps]))
    assert np.all(np.abs(dx) < 1e-8) and np.all(np.abs(dy) < 1e-8)


# ------------------------------------------------------------------ 6. supply in the limits

@pytest.mark.parametrize("vf", [0.9, 0.5])
def test_drive_limits_keep_the_steady_voltage_within_the_supply_share(vf):
    """Random requests near the top speed, scalar and batched: the granted (a, α) needs a
    steady voltage within f_v·U on both sides (or, where (ν, ω) alone exceeds it, no more
    than at λ = 0); and the bound is reached (the supply, not the traction, limits them)."""
    p = PAPER_PARAMS
    lim = DriveLimits(p, traction_fraction=0.8, voltage_fraction=vf)
    cap = vf * p.supply_voltage_v
    rng = np.random.default_rng(11)
    req = rng.uniform([-8.0, -80.0, 0.6, -1.0], [8.0, 80.0, 1.05, 1.0], size=(400, 4))
    req[:, 2] *= lim.top_speed_m_s
    reached = 0
    for a, al, nu, om in req:
        a2, al2 = lim.bound(a, al, nu, om)
        u = np.abs(steady_voltage(p, a2, al2, nu, om))
        u0 = np.abs(steady_voltage(p, 0.0, 0.0, nu, om))
        for k in range(2):
            assert u[k] <= max(cap, u0[k]) * (1 + 1e-9) + 1e-12, (a, al, nu, om, u, cap)
        reached += bool(np.isclose(u.max(), cap, rtol=1e-9) and (a2, al2) != (a, al))
    assert reached > 50, reached
    batched = BatchedDriveLimits(lim)
    ab, alb = batched.bound(*(np.ascontiguousarray(c) for c in req.T))
    assert ab.tolist() == [lim.bound(*r)[0] for r in req]
    assert alb.tolist() == [lim.bound(*r)[1] for r in req]


def test_at_the_top_speed_the_limits_grant_no_forward_acceleration_but_braking():
    p = PAPER_PARAMS
    lim = DriveLimits(p, traction_fraction=1.0, voltage_fraction=1.0)
    top = lim.top_speed_m_s
    np.testing.assert_allclose(steady_voltage(p, 0.0, 0.0, top, 0.0),
                               [p.supply_voltage_v] * 2, rtol=1e-12)
    assert lim.bound(1.0, 0.0, top, 0.0) == (0.0, 0.0)
    assert lim.bound(-1.0, 0.0, top, 0.0) == (-1.0, 0.0)
    # at 95 % of the top speed the supply, not the caster (a ≤ 7.3 m/s²), bounds the
    # forward acceleration: the granted one needs the whole supply
    a_near, _ = lim.bound(50.0, 0.0, 0.95 * top, 0.0)
    assert 0.0 < a_near < 0.9 * lim.accel_forward_max_m_s2
    u = steady_voltage(p, a_near, 0.0, 0.95 * top, 0.0)
    assert max(u) == pytest.approx(p.supply_voltage_v, rel=1e-9)
