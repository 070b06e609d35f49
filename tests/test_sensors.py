"""The sensor chain: parsing, presets, encoders, pose fixes, current noise, latency, seeds, and
the paper's RRMSE with the realistic chain."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rrmse_limits import RRMSE_LIMITS

from ddwmr_twin import load_scenario, run, scenario_metrics
from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Pose, Reading
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.sim.scenario import scenario_from_dict
from ddwmr_twin.sim.sensors import (
    IDEAL,
    REALISTIC,
    CurrentSensorConfig,
    EncoderConfig,
    PoseSensorConfig,
    SensorChain,
    SensorConfig,
    parse_table,
    preset_keeping_seed,
)

TS = 1.0 / 500.0


def _with(scenario, cfg):
    return scenario.with_changes(extra={**scenario.extra, "sensors": cfg})


# ------------------------------------------------------------------------------ parsing

def test_presets():
    assert IDEAL.is_ideal and not REALISTIC.is_ideal
    assert REALISTIC.encoder == EncoderConfig(counts_per_rev=4096, location="motor")
    assert REALISTIC.pose == PoseSensorConfig(rate_hz=100.0, sigma_position_m=1e-3,
                                              sigma_heading_rad=2e-3)
    assert REALISTIC.current == CurrentSensorConfig(sigma_a=0.02)
    assert REALISTIC.latency_periods == 1
    assert parse_table({}) == IDEAL
    assert parse_table({"mode": "realistic"}) == REALISTIC
    assert "realistic sensors" in REALISTIC.describe()


def test_parts_on_their_own():
    cfg = parse_table({"encoder": {"counts_per_rev": 1024}})
    assert cfg.encoder == EncoderConfig(counts_per_rev=1024)
    assert cfg.pose is None and cfg.current is None and cfg.latency_periods == 0
    cfg = parse_table({"mode": "realistic", "pose": {"enabled": False}, "latency_periods": 0,
                       "seed": 7})
    assert cfg.pose is None and cfg.encoder is not None and cfg.current is not None
    assert cfg.latency_periods == 0 and cfg.seed == 7
    cfg = parse_table({"mode": "ideal", "latency_periods": 3})
    assert not cfg.is_ideal and cfg.latency_periods == 3


@pytest.mark.parametrize("table, word", [
    ({"mode": "noisy"}, "sensors.mode 'noisy'"),
    ({"bogus": 1}, "unknown key 'sensors.bogus'"),
    ({"encoder": {"cpr": 4}}, "unknown key 'sensors.encoder.cpr'"),
    ({"encoder": {"counts_per_rev": 0}}, "sensors.encoder.counts_per_rev"),
    ({"encoder": {"counts_per_rev": 40.5}}, "sensors.encoder.counts_per_rev"),
    ({"encoder": {"counts_per_rev": True}}, "sensors.encoder.counts_per_rev"),
    ({"encoder": {"location": "axle"}}, "sensors.encoder.location 'axle'"),
    ({"encoder": {"enabled": "yes"}}, "sensors.encoder.enabled"),
    ({"encoder": 3}, "[sensors.encoder] must be a table"),
    ({"pose": {"rate_hz": math.nan}}, "sensors.pose.rate_hz must be finite"),
    ({"pose": {"rate_hz": 0.0}}, "sensors.pose.rate_hz"),
    ({"pose": {"sigma_position_m": math.inf}}, "sensors.pose.sigma_position_m"),
    ({"pose": {"sigma_heading_rad": -1.0}}, "sensors.pose.sigma_heading_rad"),
    ({"current": {"sigma_a": "0.02"}}, "sensors.current.sigma_a must be a number"),
    ({"latency_periods": -1}, "sensors.latency_periods"),
    ({"latency_periods": 10**6}, "sensors.latency_periods"),
    ({"seed": -3}, "sensors.seed"),
    ({"seed": 1.5}, "sensors.seed"),
    ([1, 2], "[sensors] must be a table"),
])
def test_bad_tables_one_line(table, word):
    with pytest.raises(ScenarioError) as exc:
        parse_table(table)
    msg = str(exc.value)
    assert word in msg and "\n" not in msg, msg


def test_scenario_table_and_cli_choice():
    base = {"mode": "tracking", "duration_s": 0.1, "reference": {"type": "circle"},
            "plant": {"type": "analytic"}}
    sc = scenario_from_dict({**base, "sensors": {"mode": "realistic", "seed": 11}})
    assert sc.extra["sensors"] == SensorConfig.preset("realistic", seed=11)
    with pytest.raises(ScenarioError, match=r"sensors\.pose\.rate_hz"):
        scenario_from_dict({**base, "sensors": {"pose": {"rate_hz": -1}}})
    assert preset_keeping_seed(sc, "ideal") == SensorConfig.preset("ideal", seed=11)
    plain = scenario_from_dict(base)
    assert preset_keeping_seed(plain, "realistic") == REALISTIC and plain.extra == {}
    with pytest.raises(ScenarioError, match=r"sensors\.mode 'noisy' is unknown"):
        preset_keeping_seed(plain, "noisy")


def test_config_validates_in_code():
    with pytest.raises(ParameterError):
        EncoderConfig(window_periods=0)
    with pytest.raises(ParameterError):
        SensorConfig(mode="realistic", encoder="yes")  # type: ignore[arg-type]


# ------------------------------------------------------------------------------ chain parts

class FakePlant:
    """Wheel angles and readings set by hand."""

    def __init__(self) -> None:
        self.angles = (0.0, 0.0)

    def wheel_angles(self) -> tuple[float, float]:
        return self.angles


def _chain(cfg: SensorConfig, plant=None, theta0: float = 0.0) -> SensorChain:
    return SensorChain(cfg, plant=plant or FakePlant(), params=PAPER_PARAMS,
                       nominal=PAPER_PARAMS, period_s=TS, theta0_rad=theta0)


def _reading(x=0.0, y=0.0, th=0.0, wr=0.0, wl=0.0, ir=0.0, il=0.0) -> Reading:
    return Reading(x, y, th, wr, wl, ir, il)


def test_encoder_counts_and_speed():
    plant = FakePlant()
    cfg = SensorConfig(encoder=EncoderConfig(counts_per_rev=4096, location="motor"))
    chain = _chain(cfg, plant)
    q = 2 * math.pi / (4096 * PAPER_PARAMS.right.gear_ratio)     # wheel rad per count
    omega = 2.2                                                  # wheel rad/s
    speeds = []
    for k in range(2001):
        plant.angles = (omega * k * TS, -omega * k * TS)
        speeds.append(chain.measure(k, _reading())[3:5])
    s = np.array(speeds[1:])
    # each estimate is a whole number of counts per period ...
    counts = s[:, 0] * TS / q
    assert np.allclose(counts, np.round(counts), atol=1e-6)
    assert set(np.round(counts).astype(int)) <= {5, 6}          # 2.2·TS/q = 5.74 counts
    # ... and their mean is the true speed
    assert s[:, 0].mean() == pytest.approx(omega, rel=2e-3)
    assert s[:, 1].mean() == pytest.approx(-omega, rel=2e-3)
    # at rest the first reading is 0
    assert speeds[0] == (0.0, 0.0)


def test_encoder_window_and_wheel_location():
    plant = FakePlant()
    cfg = SensorConfig(encoder=EncoderConfig(counts_per_rev=4096, location="wheel",
                                             window_periods=10))
    chain = _chain(cfg, plant)
    q = 2 * math.pi / 4096
    out = []
    for k in range(200):
        plant.angles = (1.0 * k * TS, 0.0)
        out.append(chain.measure(k, _reading())[3])
    # a 10-period window: resolution q / (10 TS)
    steady = np.array(out[20:])
    assert np.allclose(steady * 10 * TS / q, np.round(steady * 10 * TS / q), atol=1e-6)
    assert np.abs(steady - 1.0).max() <= q / (10 * TS) + 1e-9


def test_encoder_without_wheel_angles_integrates_speed():
    class NoAngles:
        pass

    cfg = SensorConfig(encoder=EncoderConfig(counts_per_rev=10**6, location="wheel"))
    chain = _chain(cfg, NoAngles())
    vals = [chain.measure(k, _reading(wr=3.0, wl=-1.0))[3:5] for k in range(50)]
    assert vals[-1][0] == pytest.approx(3.0, rel=1e-2)
    assert vals[-1][1] == pytest.approx(-1.0, rel=1e-2)


def test_pose_fixes_hold_and_noise():
    cfg = SensorConfig(pose=PoseSensorConfig(rate_hz=100.0, sigma_position_m=1e-3,
                                             sigma_heading_rad=2e-3), seed=3)
    chain = _chain(cfg)
    xs = np.array([chain.measure(k, _reading(x=1.0, y=2.0, th=0.5))[:3] for k in range(5000)])
    # zero-order hold: a new fix every 5 control ticks (100 Hz at 500 Hz)
    changes = np.nonzero(np.any(np.diff(xs, axis=0) != 0.0, axis=1))[0] + 1
    assert np.all(changes % 5 == 0) and changes.size == 999
    fixes = xs[::5]
    assert fixes[:, 0].std() == pytest.approx(1e-3, rel=0.1)
    assert fixes[:, 1].mean() == pytest.approx(2.0, abs=2e-4)
    assert fixes[:, 2].std() == pytest.approx(2e-3, rel=0.1)


def test_heading_unwrap_survives_noise():
    """A spin at the controller's limit yaw rate with 10× the default heading noise: the
    measured heading follows the unwrapped truth, from an initial heading on another turn."""
    cfg = SensorConfig(pose=PoseSensorConfig(rate_hz=100.0, sigma_heading_rad=0.02), seed=1)
    theta0 = 7.0                                      # more than one turn
    chain = _chain(cfg, theta0=theta0)
    err = []
    for k in range(10 * 500):
        th = theta0 - 4.0 * k * TS                    # clockwise, 40 rad in all
        m = chain.measure(k, _reading(th=th))
        err.append(m.theta_rad - th)
    err = np.array(err)
    assert np.abs(err).max() < 0.02 * 6 + 4.0 * 5 * TS   # noise + one hold interval of turn


def test_current_noise_and_independent_streams():
    cur = SensorConfig(current=CurrentSensorConfig(sigma_a=0.02), seed=5)
    both = SensorConfig(current=CurrentSensorConfig(sigma_a=0.02),
                        pose=PoseSensorConfig(), seed=5)
    a, b = _chain(cur), _chain(both)
    ra = np.array([a.measure(k, _reading(ir=1.0, il=-1.0))[5:] for k in range(4000)])
    rb = np.array([b.measure(k, _reading(ir=1.0, il=-1.0))[5:] for k in range(4000)])
    assert np.array_equal(ra, rb)                    # turning pose fixes on changes nothing
    assert ra[:, 0].std() == pytest.approx(0.02, rel=0.1)
    assert ra[:, 1].mean() == pytest.approx(-1.0, abs=2e-3)


def test_latency_fifo():
    chain = _chain(SensorConfig(latency_periods=2))
    cmds = [(float(k), -float(k)) for k in range(1, 6)]
    assert [chain.delay(u) for u in cmds] == [(0.0, 0.0), (0.0, 0.0), *cmds[:3]]
    assert _chain(IDEAL).delay((1.0, 2.0)) == (1.0, 2.0)


# ------------------------------------------------------------------------------ wheel angles

def test_wheel_angles_of_both_plants():
    """The encoders' source: the MuJoCo hinge angle and the analytic plant's exact integral
    agree with the integral of the wheel speed."""
    for plant in (MujocoPlant(PAPER_PARAMS), AnalyticPlant(PAPER_PARAMS)):
        plant.reset(Pose(0.0, 0.0, 0.0))
        plant.set_voltage(6.0, 3.0)
        integral = np.zeros(2)
        prev = np.array(plant.read()[3:5])
        for _ in range(500):
            plant.advance(TS)
            cur = np.array(plant.read()[3:5])
            integral += 0.5 * TS * (prev + cur)
            prev = cur
        angles = np.array(plant.wheel_angles())
        assert angles == pytest.approx(integral, rel=2e-3), plant.name
        assert angles[0] > angles[1] > 0.0
        plant.reset(Pose(0.0, 0.0, 0.0))
        assert plant.wheel_angles() == (0.0, 0.0)


# ------------------------------------------------------------------------------ closed loop

def test_same_seed_same_numbers_bit_for_bit():
    sc = _with(load_scenario("eight").with_changes(duration_s=3.0), REALISTIC)
    a = run(sc, plant="analytic")
    b = run(sc, plant="analytic")
    c = run(_with(sc, SensorConfig.preset("realistic", seed=1)), plant="analytic")
    for name in ("x_m", "y_m", "theta_rad", "voltage_v", "current_a"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert not np.array_equal(a.voltage_v, c.voltage_v)
    for key in ("x_m", "theta_rad", "wheel_speed_rad_s", "current_a"):
        assert np.array_equal(a.info["measured"][key], b.info["measured"][key])


def test_result_keeps_truth_and_measured():
    sc = _with(load_scenario("circle").with_changes(duration_s=2.0), REALISTIC)
    res = run(sc, plant="analytic")
    meas = res.info["measured"]
    assert res.info["sensors"] == REALISTIC
    assert meas["x_m"].shape == res.x_m.shape and meas["current_a"].shape == (res.n_samples, 2)
    dx = meas["x_m"] - res.x_m
    assert 0.3e-3 < dx[100:].std() < 3e-3                  # σ 1 mm, held between fixes
    assert not np.array_equal(meas["wheel_speed_rad_s"], res.wheel_speed_rad_s)
    ideal = run(load_scenario("circle").with_changes(duration_s=2.0), plant="analytic")
    assert "measured" not in ideal.info and "sensors" not in ideal.info


@pytest.mark.parametrize("name", ["circle", "eight"])
def test_paper_rrmse_with_realistic_sensors_on_the_twin(name):
    """The realistic chain (with one period of latency) keeps the RRMSE limits, and within
    3 % of the ideal chain's figures (the noise is zero-mean; the latency is predicted)."""
    sc = load_scenario(f"{name}_realistic")
    assert sc.extra["sensors"] == REALISTIC
    r = scenario_metrics(sc, run(sc))["rrmse_percent"]
    ideal = scenario_metrics(sc, run(_with(sc, IDEAL)))["rrmse_percent"]
    for axis, limit in RRMSE_LIMITS[name].items():
        assert r[axis] <= limit, r
        assert r[axis] <= 1.03 * ideal[axis], (axis, r, ideal)


@pytest.mark.parametrize("part", ["encoder", "pose", "current", "latency"])
def test_each_part_alone_keeps_the_paper_rrmse(part):
    cfg = {"encoder": SensorConfig(encoder=EncoderConfig()),
           "pose": SensorConfig(pose=PoseSensorConfig()),
           "current": SensorConfig(current=CurrentSensorConfig()),
           "latency": SensorConfig(latency_periods=1)}[part]
    for name in ("circle", "eight"):
        sc = _with(load_scenario(name), cfg)
        m = scenario_metrics(sc, run(sc, plant="analytic"))
        r = m["rrmse_percent"]
        for axis, limit in RRMSE_LIMITS[name].items():
            assert r[axis] <= limit, (name, r)
        assert m["steady_rmse"]["position_m"] < 2e-3, (name, m["steady_rmse"])
