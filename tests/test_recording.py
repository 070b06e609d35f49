"""Rerun recordings: read the .rrd back and check layout, time range, counts and values.

Runs are short (2 s on the analytic plant, 1 s on the MuJoCo twin) to keep this fast.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rrd_reader import Rrd, free_port, rerun_receiver

from ddwmr_twin.api import compare_plants, scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import OutputError
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.result import Event
from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.sinks.rerun import record, viewer
from ddwmr_twin.sinks.rerun.record import record_results
from ddwmr_twin.sinks.rerun.series import tracking_errors
from ddwmr_twin.sinks.rerun.style import TIMELINE, decimation_indices
from ddwmr_twin.sinks.rerun.world import wheel_angles

LOG_RATE_HZ = 50.0
RTOL = 1e-6  # float32 storage of positions and quaternions


# ------------------------------------------------------------------------------ reading



# ----------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def circle_short():
    sc = load_scenario("circle").with_changes(duration_s=2.0)
    res = run(sc, plant="analytic")
    return sc, res, scenario_metrics(sc, res)


@pytest.fixture(scope="module")
def circle_rrd(tmp_path_factory, circle_short):
    sc, res, m = circle_short
    path = tmp_path_factory.mktemp("rec") / "circle.rrd"
    out = record_results([res], scenario=sc, metrics=m, path=path, log_rate_hz=LOG_RATE_HZ)
    assert out == path
    return path, Rrd(path)


@pytest.fixture(scope="module")
def compare_rrd(tmp_path_factory):
    sc = load_scenario("circle").with_changes(duration_s=1.0)
    twin, analytic, agreement = compare_plants(sc)
    m = scenario_metrics(sc, twin)
    m["analytic"] = scenario_metrics(sc, analytic)
    m["agreement"] = agreement
    path = tmp_path_factory.mktemp("cmp") / "compare.rrd"
    record_results([twin, analytic], scenario=sc, metrics=m, path=path, log_rate_hz=100.0)
    return path, Rrd(path), twin, analytic


# ------------------------------------------------------------------------------- helpers


def test_decimation_indices():
    idx = decimation_indices(15001, 500.0, 50.0)
    assert idx.size == 1501 and idx[0] == 0 and idx[-1] == 15000
    assert np.all(np.diff(idx) == 10)
    odd = decimation_indices(1002, 500.0, 50.0)  # the last sample is always kept
    assert odd[-1] == 1001 and np.all(np.diff(odd)[:-1] == 10)
    assert decimation_indices(11, 500.0, 1e4).size == 11  # never finer than the data
    with pytest.raises(ValueError):
        decimation_indices(11, 500.0, 0.0)


def test_wheel_angles_integrate_speed(circle_short):
    _, res, _ = circle_short
    phi = wheel_angles(res)
    assert phi.shape == res.wheel_speed_rad_s.shape
    assert np.all(phi[0] == 0.0)
    # exact for a constant speed; in general the derivative reproduces the mean speed
    const = dataclasses.replace(res, wheel_speed_rad_s=np.full_like(res.wheel_speed_rad_s, 3.0))
    np.testing.assert_allclose(wheel_angles(const)[:, 0], 3.0 * res.time_s, rtol=1e-12)


# --------------------------------------------------------------------------- the file


def test_rrd_verify_passes(circle_rrd):
    path, _ = circle_rrd
    exe = shutil.which("rerun")
    if exe is None:
        pytest.fail("the `rerun` CLI (installed with rerun-sdk, a dependency) is not on PATH")
    out = subprocess.run([exe, "rrd", "verify", str(path)], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr[-2000:]


def test_file_is_complete_with_blueprint(circle_rrd):
    path, rrd = circle_rrd
    assert path.stat().st_size > 0
    assert not list(path.parent.glob(".*.part")), "temporary file left behind"
    assert len(rrd.blueprints) == 1, "a default blueprint is sent with the recording"


def test_entity_layout(circle_rrd):
    _, rrd = circle_rrd
    base = "/plants/analytic"
    expected = {
        "/world/floor", "/world/axes", "/world/reference/path", "/world/reference/target",
        f"{base}/robot/bodies/chassis", f"{base}/robot/bodies/right_wheel",
        f"{base}/robot/bodies/left_wheel",
        f"{base}/robot/visual_geometries/chassis/chassis_body",
        f"{base}/robot/visual_geometries/chassis/heading_marker",
        f"{base}/robot/visual_geometries/chassis/caster",
        f"{base}/robot/visual_geometries/right_wheel/right_wheel_tyre",
        f"{base}/robot/visual_geometries/right_wheel/right_wheel_spoke",
        f"{base}/robot/visual_geometries/left_wheel/left_wheel_tyre",
        f"{base}/robot/visual_geometries/left_wheel/left_wheel_spoke",
        f"{base}/heading", f"{base}/trail",
        "/top/grid", "/top/axes", "/top/reference/path", "/top/reference/target",
        "/top/analytic/trail", "/top/analytic/robot",
        *(f"{base}/series/{k}" for k in ("x", "y", "theta", "error_position", "error_heading",
                                           "nu", "omega", "voltage", "current", "wheel_speed",
                                           "back_emf", "power")),
        "/reference/series/x", "/reference/series/y", "/reference/series/theta",
        "/info/metrics", "/info/scenario",
    }
    missing = expected - rrd.paths
    assert not missing, f"missing entities: {sorted(missing)}"
    # collision-only wheel spheres are not drawn; the floor is drawn once, not per plant
    assert not any("wheel_contact" in p for p in rrd.paths)
    assert not any(p.endswith("/floor") and p != "/world/floor" for p in rrd.paths)
    assert not any(p.startswith("/events") for p in rrd.paths)  # the run had no events


def test_time_range_and_counts(circle_rrd, circle_short):
    _, rrd = circle_rrd
    _, res, _ = circle_short
    duration = res.time_s[-1]
    n = round(duration * LOG_RATE_HZ) + 1
    for path, col in (("/plants/analytic/series/x", "Scalars:scalars"),
                      ("/plants/analytic/series/voltage", "Scalars:scalars"),
                      ("/plants/analytic/robot/bodies/chassis", "Transform3D:translation"),
                      ("/top/analytic/robot", "Points2D:positions"),
                      ("/world/reference/target", "Points3D:positions")):
        t = rrd.times(path, col)
        assert t.size == n, path
        assert t[0] == 0.0
        assert abs(t[-1] - duration) < 1e-8
        np.testing.assert_allclose(np.diff(t), 1.0 / LOG_RATE_HZ, atol=1e-8)
    # one trail segment per logged sample after the first
    assert rrd.times("/plants/analytic/trail", "LineStrips3D:strips").size == n - 1


def test_series_values_equal_result(circle_rrd, circle_short):
    _, rrd = circle_rrd
    _, res, _ = circle_short
    idx = decimation_indices(res.n_samples, res.control_rate_hz, LOG_RATE_HZ)
    s = "/plants/analytic/series"

    def vals(path):
        return rrd.values(path, "Scalars:scalars")

    np.testing.assert_allclose(vals(f"{s}/x")[:, 0], res.x_m[idx], rtol=RTOL)
    np.testing.assert_allclose(vals(f"{s}/y")[:, 0], res.y_m[idx], rtol=RTOL)
    np.testing.assert_allclose(vals(f"{s}/theta")[:, 0], res.theta_rad[idx], rtol=RTOL)
    np.testing.assert_allclose(vals("/reference/series/x")[:, 0], res.x_ref_m[idx], rtol=RTOL)
    np.testing.assert_allclose(vals("/reference/series/theta")[:, 0], res.theta_ref_rad[idx],
                               rtol=RTOL)
    e = tracking_errors(res)[idx]
    np.testing.assert_allclose(vals(f"{s}/error_position"), e[:, :2], rtol=RTOL, atol=1e-15)
    np.testing.assert_allclose(vals(f"{s}/error_heading")[:, 0], e[:, 2], rtol=RTOL)
    np.testing.assert_allclose(vals(f"{s}/nu"),
                               np.column_stack([res.nu_m_s, res.nu_ref_m_s])[idx], rtol=RTOL)
    np.testing.assert_allclose(vals(f"{s}/omega"),
                               np.column_stack([res.omega_rad_s, res.omega_ref_rad_s])[idx],
                               rtol=RTOL)
    for key, arr in (("voltage", res.voltage_v), ("current", res.current_a),
                     ("wheel_speed", res.wheel_speed_rad_s), ("back_emf", res.back_emf_v),
                     ("power", res.electrical_power_w)):
        np.testing.assert_allclose(vals(f"{s}/{key}"), arr[idx], rtol=RTOL, err_msg=key)
    names = rrd.text(f"{s}/voltage", "SeriesLines:names")
    assert names == ["u right [V]", "u left [V]"]  # units in the series names


def _quat_xyzw_to_yaw(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_body_transforms_follow_planar_pose(circle_rrd, circle_short):
    _, rrd = circle_rrd
    sc, res, _ = circle_short
    idx = decimation_indices(res.n_samples, res.control_rate_hz, LOG_RATE_HZ)
    b = "/plants/analytic/robot/bodies"
    pos = rrd.values(f"{b}/chassis", "Transform3D:translation")[:, 0]
    quat = rrd.values(f"{b}/chassis", "Transform3D:quaternion")[:, 0]
    np.testing.assert_allclose(pos[:, 0], res.x_m[idx], rtol=RTOL, atol=1e-7)
    np.testing.assert_allclose(pos[:, 1], res.y_m[idx], rtol=RTOL, atol=1e-7)
    r_mean = 0.5 * (sc.params.right.wheel_radius_m + sc.params.left.wheel_radius_m)
    np.testing.assert_allclose(pos[:, 2], r_mean, rtol=RTOL)
    np.testing.assert_allclose(quat[:, :2], 0.0, atol=1e-7)  # flat: no roll, no pitch
    dyaw = np.angle(np.exp(1j * (_quat_xyzw_to_yaw(quat) - res.theta_rad[idx])))
    np.testing.assert_allclose(dyaw, 0.0, atol=2e-6)
    # the wheels turn: their rotation relative to the chassis is the integrated wheel speed
    phi = wheel_angles(res)[idx]
    for k, side in enumerate(("right", "left")):
        wq = rrd.values(f"{b}/{side}_wheel", "Transform3D:quaternion")[:, 0].astype(float)
        wp = rrd.values(f"{b}/{side}_wheel", "Transform3D:translation")[:, 0]
        y_sign = -1.0 if side == "right" else 1.0
        off = np.column_stack([-np.sin(res.theta_rad[idx]), np.cos(res.theta_rad[idx])])
        np.testing.assert_allclose(wp[:, :2], np.column_stack([res.x_m, res.y_m])[idx]
                                   + y_sign * sc.params.half_track_m * off, atol=1e-6)
        rel = _relative_pitch(quat.astype(float), wq)
        np.testing.assert_allclose(np.angle(np.exp(1j * (rel - phi[:, k]))), 0.0, atol=5e-6)
    assert np.ptp(phi) > 1.0, "the wheels visibly turn in this run"


def _relative_pitch(q_parent: np.ndarray, q_child: np.ndarray) -> np.ndarray:
    """Angle about the parent's y axis of q_parent⁻¹ · q_child (quaternions x, y, z, w)."""
    def mul(a, b):
        ax, ay, az, aw = a.T
        bx, by, bz, bw = b.T
        return np.column_stack([aw * bx + ax * bw + ay * bz - az * by,
                                aw * by - ax * bz + ay * bw + az * bx,
                                aw * bz + ax * by - ay * bx + az * bw,
                                aw * bw - ax * bx - ay * by - az * bz])
    inv = q_parent * np.array([-1.0, -1.0, -1.0, 1.0])
    r = mul(inv, q_child)
    np.testing.assert_allclose(r[:, [0, 2]], 0.0, atol=1e-6)  # a pure rotation about y
    return 2.0 * np.arctan2(r[:, 1], r[:, 3])


def test_travelled_path_is_linear_in_size(circle_rrd, circle_short):
    _, rrd = circle_rrd
    _, res, _ = circle_short
    idx = decimation_indices(res.n_samples, res.control_rate_hz, LOG_RATE_HZ)
    strips = rrd.strips("/top/analytic/trail", "LineStrips2D:strips")
    assert len(strips) == idx.size - 1
    # every full-rate sample appears once, plus the shared segment ends: N + M − 2 points
    assert sum(len(s) for s in strips) == res.n_samples + idx.size - 2
    xy = np.column_stack([res.x_m, res.y_m])
    for j, s in enumerate(strips):
        np.testing.assert_allclose(s, xy[idx[j]:idx[j + 1] + 1], rtol=RTOL, atol=1e-7)
    ref = rrd.strips("/world/reference/path", "LineStrips3D:strips")
    assert len(ref) == 1 and len(ref[0]) == res.n_samples  # logged once, static


def test_documents_hold_metrics_and_scenario(circle_rrd, circle_short):
    _, rrd = circle_rrd
    sc, _, m = circle_short
    metrics_md = rrd.text("/info/metrics", "TextDocument:text")[0]
    assert "RRMSE X [%]" in metrics_md and "```json" in metrics_md
    assert f"{m['rrmse_percent']['x']:.4g}" in metrics_md
    scen_md = rrd.text("/info/scenario", "TextDocument:text")[0]
    assert Path(sc.source).read_text(encoding="utf-8").strip() in scen_md
    assert "| simulated time [s] | 2 |" in scen_md  # what ran, not only the file
    media = rrd.text("/info/metrics", "TextDocument:media_type")[0]
    assert media == "text/markdown"


def test_compare_puts_both_plants_in_one_recording(compare_rrd):
    _path, rrd, twin, analytic = compare_rrd
    for plant, res in (("mujoco", twin), ("analytic", analytic)):
        base = f"/plants/{plant}"
        assert f"{base}/robot/bodies/chassis" in rrd.paths
        idx = decimation_indices(res.n_samples, res.control_rate_hz, 100.0)
        assert idx.size == 101
        np.testing.assert_allclose(rrd.values(f"{base}/series/x", "Scalars:scalars")[:, 0],
                                   res.x_m[idx], rtol=RTOL)
        pos = rrd.values(f"{base}/robot/bodies/chassis", "Transform3D:translation")[:, 0]
        np.testing.assert_allclose(pos[:, 1], res.y_m[idx], rtol=RTOL, atol=1e-7)
        names = rrd.text(f"{base}/series/x", "SeriesLines:names")
        assert names == [f"x [m] · {plant}"]
    assert "| max abs u [V] |" in rrd.text("/info/metrics", "TextDocument:text")[0]
    assert sum(1 for p in rrd.paths if p.endswith("/floor")) == 1


def test_open_loop_has_no_reference(tmp_path):
    sc = load_scenario("step").with_changes(duration_s=0.5)
    res = run(sc, plant="analytic")
    path = tmp_path / "step.rrd"
    record_results([res], scenario=sc, metrics=scenario_metrics(sc, res), path=path)
    rrd = Rrd(path)
    assert not any("reference" in p for p in rrd.paths)
    assert "/plants/analytic/series/error_position" not in rrd.paths
    nu = rrd.values("/plants/analytic/series/nu", "Scalars:scalars")
    assert nu.shape == (26, 1) and np.all(np.isfinite(nu))
    assert "step voltage [V]" in rrd.text("/info/metrics", "TextDocument:text")[0]


def test_events_on_the_timeline(tmp_path, circle_short):
    sc, res, m = circle_short
    ev = (Event(0.5, "payload", "5 kg payload added"), Event(1.25, "fault", "right motor weak"),
          Event(1.252, "fault_end", "end of: right motor weak"))
    res = dataclasses.replace(res, events=ev)
    path = tmp_path / "events.rrd"
    record_results([res], scenario=sc, metrics=m, path=path)
    rrd = Rrd(path)
    np.testing.assert_allclose(rrd.times("/events", "TextLog:text"), [0.5, 1.25, 1.252],
                               atol=1e-9)
    texts = rrd.text("/events", "TextLog:text")
    assert "payload" in texts[0] and "right motor weak" in texts[1]
    # markers at the robot's position; events at (nearly) one spot share a marker
    np.testing.assert_allclose(rrd.times("/top/analytic/events", "Points2D:positions"),
                               [0.5, 1.25], atol=1e-9)
    labels = rrd.text("/top/analytic/events", "Points2D:labels")
    # short labels (a label runs off the top view's edge near it): a fault and its end as one
    assert labels == ["payload 0.5 s", "fault 1.25–1.252 s"]
    j = np.searchsorted(res.time_s, 0.5)
    np.testing.assert_allclose(rrd.values("/top/analytic/events", "Points2D:positions")[0, 0],
                               [res.x_m[j], res.y_m[j]], rtol=RTOL)
    assert "0.5 s: payload" in rrd.text("/info/metrics", "TextDocument:text")[0]


def test_built_in_code_scenario_gets_a_summary(tmp_path, circle_short):
    sc, res, m = circle_short
    sc = sc.with_changes(source=None)
    path = tmp_path / "code.rrd"
    record_results([res], scenario=sc, metrics=m, path=path)
    md = Rrd(path).text("/info/scenario", "TextDocument:text")[0]
    assert "Built in code" in md and "duration_s" in md


def test_failed_recording_leaves_no_file(tmp_path, monkeypatch, circle_short):
    sc, res, m = circle_short
    target = tmp_path / "x.rrd"
    target.write_bytes(b"previous good file")

    def boom(*args, **kwargs):
        raise RuntimeError("interrupted")

    monkeypatch.setattr(record, "log_results", boom)
    with pytest.raises(RuntimeError):
        record_results([res], scenario=sc, metrics=m, path=target)
    assert target.read_bytes() == b"previous good file"
    assert [p.name for p in tmp_path.iterdir()] == ["x.rrd"]


def test_no_sink_does_nothing(circle_short):
    sc, res, m = circle_short
    assert record_results([res], scenario=sc, metrics=m) is None


def test_physics_does_not_import_rerun():
    code = ("import sys; import ddwmr_twin, ddwmr_twin.sim.loop, ddwmr_twin.plants.mujoco.plant, "
            "ddwmr_twin.cli.main, ddwmr_twin.sinks.plots.run, ddwmr_twin.sinks.rerun.viewer; "
            "ddwmr_twin.sinks.rerun.viewer.viewer_url('9877'); "
            "assert 'rerun' not in sys.modules, 'rerun imported'")
    out = subprocess.run([__import__("sys").executable, "-c", code], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr


# -------------------------------------------------------------------------------- live


def test_live_stream_and_file_at_once(tmp_path, circle_short):
    """--record and --connect together: a headless `rerun --save` stands in for a viewer."""
    sc, res, m = circle_short
    live = tmp_path / "live.rrd"
    path = tmp_path / "file.rrd"
    with rerun_receiver(live, like=path) as port:
        record_results([res], scenario=sc, metrics=m, path=path,
                       connect=f"rerun+http://127.0.0.1:{port}/proxy")
    got, ref = Rrd(live), Rrd(path)
    assert ref.paths - {"/__properties"} <= got.paths
    for p in ("/plants/analytic/series/x", "/plants/analytic/robot/bodies/chassis",
              "/plants/analytic/trail"):
        assert got.rows[p] == ref.rows[p], p


def test_unreachable_viewer_is_reported_and_file_still_written(tmp_path, circle_short):
    sc, res, m = circle_short
    path = tmp_path / "x.rrd"
    with pytest.raises(viewer.ViewerConnectionError, match="was written"):
        record_results([res], scenario=sc, metrics=m, path=path,
                       connect=f"rerun+http://127.0.0.1:{free_port()}/proxy")
    assert "/plants/analytic/series/x" in Rrd(path).paths


@pytest.mark.parametrize("given, url", [
    ("", "rerun+http://127.0.0.1:9876/proxy"),
    ("9877", "rerun+http://127.0.0.1:9877/proxy"),
    ("rerun+http://10.0.0.2:9000/proxy", "rerun+http://10.0.0.2:9000/proxy"),
    ("rerun://viewer.example/proxy", "rerun://viewer.example/proxy"),
])
def test_viewer_url(given, url):
    assert viewer.viewer_url(given) == url


@pytest.mark.parametrize("bad", ["foo", "http://127.0.0.1:9876/proxy",
                                 "rerun+http://127.0.0.1:9876", "99999",
                                 "rerun+http://127.0.0.1:notaport/proxy"])
def test_viewer_url_refuses_non_grpc(bad):
    with pytest.raises(OutputError, match="--connect"):
        viewer.viewer_url(bad)


# --------------------------------------------------------------------------------- CLI


def test_cli_record_end_to_end(tmp_path):
    path = tmp_path / "run.rrd"
    rc = main(["circle", "--plant", "analytic", "--duration", "1", "--record", str(path),
               "--log-rate", "25", "--quiet"])
    assert rc == 0
    rrd = Rrd(path)
    assert rrd.times("/plants/analytic/series/x", "Scalars:scalars").size == 26
    assert not list(tmp_path.glob(".*.part"))


@pytest.mark.parametrize("option, where", [
    ("--record", "/nonexistent/dir/x.rrd"),
    ("--record", "{tmp}/afile/x.rrd"),
    ("--record", "{tmp}/x.txt"),
    ("--plots", "{tmp}/afile/sub"),
    ("--plots", "{tmp}/afile"),
])
def test_unwritable_output_fails_before_the_run(tmp_path, monkeypatch, capsys, option, where):
    (tmp_path / "afile").write_text("a regular file")
    target = where.format(tmp=tmp_path)
    ran = []

    def no_run(*args, **kwargs):
        ran.append(True)
        raise AssertionError("the simulation must not start")

    monkeypatch.setattr("ddwmr_twin.sim.loop.run", no_run)
    monkeypatch.setattr("ddwmr_twin.api.run", no_run)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["circle", option, target, "--quiet"]) == 2
    assert not ran
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and option in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before
    assert not Path(target).exists() or (Path(target).is_file() and target.endswith("afile"))


def test_record_results_refuses_bad_input(circle_short):
    sc, res, m = circle_short
    with pytest.raises(ValueError):
        record.log_results(None, [], scenario=sc)  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        record.log_results(None, [res, res], scenario=sc)  # type: ignore[arg-type]
    with pytest.raises(OutputError):
        record_results([res], scenario=sc, metrics=m, path=Path("/nonexistent/dir/x.rrd"))
    assert math.isfinite(res.time_s[-1])


def test_live_connect_streams_incrementally_while_simulating(tmp_path):
    """--connect streams the run while it is simulated: the viewer receives the series in
    many pieces (one per 0.2 s of simulated time), and in the end the same rows as the file."""
    from rerun.chunk import RrdReader

    live = tmp_path / "live.rrd"
    path = tmp_path / "file.rrd"
    with rerun_receiver(live, like=path) as port:
        code = main(["circle", "--plant", "analytic", "--duration", "2", "--quiet",
                     "--record", str(path), "--connect", str(port)])
        assert code == 0

    def timed(rrd: Path, entity: str) -> tuple[int, int]:
        """(rows on the sim_time timeline, chunks holding them) of ``entity``."""
        rows = pieces = 0
        for ch in RrdReader(str(rrd)).stream():
            if ch.entity_path == entity and TIMELINE in ch.to_record_batch().schema.names:
                rows += ch.num_rows
                pieces += 1
        return rows, pieces

    for p in ("/plants/analytic/series/x", "/plants/analytic/robot/bodies/chassis",
              "/plants/analytic/series/voltage", "/top/analytic/trail"):
        assert timed(live, p)[0] == timed(path, p)[0], p
    # 2 s in 0.2 s observer periods: ~10 pieces, not one
    assert timed(live, "/plants/analytic/series/x")[1] >= 5
