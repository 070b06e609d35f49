"""Faults and disturbances: parsing, their effect on each plant, events and fault metrics, and
the built-in fault scenarios."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from ddwmr_twin import load_scenario, run, scenario_metrics
from ddwmr_twin.errors import ScenarioError
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Pose
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.sim.faults import (
    EncoderDropout,
    Payload,
    Push,
    SlipPatch,
    WeakMotor,
    fault_metrics,
    parse_table,
)
from ddwmr_twin.sim.faults.metrics import ATTRIBUTION
from ddwmr_twin.sim.scenario import scenario_from_dict

TS = 1.0 / 500.0


def _with(scenario, faults):
    return scenario.with_changes(extra={**scenario.extra, "faults": parse_table(faults)})


def _short(name: str, duration: float):
    return load_scenario(name).with_changes(duration_s=duration)


# ------------------------------------------------------------------------------ parsing

def test_parse_every_type():
    faults = parse_table([
        {"type": "payload", "time_s": 1.0, "mass_kg": 5.0, "offset_m": [0.1, 0.0, 0.05]},
        {"type": "weak_motor", "time_s": 2, "side": "left", "voltage_factor": 0.5,
         "duration_s": 1.0},
        {"type": "slip_patch", "center_m": [0.5, 1.0], "size_m": [0.3, 0.5]},
        {"type": "push", "time_s": 3.0, "force_n": [10.0, -20.0], "torque_nm": 1.0},
        {"type": "encoder_dropout", "time_s": 4.0, "duration_s": 0.5, "reading": "zero"},
    ])
    assert faults == (
        Payload(time_s=1.0, mass_kg=5.0, offset_m=(0.1, 0.0, 0.05)),
        WeakMotor(time_s=2.0, side="left", voltage_factor=0.5, duration_s=1.0),
        SlipPatch(center_m=(0.5, 1.0), size_m=(0.3, 0.5), friction=0.02, time_s=0.0),
        Push(time_s=3.0, force_n=(10.0, -20.0), torque_nm=1.0, duration_s=0.2),
        EncoderDropout(time_s=4.0, duration_s=0.5, side="both", reading="zero"),
    )
    assert all(f.describe() for f in faults)
    assert parse_table([]) == ()


@pytest.mark.parametrize("table, word", [
    ({"type": "push"}, "array of tables"),
    ("push", "array of tables"),
    ([3], "faults[0] must be a table"),
    ([{"time_s": 1.0}], "faults[0].type None is unknown; accepted: payload"),
    ([{"type": "meteor", "time_s": 1.0}], "faults[0].type 'meteor'"),
    ([{"type": "payload", "time_s": 1.0}], "faults[0].mass_kg is missing"),
    ([{"type": "payload", "time_s": 1.0, "mass_kg": 1.0, "size": 3}],
     "unknown key 'faults[0].size' for a payload; accepted: type, time_s, mass_kg"),
    ([{"type": "payload", "time_s": math.nan, "mass_kg": 1.0}], "faults[0].time_s must be finite"),
    ([{"type": "payload", "time_s": -1.0, "mass_kg": 1.0}], "faults[0].time_s = -1"),
    ([{"type": "payload", "time_s": 1.0, "mass_kg": math.inf}], "faults[0].mass_kg"),
    ([{"type": "payload", "time_s": 1.0, "mass_kg": 0.0}], "faults[0].mass_kg = 0"),
    ([{"type": "payload", "time_s": 1.0, "mass_kg": 1.0, "offset_m": [0.1, 0.0]}],
     "faults[0].offset_m must be a list of 3 numbers"),
    ([{"type": "payload", "time_s": 1.0, "mass_kg": 1.0, "offset_m": [0.1, "a", 0.0]}],
     "faults[0].offset_m[1] must be a number"),
    ([{"type": "weak_motor", "time_s": 1.0, "side": "middle", "voltage_factor": 0.5}],
     "faults[0].side 'middle' is unknown; accepted: right, left"),
    ([{"type": "weak_motor", "time_s": 1.0, "side": "left", "voltage_factor": 1.5}],
     "faults[0].voltage_factor = 1.5 is outside [0, 1]"),
    ([{"type": "weak_motor", "time_s": 1.0, "side": "left", "voltage_factor": True}],
     "faults[0].voltage_factor must be a number"),
    ([{"type": "slip_patch", "center_m": [0, 0], "size_m": [0.0, 1.0]}], "faults[0].size_m[0]"),
    ([{"type": "slip_patch", "center_m": [9, 0], "size_m": [1.0, 1.0]}],
     "faults[0].center_m[0] = 9 is outside [-4, 4]"),
    ([{"type": "push", "time_s": 1.0, "force_n": [1e9, 0.0]}], "faults[0].force_n[0]"),
    ([{"type": "push", "time_s": 1.0, "force_n": [1.0, 0.0], "duration_s": 0.0}],
     "faults[0].duration_s"),
    ([{"type": "encoder_dropout", "time_s": 1.0, "duration_s": 1.0, "reading": "nan"}],
     "faults[0].reading 'nan' is unknown; accepted: hold, zero"),
    ([{"type": "payload", "time_s": 1.0, "mass_kg": 1.0}, {"type": "push", "time_s": 1.0}],
     "faults[1].force_n is missing"),
])
def test_bad_faults_one_line(table, word):
    with pytest.raises(ScenarioError) as exc:
        parse_table(table)
    msg = str(exc.value)
    assert word in msg and "\n" not in msg, msg


def test_scenario_loader_stores_faults():
    sc = scenario_from_dict({"mode": "tracking", "reference": {"type": "circle"},
                             "faults": [{"type": "push", "time_s": 1.0, "force_n": [1, 2]}]})
    assert sc.extra["faults"] == (Push(time_s=1.0, force_n=(1.0, 2.0)),)


# ------------------------------------------------------------------------------ plants

def test_mujoco_payload_mass_properties_and_state():
    plant = MujocoPlant(PAPER_PARAMS)
    plant.reset(Pose(0.3, 0.2, 0.4))
    plant.set_voltage(4.0, 3.0)
    plant.advance(0.5)
    m, d, b = plant.model, plant.data, plant.handles.chassis_body
    qpos, qvel, t = d.qpos.copy(), d.qvel.copy(), d.time
    m0, c0 = float(m.body_mass[b]), m.body_ipos[b].copy()
    total0 = float(m.body_subtreemass[b])
    plant.add_payload(5.0, (0.1, 0.05, 0.05))
    assert m.body_mass[b] == pytest.approx(m0 + 5.0)
    assert m.body_subtreemass[b] == pytest.approx(total0 + 5.0)        # mj_setConst ran
    assert m.body_ipos[b] == pytest.approx((m0 * c0 + 5.0 * np.array([0.1, 0.05, 0.05]))
                                           / (m0 + 5.0))
    # yaw inertia about the axle midpoint grows by m·(x² + y²) of the point mass
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.body_iquat[b])
    r = rot.reshape(3, 3)
    i_com = r @ np.diag(m.body_inertia[b]) @ r.T
    c = m.body_ipos[b]
    izz_axle = i_com[2, 2] + (m0 + 5.0) * (c[0] ** 2 + c[1] ** 2)
    izz0 = PAPER_PARAMS.chassis_yaw_inertia_kgm2
    assert izz_axle == pytest.approx(izz0 + 5.0 * (0.1**2 + 0.05**2), rel=1e-9)
    assert np.array_equal(d.qpos, qpos) and np.array_equal(d.qvel, qvel) and d.time == t
    plant.advance(0.5)                                 # keeps running
    plant.reset(Pose(0.0, 0.0, 0.0))                   # reset undoes the payload
    assert m.body_mass[b] == m0 and np.array_equal(m.body_ipos[b], c0)


def test_analytic_payload_rebuilds_the_model():
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.add_payload(4.0, (0.1, 0.0, 0.0))
    assert plant.params.chassis_mass_kg == 19.0
    assert plant.params.chassis_yaw_inertia_kgm2 == pytest.approx(0.35 + 0.04)
    plant.reset(Pose(0.0, 0.0, 0.0))
    assert plant.params is PAPER_PARAMS


@pytest.mark.parametrize("make", [lambda: MujocoPlant(PAPER_PARAMS),
                                  lambda: AnalyticPlant(PAPER_PARAMS)], ids=["mujoco", "analytic"])
def test_push_along_the_heading_moves_the_robot(make):
    """A 20 N push along the heading for 0.2 s on a robot at rest with shorted motors."""
    plant = make()
    plant.reset(Pose(0.0, 0.0, 0.5))
    plant.set_voltage(0.0, 0.0)
    plant.set_external_wrench(20.0 * math.cos(0.5), 20.0 * math.sin(0.5), 0.0)
    for _ in range(100):
        plant.advance(TS)
    plant.set_external_wrench(0.0, 0.0, 0.0)
    r = plant.read()
    nu, om = plant.body_velocity()
    assert nu > 0.01 and abs(om) < 0.05
    assert math.atan2(r.y_m, r.x_m) == pytest.approx(0.5, abs=0.05)


def test_push_agrees_between_plants():
    speeds = []
    for plant in (MujocoPlant(PAPER_PARAMS), AnalyticPlant(PAPER_PARAMS)):
        plant.reset(Pose(0.0, 0.0, 0.0))
        plant.set_voltage(0.0, 0.0)
        plant.set_external_wrench(20.0, 0.0, 2.0)
        for _ in range(100):
            plant.advance(TS)
        speeds.append(plant.body_velocity())
    (nu_m, om_m), (nu_a, om_a) = speeds
    assert nu_m == pytest.approx(nu_a, rel=0.05)
    assert om_m == pytest.approx(om_a, rel=0.05)


def test_lateral_push_analytic_is_held_by_the_wheels():
    """Sideways on the axle: nothing moves (no slip); at the centre of mass ahead of the axle
    it also turns the robot."""
    import dataclasses

    plant = AnalyticPlant(dataclasses.replace(PAPER_PARAMS, com_offset_m=0.0))
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.set_external_wrench(0.0, 50.0, 0.0)
    for _ in range(100):
        plant.advance(TS)
    assert plant.body_velocity() == (0.0, 0.0)
    plant = AnalyticPlant(PAPER_PARAMS)
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.set_external_wrench(0.0, 50.0, 0.0)
    for _ in range(100):
        plant.advance(TS)
    assert plant.body_velocity()[1] > 0.0


# ------------------------------------------------------------------------------ in the loop

def test_weak_motor_scales_the_applied_voltage():
    sc = _with(_short("eight", 2.0), [{"type": "weak_motor", "time_s": 1.0, "side": "right",
                                       "voltage_factor": 0.5, "duration_s": 0.5}])
    res = run(sc, plant="analytic")
    kinds = [(e.time_s, e.kind) for e in res.events]
    assert kinds == [(1.0, "weak_motor"), (1.5, "weak_motor_end")]
    ideal = run(_short("eight", 2.0), plant="analytic")
    k0, k1 = 500, 750
    assert np.array_equal(res.voltage_v[:k0], ideal.voltage_v[:k0])
    assert np.abs(res.voltage_v[k0:k1, 0]).max() <= 12.0 + 1e-12      # half of the 24 V supply
    assert not np.allclose(res.voltage_v[k0:k1], ideal.voltage_v[k0:k1])


@pytest.mark.parametrize("reading", ["hold", "zero"])
def test_encoder_dropout_reading(reading):
    sc = _with(_short("eight", 2.0), [{"type": "encoder_dropout", "time_s": 1.0,
                                       "duration_s": 0.2, "side": "left", "reading": reading}])
    res = run(sc, plant="analytic")
    meas = res.info["measured"]["wheel_speed_rad_s"]
    k0, k1 = 500, 600
    expect = meas[k0 - 1, 1] if reading == "hold" else 0.0
    assert np.all(meas[k0:k1, 1] == expect)
    assert np.array_equal(meas[:, 0], res.wheel_speed_rad_s[:, 0])   # right side untouched
    assert np.array_equal(meas[k1:, 1], res.wheel_speed_rad_s[k1:, 1])
    assert [e.kind for e in res.events] == ["encoder_dropout", "encoder_dropout_end"]


def test_slip_patch_switches_the_wheel_friction():
    sc = load_scenario("fault_slip_patch")
    with pytest.raises(ScenarioError, match="needs plant 'mujoco'"):
        run(sc, plant="analytic")
    from ddwmr_twin.plants.base import Reading
    from ddwmr_twin.sim.faults import FaultSchedule

    patch = sc.extra["faults"][0]
    sched = FaultSchedule(sc.extra["faults"], period_s=TS, plant_kind="mujoco",
                          params=sc.params)
    plant = MujocoPlant(sc.params, spec_edits=sched.spec_edits())
    m = plant.model
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "slip_patch_0")
    assert g >= 0 and m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0  # visual only
    wheels = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{s}_wheel_contact")
              for s in ("right", "left")]
    sched.bind(plant)
    k_on = round(patch.time_s / TS)
    # heading 0: the right wheel is at y - 0.2, the left at y + 0.2
    on_right = Reading(0.5, 1.0 + 0.2, 0.0, 0.0, 0.0, 0.0, 0.0)
    sched.step(0, on_right)                      # not slippery yet
    assert [m.geom_friction[w, 0] for w in wheels] == [1.5, 1.5]
    sched.step(k_on, on_right)
    assert [m.geom_friction[w, 0] for w in wheels] == [0.003, 1.5]
    sched.step(k_on + 1, on_right._replace(y_m=5.0))
    assert [m.geom_friction[w, 0] for w in wheels] == [1.5, 1.5]
    kinds = [e.kind for e in sched.events]
    assert kinds == ["slip_patch_on", "slip_patch", "slip_patch_exit"]


def test_slip_patch_of_wheel_friction_changes_nothing_and_a_slippery_one_does():
    """A patch with the wheels' own friction leaves the twin exactly as it was; the same
    patch at μ = 0.003 on the same path makes the wheels slide (so the first run did cross
    a live patch, and the equality is not for want of one)."""
    base = _short("circle", 10.0)
    patch = {"type": "slip_patch", "center_m": [0.5, 1.0], "size_m": [0.3, 0.5]}
    same = run(_with(base, [{**patch, "friction": 1.5}]))
    a = run(base)
    assert np.array_equal(a.x_m, same.x_m) and np.array_equal(a.y_m, same.y_m)
    assert [e.kind for e in same.events][:2] == ["slip_patch_on", "slip_patch"]
    slippery = run(_with(base, [{**patch, "friction": 0.003}]))
    assert [e.kind for e in slippery.events][:2] == ["slip_patch_on", "slip_patch"]
    t_in = same.events[1].time_s
    assert np.nanmax(a.wheel_slip_m_s) < 0.01
    inside = slippery.time_s >= t_in
    assert np.nanmax(slippery.wheel_slip_m_s[inside]) > 0.05
    assert np.nanmax(slippery.wheel_slip_m_s[~inside]) < 0.01     # slides only once in


# ------------------------------------------------------------------------------ built-ins

BUILTIN = {   # scenario: (plants, lowest peak [m], highest peak [m], back within 1 cm)
    # the figures are the deviation each fault caused (from the same run without it):
    # the integral action absorbs the payload's 60 % more mass to a few hundredths of a mm
    "fault_payload": (("mujoco", "analytic"), 1e-6, 5e-3, True),
    # a driver at 25 % saturates on the fast stretches of every lap: bounded, not recovered
    "fault_weak_motor": (("mujoco", "analytic"), 5e-3, 0.1, None),
    "fault_slip_patch": (("mujoco",), 5e-3, 0.3, True),
    "fault_push": (("mujoco",), 0.02, 0.1, True),
    "fault_encoder_dropout": (("mujoco", "analytic"), 5e-3, 0.05, True),
}


@pytest.mark.parametrize("name", list(BUILTIN))
def test_builtin_fault_scenarios(name):
    """Each built-in fault: the twin keeps running, the event is logged and the metrics show
    the effect and the recovery into the 1 cm band."""
    plants, low, high, recovers = BUILTIN[name]
    sc = load_scenario(name)
    assert sc.extra["faults"]
    for plant in plants:
        res = run(sc, plant=plant)
        assert res.events, plant
        assert all(abs(e.time_s / TS - round(e.time_s / TS)) < 1e-6 for e in res.events)
        fm = scenario_metrics(sc, res)["faults"]
        assert fm["attribution"] == ATTRIBUTION
        ev = fm["events"][0]
        assert ev["kind"] == sc.extra["faults"][0].kind
        if plant == "mujoco":
            assert low <= ev["peak_position_error_m"] <= high, (plant, ev)
        if recovers is not None:
            assert (ev["recovery_time_s"] is not None) == recovers, (plant, ev)
        else:
            assert ev["peak_position_error_m"] <= high, (plant, ev)
        assert ev["peak_time_s"] >= ev["time_s"]
        assert np.all(np.isfinite(res.x_m)) and np.all(np.isfinite(res.voltage_v))


def test_fault_metrics_open_loop_and_no_faults():
    res = run(load_scenario("step").with_changes(duration_s=0.1), plant="analytic")
    assert fault_metrics(res)["events"] == []
    res = run(_short("circle", 0.5), plant="analytic")
    assert fault_metrics(res)["events"] == []
