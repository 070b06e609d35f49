"""The command line: exit codes, one-line messages, no traceback, nothing half-written."""

from __future__ import annotations

import json
import subprocess
import sys

import control
import numpy as np
import pytest

from ddwmr_twin.cli.main import main
from ddwmr_twin.model.linear_model import motor_chassis_ss
from ddwmr_twin.model.names import DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import PAPER_PARAMS


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ddwmr_twin", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_help_and_list():
    assert _cli("--help").returncode == 0
    out = _cli("--list")
    assert out.returncode == 0
    for name in ("circle", "eight", "step"):
        assert name in out.stdout


def _bad(tmp_path, text: str) -> str:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return str(p)


GOOD = """
mode = "tracking"
duration_s = 1.0
[reference]
type = "circle"
[plant]
type = "analytic"
"""


@pytest.mark.parametrize("text, word", [
    ("this is = not toml [", "not valid TOML"),
    ("bogus = 1\n" + GOOD, "unknown key 'bogus'"),
    (GOOD + "\nbogus = 1\n", "unknown key 'plant.bogus'"),
    (GOOD.replace("circle", "square"), "reference.type 'square'"),
    (GOOD + "\n[parameters]\nchassis_mass_kg = -3.0\n", "chassis_mass_kg"),
    (GOOD + "\n[parameters]\nchassis_mass_kg = nan\n", "chassis_mass_kg"),
    (GOOD + "\n[parameters.right]\nwheel_radius_m = 0.0\n", "wheel_radius_m"),
    (GOOD + "\n[parameters]\nmotor = 1\n", "unknown parameter 'motor'"),
    (GOOD.replace("duration_s = 1.0", "duration_s = inf"), "duration_s"),
    (GOOD.replace("duration_s = 1.0", "duration_s = 1.0001"), "whole number"),
    (GOOD + "\n[controller]\nouter_poles = [1.0, 2.0]\n", "outer_poles"),
    (GOOD.replace('type = "analytic"', 'type = "gazebo"'), "plant.type 'gazebo'"),
])
def test_bad_scenario_file_exit_2_one_line(tmp_path, text, word):
    out = _cli(_bad(tmp_path, text), "--json", str(tmp_path / "m.json"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and word in lines[0], out.stderr
    assert "Traceback" not in out.stderr
    assert not (tmp_path / "m.json").exists()


@pytest.mark.parametrize("args, word", [
    (["nope"], "unknown scenario 'nope'"),
    (["circle", "--plant", "gazebo"], "--plant"),
    (["circle", "--duration", "-1"], "--duration"),
    (["circle", "--duration", "nan"], "--duration"),
    (["circle", "--duration", "0.0031"], "whole number"),
    (["circle", "--json", "/nonexistent-dir/m.json"], "does not exist"),
    (["circle", "--compare", "--plant", "analytic"], "--compare"),
    ([], "scenario is required"),
])
def test_bad_arguments_exit_2(capsys, args, word):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]


def test_json_keys_and_determinism(tmp_path):
    """Same inputs give the same numbers, bit for bit (wall time aside)."""
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for path in (a, b):
        assert main(["eight", "--duration", "4", "--json", str(path), "--quiet"]) == 0
    ja, jb = json.loads(a.read_text()), json.loads(b.read_text())
    for j in (ja, jb):
        j.pop("wall_time_s")
    assert ja == jb
    for key in ("scenario", "plant", "rrmse_percent", "steady_rmse", "max_abs_voltage_v",
                "physics_timestep_s", "control_rate_hz", "sim_time_s"):
        assert key in ja
    assert set(ja["rrmse_percent"]) == {"x", "y", "theta"}
    assert ja["plant"] == "mujoco" and ja["physics_timestep_s"] == DEFAULT_TIMESTEP_S


def test_compare_json_has_agreement_and_analytic(tmp_path):
    path = tmp_path / "c.json"
    assert main(["circle", "--compare", "--duration", "3", "--json", str(path), "--quiet"]) == 0
    j = json.loads(path.read_text())
    assert set(j["agreement"]) >= {"position_rms_m", "position_max_m", "theta_rms_rad"}
    assert j["analytic"]["plant"] == "analytic"


def test_step_scenario_reports_step_response(tmp_path):
    """The analytic plant is eq. (4) discretised exactly, so its 1 V step sampled every 2 ms
    is python-control's step response of the ZOH model: peak and final values per volt."""
    path = tmp_path / "s.json"
    assert main(["step", "--plant", "analytic", "--json", str(path), "--quiet"]) == 0
    sr = json.loads(path.read_text())["step_response"]
    sysd = control.c2d(motor_chassis_ss(PAPER_PARAMS), 0.002, method="zoh")
    resp = control.step_response(sysd, T=np.arange(0.0, 3.0 + 1e-9, 0.002), input=0)
    nu, omega = np.asarray(resp.outputs)[:, 0, :]         # outputs × input u_R × time
    assert sr["step_voltage_v"] == 1.0
    assert sr["v_peak"] == pytest.approx(nu.max(), rel=1e-9)
    assert sr["v_final"] == pytest.approx(nu[-1], rel=1e-9)
    assert sr["omega_peak"] == pytest.approx(omega.max(), rel=1e-9)
    assert sr["omega_final"] == pytest.approx(omega[-1], rel=1e-9)
    # 3 s is 66 time constants of the slowest pole (22 rad/s): the final values are the DC
    # gains (the paper's Fig. 12 peak 0.0317 m/s is close to ours: docs/model.md)
    gain = control.dcgain(motor_chassis_ss(PAPER_PARAMS))
    assert sr["v_final"] == pytest.approx(gain[0, 0], rel=1e-9)
    assert sr["omega_final"] == pytest.approx(gain[1, 0], rel=1e-9)


def test_runs_from_another_working_directory(tmp_path):
    out = _cli("step", "--plant", "analytic", "--quiet", cwd=tmp_path)
    assert out.returncode == 0, out.stderr


def test_readme_main_command_records_a_valid_file_on_the_twin(tmp_path):
    """README's main job, verbatim but shortened: the circle on the MuJoCo twin, recorded;
    the file passes ``rerun rrd verify`` (the rerun CLI ships with rerun-sdk)."""
    out = tmp_path / "out.rrd"
    res = _cli("circle", "--record", str(out), "--duration", "2", "--quiet", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    verify = subprocess.run(["rerun", "rrd", "verify", str(out)], capture_output=True,
                            text=True, timeout=300)
    assert verify.returncode == 0, verify.stdout + verify.stderr


def test_installed_wheel_runs_outside_the_repository_on_its_packaged_model(tmp_path):
    """The wheel (built from pyproject.toml), installed into a folder of its own and run from
    another directory, loads the model and scenarios it packages."""
    import pathlib

    repo = pathlib.Path(__file__).resolve().parents[1]
    wheels = tmp_path / "wheels"
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w",
                            str(wheels), str(repo)], capture_output=True, text=True,
                           timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    (wheel,) = wheels.glob("ddwmr_twin-*.whl")
    site = tmp_path / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--target",
                           str(site), str(wheel)], capture_output=True, text=True, timeout=600)
    assert inst.returncode == 0, inst.stdout + inst.stderr
    work = tmp_path / "elsewhere"
    work.mkdir()
    code = ("import ddwmr_twin, sys; from ddwmr_twin.io.resources import model_path; "
            "print(ddwmr_twin.__file__); print(model_path()); "
            "sys.exit(ddwmr_twin.cli.main.main(['circle', '--duration', '3', '--quiet']))")
    env = {k: v for k, v in __import__("os").environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    res = subprocess.run([sys.executable, "-c", "import ddwmr_twin.cli.main; " + code],
                         capture_output=True, text=True, cwd=work, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    where, model = res.stdout.splitlines()[:2]
    assert where.startswith(str(site)) and model.startswith(str(site)), res.stdout
