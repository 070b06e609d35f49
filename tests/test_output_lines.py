"""Every command says what it wrote (one ``wrote PATH (what, size)`` line per output, on
stderr, after the summary) and tries every output path before it runs anything: an unwritable
one is exit 2 with one line, nothing run and nothing written."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

from ddwmr_twin.cli.main import main
from ddwmr_twin.io.format import format_bytes

UNWRITABLE = Path("/sys")
"""A folder no process may create files in (sysfs refuses even root, who passes os.access)."""


def _wrote(err: str) -> dict[str, str]:
    """The ``wrote`` lines of ``err`` by the path they name."""
    out = {}
    for line in err.splitlines():
        m = re.match(r"wrote (?:\d+ PNG figures? into )?(\S+) ", line)
        if m:
            out[m.group(1)] = line
    return out


def _says(lines: dict[str, str], path: Path, what: str) -> None:
    line = lines.get(str(path))
    assert line is not None, f"no 'wrote' line for {path}: {lines}"
    assert what in line, line
    if path.is_file():   # the size quoted is the file's
        assert f"({what}" in line and f", {format_bytes(path.stat().st_size)})" in line, line


@pytest.fixture(scope="module")
def log_csv(tmp_path_factory) -> Path:
    """A 2 s excitation log of the analytic plant (the input of fit and replay)."""
    path = tmp_path_factory.mktemp("log") / "exc.csv"
    assert main(["excitation", "--plant", "analytic", "--duration", "2", "--log", str(path),
                 "--quiet"]) == 0
    return path


def test_run_says_it_wrote_its_log_and_its_bag(tmp_path, capsys):
    csv, bag = tmp_path / "run.csv", tmp_path / "run.mcap"
    assert main(["circle", "--plant", "analytic", "--duration", "1", "--log", str(csv),
                 "--bag", str(bag)]) == 0
    out, err = capsys.readouterr()
    lines = _wrote(err)
    _says(lines, csv, "robot log CSV, 501 samples")     # 1 s at 500 Hz, both ends
    _says(lines, bag, "ROS 2 bag, 501 samples")
    assert err.index(str(csv)) < err.index(str(bag)) and "tracking:" in out


def test_study_says_it_wrote_each_output(tmp_path, capsys):
    js, rrd, figs = tmp_path / "s.json", tmp_path / "s.rrd", tmp_path / "figs"
    assert main(["eight", "--plant", "analytic", "--duration", "2", "--samples", "2",
                 "--no-progress", "--json", str(js), "--record", str(rrd), "--plots",
                 str(figs)]) == 0
    lines = _wrote(capsys.readouterr().err)
    _says(lines, js, "study JSON")
    _says(lines, rrd, "Rerun recording of the study")
    assert str(figs) in lines and "PNG figures" in lines[str(figs)]


def test_a_replayed_sample_says_it_wrote_each_output(tmp_path, capsys):
    js, rrd = tmp_path / "k.json", tmp_path / "k.rrd"
    assert main(["eight", "--plant", "analytic", "--duration", "2", "--samples", "2",
                 "--sample", "1", "--json", str(js), "--record", str(rrd)]) == 0
    lines = _wrote(capsys.readouterr().err)
    _says(lines, js, "metrics JSON")
    _says(lines, rrd, "Rerun recording")


def test_fit_says_it_wrote_each_output(log_csv, tmp_path, capsys):
    js, toml, rrd = tmp_path / "fit.json", tmp_path / "fit.toml", tmp_path / "fit.rrd"
    assert main(["fit", str(log_csv), "--twin", "none", "--json", str(js), "--toml",
                 str(toml), "--record", str(rrd)]) == 0
    out, err = capsys.readouterr()
    lines = _wrote(err)
    _says(lines, js, "fit JSON")
    _says(lines, toml, "fitted [parameters] table")
    _says(lines, rrd, "Rerun recording of the fit")
    assert "residual RMS" in out


def test_replay_says_it_wrote_each_output(log_csv, tmp_path, capsys):
    js, rrd = tmp_path / "replay.json", tmp_path / "replay.rrd"
    assert main(["replay", str(log_csv), "--plant", "analytic", "--json", str(js),
                 "--record", str(rrd), "--params", str(_params_file(tmp_path))]) == 0
    out, err = capsys.readouterr()
    lines = _wrote(err)
    _says(lines, js, "replay JSON")
    _says(lines, rrd, "Rerun recording of log and twins")
    # the table: every cell apart from its neighbours (nothing runs together)
    table = [ln for ln in out.splitlines()[1:] if ln.strip()]
    head = re.split(r"\s{2,}", table[0].strip())
    assert head == ["signal", "log peak", "nominal RMS", "nominal max", "fitted RMS",
                    "fitted max"]
    for row in table[1:]:
        cells = re.split(r"\s{2,}", row.strip())
        assert len(cells) == len(head) + 1 or row.strip().startswith("position"), row


def _params_file(tmp_path: Path) -> Path:
    """A [parameters] file 5 % off Table 2's resistances (the 'fitted' set of a replay)."""
    p = tmp_path / "fitted.toml"
    p.write_text("[parameters.drive]\nresistance_ohm = 0.78\n", encoding="utf-8")
    return p


def test_compare_controllers_says_it_wrote_each_output(tmp_path, capsys):
    js, rrd, figs = tmp_path / "c.json", tmp_path / "c.rrd", tmp_path / "figs"
    assert main(["compare-controllers", "circle", "--controllers", "paper,kanayama",
                 "--plant", "analytic", "--duration", "2", "--no-progress", "--json", str(js),
                 "--record", str(rrd), "--plots", str(figs)]) == 0
    out, err = capsys.readouterr()
    lines = _wrote(err)
    _says(lines, js, "comparison JSON")
    _says(lines, rrd, "Rerun recording, 2 controllers")
    assert str(figs) in lines and len(list(figs.iterdir())) > 0
    assert "Controller comparison" in out


def test_quiet_commands_write_without_a_line(log_csv, tmp_path, capsys):
    js = tmp_path / "r.json"
    assert main(["replay", str(log_csv), "--plant", "analytic", "--json", str(js),
                 "--quiet"]) == 0
    assert js.is_file() and capsys.readouterr() == ("", "")


# ------------------------------------------------------------------ unwritable paths: exit 2

def _nothing_runs(monkeypatch) -> None:
    """Any simulation or fit from here on fails the test."""
    def refuse(*args, **kwargs):
        raise AssertionError("a simulation ran although an output path is unwritable")

    import ddwmr_twin.calibration.refine as refine
    import ddwmr_twin.sim.loop as loop

    monkeypatch.setattr(loop, "run", refuse)
    monkeypatch.setattr(refine, "fit_twin", refuse)


def _one_line(err: str, *words: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    for w in words:
        assert w in lines[0], lines[0]


def test_probe_dir_is_really_unwritable():
    # the premise of the tests below: os.access may say yes (root), creating a file fails
    with pytest.raises(OSError):
        fd = os.open(UNWRITABLE / ".ddwmr-test", os.O_CREAT | os.O_WRONLY, 0o600)
        os.close(fd)


@pytest.mark.parametrize("option, name", [("--json", "x.json"), ("--log", "x.csv"),
                                          ("--bag", "x.mcap"), ("--record", "x.rrd"),
                                          ("--plots", "figs")])
def test_an_unwritable_output_is_exit_2_before_the_run(option, name, tmp_path, monkeypatch,
                                                       capsys):
    _nothing_runs(monkeypatch)
    good = tmp_path / "good.json"
    argv = ["circle", option, str(UNWRITABLE / name)]
    if option != "--json":
        argv += ["--json", str(good)]
    assert main(argv) == 2
    _one_line(capsys.readouterr().err, option, str(UNWRITABLE))
    assert list(tmp_path.iterdir()) == []          # nothing written, not even the good one


def test_fit_and_replay_refuse_an_unwritable_output_before_reading_the_log(tmp_path,
                                                                           monkeypatch, capsys):
    _nothing_runs(monkeypatch)
    missing_log = tmp_path / "no-such-log.csv"     # not even read: the path comes first
    assert main(["fit", str(missing_log), "--json", str(UNWRITABLE / "f.json")]) == 2
    _one_line(capsys.readouterr().err, "--json", str(UNWRITABLE))
    assert main(["replay", str(missing_log), "--record", str(UNWRITABLE / "r.rrd")]) == 2
    _one_line(capsys.readouterr().err, "--record", str(UNWRITABLE))


def test_compare_controllers_refuses_an_unwritable_output(monkeypatch, capsys):
    import ddwmr_twin.studies.compare as compare

    monkeypatch.setattr(compare, "compare_controllers",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("it ran")))
    assert main(["compare-controllers", "circle", "--plots", str(UNWRITABLE / "f")]) == 2
    _one_line(capsys.readouterr().err, "--plots", str(UNWRITABLE))


def test_two_outputs_on_one_path_are_refused(tmp_path, monkeypatch, capsys):
    _nothing_runs(monkeypatch)
    same = tmp_path / "out.json"
    assert main(["circle", "--json", str(same), "--log", str(same)]) == 2
    _one_line(capsys.readouterr().err, "--json and --log", "same path")


def test_bad_fit_input_is_refused_before_scipy_loads(log_csv, tmp_path):
    import subprocess
    import sys

    code = ("import sys, runpy\n"
            f"sys.argv = ['ddwmr_twin', 'fit', {str(log_csv)!r}, '--fix', 'no_such_name']\n"
            "try:\n"
            "    runpy.run_module('ddwmr_twin', run_name='__main__')\n"
            "except SystemExit as e:\n"
            "    print('EXIT', e.code, 'scipy' in sys.modules, 'mujoco' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert "EXIT 2 False False" in out.stdout, out.stdout + out.stderr
    assert "--fix 'no_such_name'" in out.stderr and "Traceback" not in out.stderr


# ------------------------------------------------------------------ the commands of main's issues

CAR = Path(__file__).parent / "data" / "car" / "car.xml"


def test_robot_says_it_wrote_each_output(tmp_path, capsys):
    js, toml = tmp_path / "car.json", tmp_path / "car.toml"
    assert main(["robot", str(CAR), "--json", str(js), "--toml", str(toml)]) == 0
    out, err = capsys.readouterr()
    lines = _wrote(err)
    _says(lines, js, "robot and its parameters JSON")
    _says(lines, toml, "[parameters] table")
    assert "chassis_mass_kg" in out
    assert err.index(str(js)) < err.index(str(toml))


def test_tune_says_it_wrote_its_report_when_the_gains_are_refused(tmp_path, capsys):
    # no generation: the starting gains are not beaten, so only the report is written
    js, out_toml = tmp_path / "report.json", tmp_path / "tuned.toml"
    assert main(["tune", "circle", "--out", str(out_toml), "--json", str(js), "--samples",
                 "1", "--validate-samples", "1", "--generations", "0", "--plant", "analytic",
                 "--no-progress"]) == 0
    out, err = capsys.readouterr()
    lines = _wrote(err)
    _says(lines, js, "tuning report")
    assert str(out_toml) not in lines and not out_toml.exists()
    assert "refused" in err and out.strip()


@pytest.mark.parametrize("argv", [
    ["robot", str(CAR), "--toml", str(UNWRITABLE / "p.toml")],
    ["tune", "circle", "--out", str(UNWRITABLE / "t.toml")],
    ["fit", "no-such-log.csv", "--robot", str(CAR), "--json", str(UNWRITABLE / "f.json")],
    ["replay", "no-such-log.csv", "--robot", str(CAR), "--record",
     str(UNWRITABLE / "r.rrd")],
    ["circle", "--robot", str(CAR), "--log", str(UNWRITABLE / "x.csv")],
], ids=["robot", "tune", "fit-robot", "replay-robot", "run-robot"])
def test_an_unwritable_output_of_the_robot_and_tune_commands_is_exit_2_at_once(
        argv, monkeypatch, capsys):
    _nothing_runs(monkeypatch)
    import ddwmr_twin.sim.robot_table as robot_table
    import ddwmr_twin.tuning.tune as tuning

    monkeypatch.setattr(robot_table, "parse_robot",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("robot read")))
    monkeypatch.setattr(tuning, "tune",
                        lambda *a, **k: (_ for _ in ()).throw(AssertionError("it tuned")))
    assert main(argv) == 2
    _one_line(capsys.readouterr().err, str(UNWRITABLE))
