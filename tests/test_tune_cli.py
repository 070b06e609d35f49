"""``python -m ddwmr_twin tune``: bad input (exit 2, one line, nothing written), a whole
tuning on the MuJoCo twin whose tuned.toml runs, a refusal that writes only the report, the
tuned scenario file itself."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from rrd_reader import Rrd

from ddwmr_twin.cli.main import main
from ddwmr_twin.controllers import registry
from ddwmr_twin.io.scenario_toml import params_table, tuned_scenario_text
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.sim.scenario import load_scenario

SHORT = """# a short eight: the start off the path
name = "short"
duration_s = 2.0
[initial_pose]
x_m = 0.3
y_m = 0.0
theta_rad = 0.8
[reference]
type = "eight"
center_m = [0.5, 0.3]
amplitude_m = [0.7, 0.7]
period_s = 30.0
[controller]
rate_hz = 500.0   # the control rate
"""
FAST = ["--samples", "2", "--validate-samples", "2", "--popsize", "3", "--generations", "1",
        "--tune", "inner_poles", "--seed", "5", "--no-progress"]


@pytest.fixture()
def short(tmp_path: Path) -> Path:
    p = tmp_path / "short.toml"
    p.write_text(SHORT, encoding="utf-8")
    return p


def _err(capsys) -> list[str]:
    return capsys.readouterr().err.strip().splitlines()


@pytest.mark.parametrize("extra, word", [
    (["--objective", "fastest"], "invalid choice: 'fastest'"),
    (["--validate-seed", "5"], "must differ from --seed 5"),
    (["--energy-weight", "2"], "--energy-weight 2 must be within [0, 1]"),
    (["--tune", "wheel_gain"], "--tune 'wheel_gain' is not a tunable"),
    (["--controller", "mpc"], "declares no tunables"),
    (["--export", "gains.txt"], "must end in .json or .h"),
    (["--spread", "1.5"], "--spread = 1.5 must be below 1"),
    (["--resume"], "nothing to resume"),
    (["--params", "missing.toml"], "--params 'missing.toml' does not exist"),
    (["--json", "nodir/r.json"], "folder 'nodir' does not exist"),
])
def test_bad_input_exits_2_with_one_line_and_writes_nothing(
        short: Path, tmp_path: Path, capsys, monkeypatch, extra, word) -> None:
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["tune", str(short), "--out", "tuned.toml", *FAST, *extra]) == 2
    err = _err(capsys)
    assert len(err) == 1 and word in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_out_must_be_a_toml_file_and_an_open_loop_scenario_is_refused(
        short: Path, tmp_path: Path, capsys) -> None:
    assert main(["tune", str(short), "--out", str(tmp_path / "t.json")]) == 2
    assert "must end in .toml" in _err(capsys)[0]
    assert main(["tune", "step", "--out", str(tmp_path / "t.toml")]) == 2
    assert "needs a tracking scenario" in _err(capsys)[0]


def test_tune_writes_a_runnable_tuned_scenario_and_its_exports(
        short: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    # a calibrated robot: a fit's [parameters] table over the scenario's
    (tmp_path / "fit.toml").write_text("[parameters]\nchassis_mass_kg = 18.5\n"
                                       "[parameters.right]\nresistance_ohm = 0.8\n")
    code = main(["tune", str(short), "--out", "tuned.toml", *FAST, "--json", "report.json",
                 "--export", "gains.json", "--export", "gains.h", "--record", "tune.rrd",
                 "--params", "fit.toml"])
    err = capsys.readouterr().err
    assert code == 0, err
    report = json.loads(Path("report.json").read_text(encoding="utf-8"))
    assert report["accepted"], report["reasons"]
    tuned = [t["tuned"] for t in report["tunables"]]
    # the tuned file: the input (its comments kept), the tuned keys marked, how they came
    text = Path("tuned.toml").read_text(encoding="utf-8")
    assert "# a short eight: the start off the path" in text
    assert "rate_hz = 500.0   # the control rate" in text
    assert "# tuned; was [-50.0, -52.0, -80.0, -84.0, -120.0, -124.0]" in text
    assert "Gains tuned by ddwmr-twin" in text and "held out (2 samples" in text
    sc = load_scenario(tmp_path / "tuned.toml")
    assert list(sc.controller.inner_poles) == tuned
    assert sc.params == PAPER_PARAMS.with_overrides({"chassis_mass_kg": 18.5,
                                                     "right": {"resistance_ohm": 0.8}})
    # it runs, and does what the report says the tuned gains did on the nominal plant
    assert main([str(tmp_path / "tuned.toml"), "--json", "run.json", "--quiet"]) == 0
    run = json.loads(Path("run.json").read_text(encoding="utf-8"))
    assert run["rrmse_percent"]["x"] == report["validation"]["tuned"]["nominal"]["rrmse_x"]
    # the exports are the tuned controller's
    ctrl, _ = registry.build(sc)
    gains = json.loads(Path("gains.json").read_text(encoding="utf-8"))
    np.testing.assert_array_equal(gains["inner"]["k1"], ctrl.inner.k1)
    assert "ddwmr_update" in Path("gains.h").read_text(encoding="utf-8")
    # the recording: both robots, and the search's progress, one row per candidate
    rrd = Rrd(tmp_path / "tune.rrd")
    assert {"/plants/start/series/x", "/plants/tuned/series/x", "/tuning/objective"} <= \
        rrd.paths
    # (and one static row: the series' names and colours)
    assert rrd.rows["/tuning/objective"] == report["search"]["evaluations"] + 1
    # the journals are gone, and the outputs were announced
    assert not list(tmp_path.glob("*.jsonl"))
    for name in ("tuned.toml", "gains.json", "gains.h", "report.json", "tune.rrd"):
        assert f"wrote {name}" in err


def test_gains_not_better_are_refused_and_only_the_report_is_written(
        short: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    args = ["tune", str(short), "--out", "tuned.toml", *FAST, "--generations", "0",
            "--json", "report.json", "--export", "gains.h", "--plant", "analytic"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "refused" in err and "no gains better" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.json", "short.toml"]
    assert json.loads(Path("report.json").read_text(encoding="utf-8"))["accepted"] is False


def test_tuned_scenario_text_renames_a_controller_file_and_writes_the_parameters(
        tmp_path: Path) -> None:
    src = tmp_path / "in" / "s.toml"
    src.parent.mkdir()
    src.write_text(SHORT, encoding="utf-8")
    out = tmp_path / "out" / "t.toml"
    drawn = PAPER_PARAMS.with_overrides({"chassis_mass_kg": 21.5,
                                         "right": {"resistance_ohm": 0.81}})
    text = tuned_scenario_text(src, out, controller={"type": "ctl/my.py:Mine",
                                                     "outer_poles": (-4.0, -7.5)},
                               previous={"outer_poles": (-5.0, -6.0)}, params=drawn,
                               comments=["made here"])
    data = tomllib.loads(text)
    assert data["controller"]["type"] == "../in/ctl/my.py:Mine"
    assert data["controller"]["outer_poles"] == [-4.0, -7.5]
    assert PAPER_PARAMS.with_overrides(data["parameters"]) == drawn
    assert text.startswith("# made here\n")
    assert PAPER_PARAMS.with_overrides(params_table(PAPER_PARAMS)) == PAPER_PARAMS


def test_sigterm_keeps_the_journal_and_resume_finishes(short: Path, tmp_path: Path) -> None:
    """A tuning killed with SIGTERM says how to resume (exit 143, the journal kept); the
    command it gives finishes the tuning (exit 0) and removes the journal."""
    import signal
    import subprocess
    import sys
    import time

    args = [sys.executable, "-m", "ddwmr_twin", "tune", str(short), "--out", "t.toml", *FAST,
            "--plant", "analytic", "--generations", "3", "--json", "r.json"]
    proc = subprocess.Popen(args, cwd=tmp_path, stderr=subprocess.PIPE, text=True)
    journal = tmp_path / "t.toml.tune.jsonl"
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and len(journal.read_bytes().splitlines()) >= 3:  # 2 evaluated
            break
        time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    line = err.strip().splitlines()[-1]
    assert "interrupted (SIGTERM)" in line and "--resume" in line
    assert journal.exists() and not (tmp_path / "t.toml").exists()
    resume = subprocess.run([*args, "--resume"], cwd=tmp_path, capture_output=True,
                            text=True, timeout=900)
    assert resume.returncode == 0, resume.stderr
    assert not journal.exists() and (tmp_path / "r.json").exists()
