"""What a recording shows is what MuJoCo simulated: the trace captured by the loop (every
body's pose, contacts, slip) read back from the .rrd against MjData itself, and the
``--compare`` recording with both robots and their agreement.

Runs are short (1–2 s of the circle) to keep this fast.
"""

from __future__ import annotations

import math
import tomllib

import mujoco
import numpy as np
import pytest
from rrd_reader import Rrd, rerun_receiver

from ddwmr_twin.api import compare_plants, scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.format import format_si
from ddwmr_twin.io.resources import scenario_dir
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.metrics import agreement
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict
from ddwmr_twin.sinks.rerun.blueprint import view3d_name
from ddwmr_twin.sinks.rerun.record import record_results
from ddwmr_twin.sinks.rerun.style import (
    FORCE_SCALE_M_PER_N,
    GHOST_RGBA,
    SLIP_MIN_M_S,
    decimation_indices,
)

RATE_HZ = 50.0
RTOL = 1e-6   # positions and quaternions are stored as float32 (7 significant digits)
ATOL_M = 1e-7


def _circle(duration_s: float = 1.0):
    return load_scenario("circle").with_changes(duration_s=duration_s)


@pytest.fixture(scope="module")
def oracle_run():
    """A 1 s MuJoCo circle with the trace at 50 Hz, and MjData's own xpos / xquat after reset
    and after every control period (recorded by wrapping ``MujocoPlant.advance``): the state
    the loop reads at each tick."""
    states: dict[int, tuple[np.ndarray, np.ndarray, tuple[float, float]]] = {}
    mp = pytest.MonkeyPatch()
    orig_advance, orig_reset = MujocoPlant.advance, MujocoPlant.reset

    def keep(plant: MujocoPlant) -> None:
        states[round(plant.time_s * 1e6)] = (plant.data.xpos.copy(), plant.data.xquat.copy(),
                                             plant.wheel_angles())

    def advance(self, duration_s):
        orig_advance(self, duration_s)
        keep(self)

    def reset(self, pose):
        orig_reset(self, pose)
        keep(self)

    mp.setattr(MujocoPlant, "advance", advance)
    mp.setattr(MujocoPlant, "reset", reset)
    try:
        sc = _circle()
        res = run(sc, capture_rate_hz=RATE_HZ)
    finally:
        mp.undo()
    model = MujocoPlant(sc.params).model  # body ids by name, as in the run's model
    names = res.trace.body_names
    ids = {n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in names}
    return sc, res, states, ids


@pytest.fixture(scope="module")
def twin_rrd(tmp_path_factory, oracle_run):
    sc, res, _, _ = oracle_run
    path = tmp_path_factory.mktemp("phys") / "twin.rrd"
    record_results([res], scenario=sc, metrics=scenario_metrics(sc, res), path=path,
                   log_rate_hz=RATE_HZ)
    return Rrd(path)


# --------------------------------------------------------------------------- the trace


def test_capture_leaves_the_run_unchanged():
    sc = _circle(0.6)
    plain, traced = run(sc), run(sc, capture_rate_hz=RATE_HZ)
    assert plain.trace is None
    for key in ("x_m", "y_m", "theta_rad", "nu_m_s", "voltage_v", "current_a",
                "wheel_speed_rad_s"):
        assert np.array_equal(getattr(plain, key), getattr(traced, key)), key  # bit for bit
    tr = traced.trace
    np.testing.assert_array_equal(tr.sample_index,
                                  decimation_indices(plain.n_samples, 500.0, RATE_HZ))
    c = tr.body("chassis")
    # the pose sensors and xpos come from the same forward pass: equal, not close
    assert np.array_equal(tr.body_pos_m[:, c, 0], traced.x_m[tr.sample_index])
    assert np.array_equal(tr.body_pos_m[:, c, 1], traced.y_m[tr.sample_index])
    assert tr.body_names == ("chassis", "right_wheel", "left_wheel")
    assert tr.contact_names == ("right_wheel", "left_wheel", "caster")


def test_analytic_plant_has_no_trace():
    res = run(_circle(0.2), plant="analytic", capture_rate_hz=RATE_HZ)
    assert res.trace is None
    title = view3d_name([res])     # says how the 3D robot is placed, and what the model lacks
    assert "drawn at its x, y, θ" in title and "no height, roll or pitch" in title


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, math.inf, True, "50"])
def test_capture_rate_is_checked(bad):
    with pytest.raises(ParameterError, match="capture_rate_hz"):
        run(_circle(0.2), plant="analytic", capture_rate_hz=bad)


# -------------------------------------------------------------------- the recording


def test_bodies_are_mujocos_xpos_xquat_at_the_logged_times(oracle_run, twin_rrd):
    _, res, states, ids = oracle_run
    rrd = twin_rrd
    b = "/plants/mujoco/robot/bodies"
    t = rrd.times(f"{b}/chassis", "Transform3D:translation")
    np.testing.assert_allclose(t, res.trace.time_s, atol=1e-9)
    for name, body in ids.items():
        pos = rrd.values(f"{b}/{name}", "Transform3D:translation")[:, 0]
        quat = rrd.values(f"{b}/{name}", "Transform3D:quaternion")[:, 0]   # x, y, z, w
        want_p = np.array([states[round(ti * 1e6)][0][body] for ti in t])
        want_q = np.array([states[round(ti * 1e6)][1][body] for ti in t])   # w, x, y, z
        np.testing.assert_allclose(pos, want_p, rtol=RTOL, atol=ATOL_M, err_msg=name)
        np.testing.assert_allclose(quat, want_q[:, [1, 2, 3, 0]], atol=1e-6, err_msg=name)


def test_wheel_angles_are_the_hinges_qpos(oracle_run):
    """The trace's wheel angles are the hinge qpos at each tick; the wheel bodies' xquat (one
    physics step earlier) turn by the same angle within one step of rotation."""
    sc, res, states, _ = oracle_run
    tr = res.trace
    want = np.array([states[round(t * 1e6)][2] for t in tr.time_s])
    assert np.array_equal(tr.wheel_angle_rad, want)
    c = tr.body("chassis")
    w = np.abs(res.wheel_speed_rad_s[tr.sample_index])
    for k, side in enumerate(("right", "left")):
        qc, qw = tr.body_quat_wxyz[:, c], tr.body_quat_wxyz[:, tr.body(f"{side}_wheel")]
        # relative rotation qc⁻¹·qw is about the hinge's y axis: its angle
        rel_w = np.sum(qc * qw, axis=1)
        rel_y = (qc[:, 0] * qw[:, 2] + qc[:, 1] * qw[:, 3] - qc[:, 2] * qw[:, 0]
                 - qc[:, 3] * qw[:, 1])
        body_angle = 2.0 * np.arctan2(rel_y, rel_w)
        diff = np.angle(np.exp(1j * (tr.wheel_angle_rad[:, k] - body_angle)))
        assert np.all(np.abs(diff) <= w[:, k] * sc.plant.timestep_s * 1.5 + 1e-9), side
    assert np.ptp(tr.wheel_angle_rad) > 1.0   # the wheels turned


def test_chassis_height_and_tilt_vary_as_simulated(twin_rrd, oracle_run):
    """The planar reconstruction had zero spread in height and tilt; MuJoCo's chassis sinks
    into its contacts under its weight (tens of µm, solref 5 ms) and pitches at the launch
    (~1e-4 rad), far above float32 resolution (~1e-8 m at 0.07 m)."""
    rrd = twin_rrd
    pos = rrd.values("/plants/mujoco/robot/bodies/chassis", "Transform3D:translation")[:, 0]
    q = rrd.values("/plants/mujoco/robot/bodies/chassis", "Transform3D:quaternion")[:, 0]
    q = q.astype(float)
    tilt = 2.0 * np.arcsin(np.hypot(q[:, 0], q[:, 1]))   # angle of the z axis from vertical
    assert np.ptp(pos[:, 2]) > 5e-6
    assert np.ptp(tilt) > 2e-5
    # the series say the same as the bodies
    z = rrd.values("/plants/mujoco/series/chassis_height", "Scalars:scalars")[:, 0]
    np.testing.assert_allclose(z, pos[:, 2], rtol=RTOL)
    _, res, _, _ = oracle_run
    roll, pitch, _ = res.trace.chassis_tilt()
    np.testing.assert_allclose(rrd.values("/plants/mujoco/series/chassis_tilt",
                                          "Scalars:scalars"),
                               np.column_stack([roll, pitch]), rtol=RTOL, atol=1e-12)


def test_contact_arrows_carry_the_robots_weight(twin_rrd, oracle_run):
    """Newton: the robot starts at rest on its contacts, so the floor carries m·g at t = 0
    (static equilibrium, solved to 1e-9 of the weight: the trace's forces sum to it within
    float32's 1e-7), and averaged over the run (the chassis' vertical acceleration averages
    out); each arrow starts on the floor, at its contact point."""
    sc, res, _, _ = oracle_run
    rrd = twin_rrd
    b = rrd.batch("/plants/mujoco/contacts/force", "Arrows3D:vectors")
    lengths = np.array([len(v) for v in b.column("Arrows3D:vectors").to_pylist()])
    vec = np.array([p for row in b.column("Arrows3D:vectors").to_pylist() for p in row])
    org = np.array([p for row in b.column("Arrows3D:origins").to_pylist() for p in row])
    assert np.all(lengths == 3)       # both wheels and the caster touch throughout
    np.testing.assert_allclose(org[:, 2], 0.0, atol=1e-3)
    fz = vec[:, 2] / FORCE_SCALE_M_PER_N
    rows = np.repeat(np.arange(lengths.size), lengths)
    per_row = np.bincount(rows, weights=fz, minlength=lengths.size)
    p = sc.params
    weight = 9.81 * (p.chassis_mass_kg + p.right.wheel_mass_kg + p.left.wheel_mass_kg)
    assert per_row[0] == pytest.approx(weight, rel=1e-6)
    assert np.sum(res.trace.contact_normal_force_n[0]) == pytest.approx(weight, rel=1e-9)
    assert np.mean(per_row) == pytest.approx(weight, rel=0.02)
    labels = [v for row in b.column("Arrows3D:labels").to_pylist() for v in row]
    load = res.trace.contact_normal_force_n.ravel()
    assert labels[0] == f"right_wheel {load[0]:.0f} N"


def _push_against_travel(force_n: float) -> object:
    """The circle with a 0.1 s push at 1.5 s against the path's direction there (the robot
    has joined the path by then): the nose rises, the wheels slip."""
    with open(scenario_dir() / "fault_push.toml", "rb") as f:
        data = tomllib.load(f)
    sc0 = load_scenario("circle")
    _, _, dx, dy, _, _ = sc0.reference.evaluate(np.array([1.5]))
    heading = math.atan2(float(dy[0]), float(dx[0]))
    data["duration_s"] = 2.0
    data["faults"][0].update(time_s=1.5, force_n=[-force_n * math.cos(heading),
                                                  -force_n * math.sin(heading)])
    return scenario_from_dict(data, name="push_against_travel")


def test_a_push_is_seen_as_pitch_and_slip(tmp_path):
    sc = _push_against_travel(200.0)
    res = run(sc, capture_rate_hz=RATE_HZ)
    path = tmp_path / "push.rrd"
    record_results([res], scenario=sc, metrics=scenario_metrics(sc, res), path=path,
                   log_rate_hz=RATE_HZ)
    rrd = Rrd(path)
    t = res.trace.time_s
    before, after = (t > 0.5) & (t < 1.5), t >= 1.5
    q = rrd.values("/plants/mujoco/robot/bodies/chassis", "Transform3D:quaternion")[:, 0]
    q = q.astype(float)
    pitch = np.arcsin(np.clip(2.0 * (q[:, 3] * q[:, 1] - q[:, 2] * q[:, 0]), -1.0, 1.0))
    assert np.abs(pitch[before]).max() < 1e-3       # driving on the circle: flat
    assert pitch[after].min() < -0.1                # the push lifts the nose above 5.7°
    slip = rrd.values("/plants/mujoco/series/wheel_slip", "Scalars:scalars")
    assert np.nanmax(slip[before]) < SLIP_MIN_M_S   # rolling
    assert np.nanmax(slip[after]) > 0.1             # sliding
    load = rrd.values("/plants/mujoco/series/contact_load", "Scalars:scalars")
    assert load[after, 2].min() == 0.0              # the caster leaves the floor
    st = rrd.times("/plants/mujoco/contacts/slip", "Arrows3D:vectors")
    shown = [len(r) for r in rrd.batch("/plants/mujoco/contacts/slip", "Arrows3D:vectors")
             .column("Arrows3D:vectors").to_pylist()]
    slipping = np.nan_to_num(slip, nan=0.0).max(axis=1) >= SLIP_MIN_M_S
    np.testing.assert_array_equal(np.array(shown) > 0, slipping)   # arrows only when sliding
    np.testing.assert_allclose(st, t, atol=1e-9)


# ------------------------------------------------------------------------ --compare


@pytest.fixture(scope="module")
def compare_run(tmp_path_factory):
    sc = _circle(1.0)
    twin, analytic, agree = compare_plants(sc, capture_rate_hz=100.0)
    m = scenario_metrics(sc, twin)
    m["analytic"] = scenario_metrics(sc, analytic)
    m["agreement"] = agree
    path = tmp_path_factory.mktemp("cmp") / "compare.rrd"
    record_results([twin, analytic], scenario=sc, metrics=m, path=path, log_rate_hz=100.0)
    return twin, analytic, agree, Rrd(path)


def test_compare_holds_two_moving_robots(compare_run):
    twin, analytic, _, rrd = compare_run
    idx = decimation_indices(twin.n_samples, twin.control_rate_hz, 100.0)
    for plant, res in (("mujoco", twin), ("analytic", analytic)):
        pos = rrd.values(f"/plants/{plant}/robot/bodies/chassis",
                         "Transform3D:translation")[:, 0]
        assert pos.shape[0] == idx.size
        assert np.hypot(np.ptp(pos[:, 0]), np.ptp(pos[:, 1])) > 0.1, plant   # it drives
        np.testing.assert_allclose(pos[:, :2], np.column_stack([res.x_m, res.y_m])[idx],
                                   rtol=RTOL, atol=ATOL_M)
    # the twin stands on MuJoCo's state, the analytic model on its planar pose
    z_twin = rrd.values("/plants/mujoco/robot/bodies/chassis", "Transform3D:translation")
    z_ana = rrd.values("/plants/analytic/robot/bodies/chassis", "Transform3D:translation")
    assert np.ptp(z_twin[:, 0, 2]) > 5e-6 and np.ptp(z_ana[:, 0, 2]) == 0.0
    assert "/plants/mujoco/contacts/force" in rrd.paths
    assert not any(p.startswith("/plants/analytic/contacts") for p in rrd.paths)
    # the analytic robot is a ghost: one translucent colour on every part
    ghost = np.array(GHOST_RGBA) * 255   # 8-bit channels: within one step of rounding

    def rgba(path: str, column: str) -> np.ndarray:
        packed = rrd.values(path, column).ravel().astype(np.uint32)
        return np.stack([(packed >> s) & 255 for s in (24, 16, 8, 0)], axis=1)

    geom = "robot/visual_geometries/chassis/chassis_body"
    cols = rgba(f"/plants/analytic/{geom}", "Mesh3D:vertex_colors")
    assert np.abs(cols[:, :3] - ghost[:3]).max() <= 1.0
    alpha = rgba(f"/plants/analytic/{geom}", "Mesh3D:albedo_factor")[:, 3]
    assert np.abs(alpha - ghost[3]).max() <= 1.0
    twin_cols = rgba(f"/plants/mujoco/{geom}", "Mesh3D:vertex_colors")
    assert np.abs(twin_cols[:, :3] - ghost[:3]).max() > 50   # the twin keeps its colours


def test_compare_shows_the_agreement(compare_run):
    twin, analytic, agree, rrd = compare_run
    idx = decimation_indices(twin.n_samples, twin.control_rate_hz, 100.0)
    d = rrd.values("/compare/series/position_difference", "Scalars:scalars")
    np.testing.assert_allclose(d[:, 0], np.hypot(twin.x_m - analytic.x_m,
                                                 twin.y_m - analytic.y_m)[idx],
                               rtol=RTOL, atol=1e-12)
    np.testing.assert_allclose(d[:, 1], (twin.x_m - analytic.x_m)[idx], rtol=RTOL, atol=1e-12)
    dth = rrd.values("/compare/series/heading_difference", "Scalars:scalars")[:, 0]
    np.testing.assert_allclose(dth, (twin.theta_rad - analytic.theta_rad)[idx], rtol=RTOL,
                               atol=1e-12)
    # the plot is decimated to the log rate: never above the full-rate maximum
    assert np.max(d[:, 0]) <= agreement(twin, analytic)["position_max_m"] * (1 + RTOL)
    md = rrd.text("/info/metrics", "TextDocument:text")[0]
    head = md.split("## Each plant")[0]    # the agreement comes first
    assert "Twin vs analytic" in head
    for key, unit in (("position_rms_m", "m"), ("position_max_m", "m"),
                      ("theta_rms_rad", "rad"), ("theta_max_rad", "rad")):
        assert format_si(agree[key], unit) in head, key


# ------------------------------------------------------------------------------- CLI


def test_cli_recording_of_the_twin_is_mujocos_state(tmp_path):
    path = tmp_path / "twin.rrd"
    assert main(["circle", "--duration", "1", "--record", str(path), "--quiet"]) == 0
    rrd = Rrd(path)
    pos = rrd.values("/plants/mujoco/robot/bodies/chassis", "Transform3D:translation")[:, 0]
    assert pos.shape[0] == 51 and np.ptp(pos[:, 2]) > 5e-6
    scen = rrd.text("/info/scenario", "TextDocument:text")[0]
    assert "| 3D robot | mujoco: MuJoCo's own body poses and contacts at 50 Hz |" in scen


def test_live_stream_of_the_twin_sends_the_same_state_as_the_file(tmp_path):
    """--connect with --compare: the twin's trace goes out in pieces while it is simulated
    (``since``), and the viewer ends with the same rows as the file."""
    live, path = tmp_path / "live.rrd", tmp_path / "file.rrd"
    with rerun_receiver(live, like=path) as port:
        assert main(["circle", "--compare", "--duration", "1", "--quiet", "--record",
                     str(path), "--connect", str(port)]) == 0
    got, ref = Rrd(live), Rrd(path)

    def timed(rrd: Rrd, entity: str) -> tuple[int, int]:
        """(rows on the sim_time timeline, chunks holding them)."""
        chunks = [b for b in rrd.chunks[entity] if "sim_time" in b.schema.names]
        return sum(b.num_rows for b in chunks), len(chunks)

    for p in ("/plants/mujoco/robot/bodies/chassis", "/plants/mujoco/robot/bodies/right_wheel",
              "/plants/mujoco/contacts/force", "/plants/mujoco/series/contact_load",
              "/plants/analytic/robot/bodies/chassis", "/compare/series/position_difference"):
        assert timed(got, p)[0] == timed(ref, p)[0] > 0, p
    assert timed(got, "/plants/mujoco/robot/bodies/chassis")[1] >= 4   # in pieces (0.2 s)
