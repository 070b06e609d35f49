"""The study's figures say what the study found: sample paths visible beside the nominal, the
paper's step range at the peak it is about (not over the whole time axis)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from matplotlib.patches import Polygon, Rectangle

from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.sinks.plots import study as study_plots
from ddwmr_twin.studies import runner as mc
from ddwmr_twin.studies.paper import PAPER_STEP


def _figures(study, tmp_path, monkeypatch) -> dict[str, object]:
    """Draw the study's charts, keeping each matplotlib Figure by file name."""
    drawn: dict[str, object] = {}
    real = study_plots._save

    def keep(fig, path):
        drawn[path.name] = fig
        return real(fig, path)

    monkeypatch.setattr(study_plots, "_save", keep)
    study_plots.write_study_plots(study, tmp_path)
    return drawn


@pytest.fixture(scope="module")
def step_study():
    sc = load_scenario("step")
    sc = sc.with_changes(duration_s=1.0, plant=dataclasses.replace(sc.plant, type="analytic"))
    return mc.run_study(sc, samples=4, seed=3, series_rate_hz=500.0)


@pytest.fixture(scope="module")
def eight_study():
    sc = load_scenario("eight")
    sc = sc.with_changes(duration_s=3.0, plant=dataclasses.replace(sc.plant, type="analytic"))
    return mc.run_study(sc, samples=4, seed=3, series_rate_hz=50.0)


def test_paper_step_range_is_marked_at_the_peak(step_study, tmp_path, monkeypatch):
    fig = _figures(step_study, tmp_path, monkeypatch)["mc_step.png"]
    nom = step_study.nominal.series
    for ax, sig, key in zip(fig.axes, (nom.nu_m_s, nom.omega_rad_s), ("v", "omega"),
                            strict=True):
        # no band across the time axis (axhspan draws a Rectangle/Polygon spanning x)
        assert not [p for p in ax.patches if isinstance(p, (Polygon, Rectangle))]
        bars = [c for c in ax.containers if c.__class__.__name__ == "ErrorbarContainer"]
        assert len(bars) == 1
        x, y = bars[0].lines[0].get_data()
        assert float(x[0]) == pytest.approx(nom.time_s[int(np.argmax(sig))])  # at the peak
        seg = bars[0].lines[2][0].get_segments()[0]       # the vertical range line
        assert sorted(seg[:, 1]) == pytest.approx([PAPER_STEP[key]["min"],
                                                   PAPER_STEP[key]["max"]])
        assert float(y[0]) == pytest.approx(PAPER_STEP[key]["nominal"])


def test_sample_paths_are_not_hidden_by_the_nominal(eight_study, tmp_path, monkeypatch):
    fig = _figures(eight_study, tmp_path, monkeypatch)["mc_paths.png"]
    paths, dist = fig.axes
    lines = {ln.get_label(): ln for ln in paths.lines}
    nominal = lines["nominal"]
    samples = [ln for ln in paths.lines if ln.get_label().startswith("_child")
               and len(ln.get_xdata()) > 1 and ln.get_color() == "tab:blue"]
    assert len(samples) == 4
    assert nominal.get_linestyle() == "--" and nominal.get_zorder() > samples[0].get_zorder()
    assert nominal.get_linewidth() < samples[0].get_linewidth() + 0.5
    # the distance panel: one line per sample, |p_k − p_nom| in mm at each instant
    nom = eight_study.nominal.series
    curves = [ln for ln in dist.lines if len(ln.get_xdata()) > 1]
    assert len(curves) == 4
    o = next(s for s in eight_study.outcomes if s.series is not None)
    np.testing.assert_allclose(curves[0].get_ydata(),
                               1e3 * np.hypot(o.series.x_m - nom.x_m, o.series.y_m - nom.y_m))
    assert max(np.max(c.get_ydata()) for c in curves) > 0.1   # ±10 % moves them apart
