"""Static figures (--plots): which files, valid PNGs, written atomically, dir created."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ddwmr_twin.api import compare_plants, scenario_metrics
from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import OutputError
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.sinks.plots.run import figure_names, write_plots

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def circle():
    sc = load_scenario("circle").with_changes(duration_s=2.0)
    res = run(sc, plant="analytic")
    return sc, res, scenario_metrics(sc, res)


def _png_size(path) -> tuple[int, int]:
    data = path.read_bytes()
    assert data[:8] == PNG, f"{path.name} is not a PNG"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def test_tracking_figures(tmp_path, circle):
    _, res, m = circle
    out_dir = tmp_path / "new" / "figs"  # created with its parents
    paths = write_plots([res], out_dir, metrics=m)
    names = [p.name for p in paths]
    assert names == ["circle_trajectory.png", "circle_pose.png", "circle_tracking_errors.png",
                     "circle_voltages.png", "circle_velocities.png"]
    assert names == figure_names([res])
    for p in paths:
        assert p.parent == out_dir
        w, h = _png_size(p)
        assert w >= 600 and h >= 400
        assert p.stat().st_size > 10_000  # something was drawn
    assert sorted(x.name for x in out_dir.iterdir()) == sorted(names)  # no .part left


def test_open_loop_figures(tmp_path):
    sc = load_scenario("step").with_changes(duration_s=0.5)
    res = run(sc, plant="analytic")
    paths = write_plots([res], tmp_path, metrics=scenario_metrics(sc, res))
    assert [p.name for p in paths] == ["step_step_response.png", "step_voltages.png",
                                       "step_trajectory.png"]
    for p in paths:
        _png_size(p)


def test_compare_overlays_both_plants(tmp_path):
    sc = load_scenario("circle").with_changes(duration_s=0.5)
    twin, analytic, _ = compare_plants(sc)
    paths = write_plots([twin, analytic], tmp_path, metrics=scenario_metrics(sc, twin))
    assert len(paths) == 5
    for p in paths:
        _png_size(p)


def test_replaces_existing_files_atomically(tmp_path, circle):
    _, res, m = circle
    old = tmp_path / "circle_trajectory.png"
    old.write_bytes(b"old")
    write_plots([res], tmp_path, metrics=m)
    assert old.read_bytes()[:8] == PNG


def test_unwritable_dir_is_an_output_error(tmp_path, circle):
    _, res, m = circle
    blocker = tmp_path / "afile"
    blocker.write_text("x")
    with pytest.raises(OutputError, match="plots folder"):
        write_plots([res], blocker / "sub", metrics=m)
    with pytest.raises(ValueError):
        write_plots([], tmp_path)


def test_cli_plots_end_to_end(tmp_path):
    rc = main(["circle", "--plant", "analytic", "--duration", "1", "--plots",
               str(tmp_path / "out"), "--quiet"])
    assert rc == 0
    assert len(list((tmp_path / "out").glob("circle_*.png"))) == 5


def test_agg_without_display():
    code = ("import os; os.environ.pop('DISPLAY', None); "
            "from ddwmr_twin.sinks.plots.run import _new_figure; fig, ax = _new_figure(1); "
            "import matplotlib; print(type(fig.canvas).__name__)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "FigureCanvasAgg"
