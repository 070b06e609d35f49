"""Bring your own controller: the interface, the registry, and a faulty controller's errors."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from ddwmr_twin.cli.main import main
from ddwmr_twin.controllers.cascaded import CascadedController
from ddwmr_twin.controllers.registry import build, resolve
from ddwmr_twin.errors import ControllerError, ScenarioError
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "my_controller.py"

BASE = """
mode = "tracking"
duration_s = {duration}
[initial_pose]
x_m = 0.8
y_m = 0.0
[reference]
type = "circle"
[plant]
type = "analytic"
[controller]
type = "{type}"
"""


def _scenario_file(folder: Path, type_text: str, *, duration: float = 2.0,
                   extra: str = "") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "sc.toml"
    path.write_text(BASE.format(duration=duration, type=type_text) + extra)
    return path


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ddwmr_twin", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_paper_type_is_the_cascaded_controller_bit_for_bit():
    """type = "paper" (the default) is exactly the paper's CascadedController driven
    period by period: an oracle loop written out here gives the same samples, bit for bit."""
    sc = load_scenario("circle").with_changes(duration_s=2.0)
    res = run(sc, plant="analytic")
    ctrl = CascadedController(sc.params, sc.reference, sc.controller)
    ctrl.reset()
    plant = AnalyticPlant(sc.params)
    plant.reset(sc.initial_pose)
    ts = sc.controller.period_s
    xs, us = [], []
    for k in range(round(sc.duration_s / ts)):
        r = plant.read()
        xs.append(r.x_m)
        u = plant.set_voltage(*ctrl.update(k * ts, r))
        us.append(u)
        plant.advance(ts)
    np.testing.assert_array_equal(res.x_m[:-1], xs)
    np.testing.assert_array_equal(res.voltage_v[:-1], us)
    assert res.info["controller"] == {"type": "paper", "class": "CascadedController",
                                      "source": None}


def test_user_controller_file_is_loaded_relative_to_the_scenario_file(tmp_path):
    """A scenario names examples/my_controller.py by a path relative to itself; the run,
    started from another folder, loads that file, says so, and tracks the circle."""
    folder = tmp_path / "project" / "scenarios"
    (folder / "ctrl").mkdir(parents=True)
    shutil.copy(EXAMPLE, folder / "ctrl" / "my_controller.py")
    sc = _scenario_file(folder, "ctrl/my_controller.py:MyController", duration=8.0,
                        extra="[controller.options]\nk_position_1_s = 4.0\n")
    out_json = tmp_path / "m.json"
    other = tmp_path / "elsewhere"
    other.mkdir()
    out = _cli(str(sc), "--json", str(out_json), "--quiet", cwd=other)
    assert out.returncode == 0, out.stderr
    loaded = (folder / "ctrl" / "my_controller.py").resolve()
    assert f"loaded from {loaded}" in out.stderr
    m = json.loads(out_json.read_text())
    assert m["controller"] == "ctrl/my_controller.py:MyController"
    # the example follows a point 5 cm ahead: on a 0.7 m circle the axle runs ~b²/2R inside
    assert m["steady_rmse"]["position_m"] < 0.005
    assert m["final_error"]["position_m"] < 0.005


def test_module_class_type_is_the_same_as_the_builtin():
    sc = load_scenario("circle").with_changes(duration_s=1.0)
    ctrl = sc.controller
    a = run(sc.with_changes(controller=type(ctrl)(type="kanayama")), plant="analytic")
    b = run(sc.with_changes(controller=type(ctrl)(
        type="ddwmr_twin.controllers.kanayama:KanayamaController")), plant="analytic")
    np.testing.assert_array_equal(a.x_m, b.x_m)
    assert b.info["controller"]["source"].endswith("kanayama.py")


def test_cli_controller_flag_overrides_the_scenario_and_paths_are_from_cwd(tmp_path):
    shutil.copy(EXAMPLE, tmp_path / "mine.py")
    out_json = tmp_path / "m.json"
    out = _cli("circle", "--plant", "analytic", "--duration", "1", "--controller",
               "mine.py:MyController", "--json", str(out_json), "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert json.loads(out_json.read_text())["controller"].endswith("mine.py:MyController")


FAULTY = """
import math

class Raises:
    def __init__(self, *, params, reference, rate_hz, options):
        self.ts = 1.0 / rate_hz
    def update(self, t_s, reading):
        if t_s >= 0.5:
            raise ZeroDivisionError("boom")
        return 1.0, 1.0

class NotFinite:
    def __init__(self, *, params, reference, rate_hz, options):
        pass
    def update(self, t_s, reading):
        return (math.nan, 0.0) if t_s >= 0.25 else (0.0, 0.0)

class Scalar:
    def __init__(self, *, params, reference, rate_hz, options):
        pass
    def update(self, t_s, reading):
        return 3.0

class BadInit:
    def __init__(self, *, params, reference, rate_hz, options):
        raise RuntimeError("no gains")
    def update(self, t_s, reading):
        return 0.0, 0.0

class BadRefs:
    nu_ref = "fast"
    omega_ref = 0.0
    def __init__(self, *, params, reference, rate_hz, options):
        pass
    def update(self, t_s, reading):
        return 0.0, 0.0

class NoUpdate:
    def __init__(self, **kw):
        pass
"""


@pytest.mark.parametrize("cls, words", [
    ("Raises", ["faulty.py:Raises", "t = 0.5000 s", "ZeroDivisionError: boom"]),
    ("NotFinite", ["faulty.py:NotFinite", "t = 0.2500 s", "nan"]),
    ("Scalar", ["faulty.py:Scalar", "t = 0.0000 s", "returned 3.0"]),
    ("BadInit", ["faulty.py:BadInit", "construction", "RuntimeError: no gains"]),
    ("BadRefs", ["faulty.py:BadRefs", "nu_ref"]),
])
def test_faulty_user_controller_ends_the_run_exit_1_naming_it_and_the_time(tmp_path, capsys,
                                                                           cls, words):
    (tmp_path / "faulty.py").write_text(FAULTY)
    sc = _scenario_file(tmp_path, f"faulty.py:{cls}")
    out_json = tmp_path / "m.json"
    assert main([str(sc), "--json", str(out_json)]) == 1
    stderr = capsys.readouterr().err
    err = [ln for ln in stderr.strip().splitlines() if "error" in ln]
    assert len(err) == 1 and all(w in err[0] for w in words), stderr
    assert not out_json.exists()


def test_faulty_controller_stops_a_study_with_exit_1(tmp_path):
    (tmp_path / "faulty.py").write_text(FAULTY)
    sc = _scenario_file(tmp_path, "faulty.py:Raises", duration=1.0)
    out = _cli(str(sc), "--samples", "2", "--workers", "2", "--no-progress", cwd=tmp_path)
    assert out.returncode == 1, out.stderr
    assert "faulty.py:Raises" in out.stderr and "t = 0.5000 s" in out.stderr
    assert "Traceback" not in out.stderr


def test_controller_error_survives_pickling_with_its_attributes():
    import pickle

    e = pickle.loads(pickle.dumps(ControllerError("x failed", controller="x", time_s=1.5)))
    assert (str(e), e.controller, e.time_s) == ("x failed", "x", 1.5)


@pytest.mark.parametrize("type_text, extra, word", [
    ("nope", "", "controller.type 'nope' is unknown; accepted: paper, kanayama, mpc"),
    ("missing.py:C", "", "does not exist"),
    ("faulty.py:Absent", "", "has no class 'Absent'; it defines BadInit"),
    ("faulty.py:NoUpdate", "", "has no update(t_s, reading) method"),
    ("broken.py:C", "", "importing"),
    ("no_such_module_xyz:C", "", "cannot import module 'no_such_module_xyz'"),
    ("paper", "[controller.options]\nk = 1\n", "[controller.options] is for the other"),
    ("kanayama", "[controller.options]\nk_z = 1\n",
     "unknown key 'controller.options.k_z' for the kanayama controller; accepted: k_x"),
    ("kanayama", "[controller.options]\nk_x = -1\n", "controller.options.k_x"),
    ("mpc", "[controller.options]\nsolve_rate_hz = 300.0\n", "must divide the control rate"),
    ("mpc", "[controller.options]\nsolver = \"magic\"\n", "controller.options.solver"),
])
def test_bad_controller_type_or_options_exit_2_one_line(tmp_path, capsys, type_text, extra,
                                                        word):
    (tmp_path / "faulty.py").write_text(FAULTY)
    (tmp_path / "broken.py").write_text("def (:\n")
    sc = _scenario_file(tmp_path, type_text, extra=extra)
    out_json = tmp_path / "m.json"
    assert main([str(sc), "--json", str(out_json)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], lines
    assert not out_json.exists()


@pytest.mark.parametrize("args, words", [
    (["circle", "--controller", "x.py:Nope"], ["--controller 'x.py:Nope'", "does not exist"]),
    (["circle", "--controller", "lqr"], ["--controller 'lqr' is unknown", "kanayama"]),
    (["step", "--controller", "mpc"], ["--controller", "open_loop"]),
])
def test_bad_controller_flag_exit_2(capsys, args, words):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in words), err


def test_user_controller_without_optional_parts_runs_and_reports_nan_references(tmp_path):
    (tmp_path / "plain.py").write_text(textwrap.dedent("""
        class Plain:
            def __init__(self, *, params, reference, rate_hz, options):
                self.gain = options["gain_v"]
            def update(self, t_s, reading):
                return self.gain, self.gain
    """))
    sc = scenario_from_dict({"mode": "tracking", "duration_s": 1.0,
                             "reference": {"type": "circle"}, "plant": {"type": "analytic"},
                             "controller": {"type": str(tmp_path / "plain.py") + ":Plain",
                                            "options": {"gain_v": 2.0}}})
    res = run(sc)
    assert np.all(np.isnan(res.nu_ref_m_s)) and np.all(np.isnan(res.omega_ref_rad_s))
    assert np.all(res.voltage_v[:-1] == 2.0)
    # 2 V on both sides drives straight ahead: the speed is the DC gain of eq. (4)
    import control

    from ddwmr_twin.model.linear_model import motor_chassis_ss

    nu_ss = float((control.dcgain(motor_chassis_ss(sc.params)) @ [2.0, 2.0])[0])
    assert res.nu_m_s[-1] == pytest.approx(nu_ss, rel=0.02)
    assert math.isclose(res.theta_rad[-1], 0.0, abs_tol=1e-12)


def test_resolve_caches_a_file_and_reloads_it_when_it_changes(tmp_path):
    p = tmp_path / "c.py"
    p.write_text("class C:\n    V = 1\n    def update(self, t, r):\n        return 0, 0\n")
    a = resolve(f"{p}:C")
    assert resolve(f"{p}:C").cls is a.cls
    p.write_text("class C:\n    V = 2\n    def update(self, t, r):\n        return 0, 0\n\n")
    assert resolve(f"{p}:C").cls.V == 2


def test_build_refuses_bad_builtin_options_as_scenario_error():
    sc = scenario_from_dict({"mode": "tracking", "reference": {"type": "circle"},
                             "controller": {"type": "kanayama",
                                            "options": {"inner_poles": [1, 2, 3, 4, 5, 6]}}})
    with pytest.raises(ScenarioError, match=r"controller\.options\.inner_poles"):
        build(sc)


def test_the_documented_example_is_the_shipped_file():
    """docs/controllers.md shows examples/my_controller.py in full, as it is."""
    doc = (EXAMPLE.parents[1] / "docs" / "controllers.md").read_text(encoding="utf-8")
    section = doc.split("### A complete example", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    assert code == EXAMPLE.read_text(encoding="utf-8")


def test_study_and_replay_run_the_chosen_controller(tmp_path, capsys):
    """--controller reaches the study's workers and the replay of one sample: sample 1
    replayed alone equals sample 1 of the study, bit for bit, and differs from the paper's."""
    study, one, paper = tmp_path / "s.json", tmp_path / "one.json", tmp_path / "p.json"
    base = ["circle", "--plant", "analytic", "--duration", "1", "--samples", "2", "--quiet",
            "--no-progress"]
    assert main([*base, "--controller", "kanayama", "--workers", "2", "--json",
                 str(study)]) == 0
    assert main([*base, "--controller", "kanayama", "--sample", "1", "--json", str(one)]) == 0
    assert main([*base, "--sample", "1", "--json", str(paper)]) == 0
    s, o, p = (json.loads(f.read_text()) for f in (study, one, paper))
    assert o["controller"] == "kanayama" and p["controller"] == "paper"
    assert s["per_sample"][1]["rrmse_percent"] == o["rrmse_percent"] != p["rrmse_percent"]
    capsys.readouterr()
