"""The command line's face: what it loads to start, the line it prints per output written,
and a quiet end when its reader goes away (``| head``)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from ddwmr_twin.cli.main import main

HEAVY = ("mujoco", "control", "scipy", "rerun", "matplotlib")


def _loaded_by(argv: list[str]) -> set[str]:
    """Top-level modules among HEAVY + numpy loaded by ``python -m ddwmr_twin *argv``."""
    code = ("import atexit, sys, runpy\n"
            "names = " + repr((*HEAVY, "numpy")) + "\n"
            "atexit.register(lambda: sys.__stderr__.write("
            "'LOADED:' + ','.join(n for n in names if n in sys.modules) + '\\n'))\n"
            "sys.argv = ['ddwmr_twin', *" + repr(argv) + "]\n"
            "runpy.run_module('ddwmr_twin', run_name='__main__')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    line = [ln for ln in out.stderr.splitlines() if ln.startswith("LOADED:")]
    assert line, out.stderr
    return {n for n in line[-1][7:].split(",") if n}


def test_help_loads_no_heavy_library():
    assert _loaded_by(["--help"]) == set()  # not even numpy


def test_list_loads_no_simulator_or_sink():
    assert not _loaded_by(["--list"]) & set(HEAVY)


def _closed_stdout(*args: str) -> tuple[int, str]:
    """Run the CLI with a stdout pipe whose reader is gone before anything is written (what
    ``| head`` becomes once head has its lines); returns (exit code, stderr)."""
    p = subprocess.Popen([sys.executable, "-m", "ddwmr_twin", *args], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    p.stdout.close()  # type: ignore[union-attr]
    _, err = p.communicate(timeout=300)
    return p.returncode, err


@pytest.mark.parametrize("args", [["--help"], ["--list"],
                                  ["circle", "--plant", "analytic", "--duration", "3"]])
def test_closed_pipe_ends_quietly(args):
    code, err = _closed_stdout(*args)
    assert code == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err, err


def test_closed_pipe_still_writes_the_outputs(tmp_path):
    js = tmp_path / "m.json"
    code, err = _closed_stdout("circle", "--plant", "analytic", "--duration", "3",
                               "--json", str(js))
    assert code == 0 and "Traceback" not in err, err
    assert json.loads(js.read_text())["plant"] == "analytic"
    assert f"wrote {js}" in err


def _size_of(line: str) -> float:
    """Bytes quoted in an output line (``… 1.82 MB) …``)."""
    m = re.search(r"([\d.]+) (B|kB|MB|GB)\)", line)
    assert m, line
    return float(m.group(1)) * {"B": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9}[m.group(2)]


def test_each_output_says_what_it_wrote(tmp_path, capsys):
    js, rrd, figs = tmp_path / "m.json", tmp_path / "run.rrd", tmp_path / "figs"
    assert main(["circle", "--plant", "analytic", "--duration", "3", "--json",
                 str(js), "--record", str(rrd), "--plots", str(figs)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("scenario circle")   # the summary on stdout, the lines on stderr
    lines = err.strip().splitlines()
    assert len(lines) == 3, err
    j, r, p = lines
    assert j.startswith(f"wrote {js} ") and "JSON" in j
    assert _size_of(j) == pytest.approx(js.stat().st_size, rel=0.01)
    assert r.startswith(f"wrote {rrd} ") and r.endswith(f"open it with: rerun {rrd}")
    assert _size_of(r) == pytest.approx(rrd.stat().st_size, rel=0.01)
    pngs = sorted(figs.glob("*.png"))
    assert p.startswith(f"wrote {len(pngs)} PNG figures into {figs} ")
    assert all(f.name in p for f in pngs)
    assert _size_of(p) == pytest.approx(sum(f.stat().st_size for f in pngs), rel=0.01)


def test_summary_then_output_lines(tmp_path, capsys):
    js = tmp_path / "m.json"
    assert main(["circle", "--plant", "analytic", "--duration", "3", "--json", str(js)]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("scenario circle  plant analytic")
    from ddwmr_twin.io.format import format_bytes
    assert err.strip() == f"wrote {js} (metrics JSON, {format_bytes(Path(js).stat().st_size)})"


def test_quiet_prints_nothing_but_writes(tmp_path, capsys):
    js = tmp_path / "m.json"
    assert main(["circle", "--plant", "analytic", "--duration", "3", "--quiet", "--json",
                 str(js)]) == 0
    assert capsys.readouterr() == ("", "")
    assert js.is_file()


def test_a_tiny_steady_error_is_printed_with_its_value(tmp_path, capsys):
    """The analytic circle ends sub-nanometre off the path: the summary shows that value in a
    unit that holds it (it printed as "0.00 mm", which reads as exactly zero)."""
    from ddwmr_twin.io.format import format_si

    js = tmp_path / "m.json"
    assert main(["circle", "--plant", "analytic", "--duration", "8", "--json", str(js)]) == 0
    out = capsys.readouterr().out
    steady = json.loads(js.read_text())["steady_rmse"]
    assert 0.0 < steady["position_m"] < 1e-6   # well below what "0.00 mm" can show
    line = next(ln for ln in out.splitlines() if "steady-state RMSE" in ln)
    assert format_si(steady["position_m"], "m") in line
    assert format_si(steady["theta_rad"], "rad") in line
    assert "0.00 mm" not in line


@pytest.mark.parametrize("value, unit, text", [
    (3.09e-5, "m", "30.9 µm"), (1.6548e-10, "m", "0.165 nm"), (0.0424, "m", "42.4 mm"),
    (1.5, "m", "1.5 m"), (0.0, "rad", "0 rad"), (-2e-4, "rad", "-0.2 mrad"),
    (None, "m", "n/a"), (float("nan"), "m", "n/a"), (3e-15, "m", "3.00e-15 m"),
])
def test_format_si(value, unit, text):
    from ddwmr_twin.io.format import format_si

    assert format_si(value, unit) == text
