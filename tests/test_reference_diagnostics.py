"""The reference-too-fast diagnostic reads the reference's own path speed and yaw rate: on
the circle scenario (radius 0.7 m in 30 s) they are 2πR/T and 2π/T.

Gap found by the sampled mutation run of ``sim`` (docs/testing.md): the yaw rate's division
by v² dropped."""

from __future__ import annotations

import dataclasses
import math
import re

import pytest

from ddwmr_twin import load_scenario, run
from ddwmr_twin.sim.diagnostics import run_figures


def test_the_reference_figure_gives_the_circles_path_speed_and_yaw_rate():
    sc = load_scenario("circle")
    sc = sc.with_changes(duration_s=0.05, plant=dataclasses.replace(sc.plant, type="analytic"))
    ref = sc.reference_spec
    radius_m, period_s = float(ref["radius_m"]), float(ref["period_s"])
    fig = run_figures(sc, run(sc))["reference_too_fast"]
    m = re.search(r"path speed ([0-9.e+-]+) m/s, yaw rate ([0-9.e+-]+) rad/s", fig.hint)
    assert m is not None, fig.hint
    # the message gives 3 significant figures
    assert float(m.group(1)) == pytest.approx(2.0 * math.pi * radius_m / period_s, rel=5e-3)
    assert abs(float(m.group(2))) == pytest.approx(2.0 * math.pi / period_s, rel=5e-3)
