"""The deployable controller of ``tune --export``: the C header, compiled with the system C
compiler, fed a recorded sequence of readings, gives the Python controller's voltages; the
JSON holds the gains and matrices the Python controller uses.

The readings are recorded from a closed-loop run (analytic plant, short), then the same
sequence (with the reference at each period) is fed to a fresh Python controller and to the
compiled C one. Each case is checked to exercise the branch it is named for.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ddwmr_twin.controllers import registry
from ddwmr_twin.controllers.deploy import deployment
from ddwmr_twin.errors import ParameterError
from ddwmr_twin.io.gains_header import gains_header
from ddwmr_twin.io.gains_json import write_gains_json
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.plants.mujoco.plugin.build import find_compiler
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
TOL_V = 1e-12
"""The issue's tolerance [V]; measured: 0 (bit for bit) for the paper's controller, 1.4e-14 V
for Kanayama's (its reference speed uses hypot, whose last bit differs between CPython's and
libm's)."""

MAIN = r"""
#include <stdio.h>
#include "gains.h"
int main(void) {
    ddwmr_state_t s; ddwmr_reference_t r; ddwmr_reading_t m; double ur, ul;
    ddwmr_reset(&s);
    while (scanf("%lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &r.x, &r.y, &r.dx,
                 &r.dy, &r.ddx, &r.ddy, &m.x_m, &m.y_m, &m.theta_rad,
                 &m.wheel_speed_right_rad_s, &m.wheel_speed_left_rad_s, &m.current_right_a,
                 &m.current_left_a) == 13) {
        ddwmr_update(&s, &r, &m, &ur, &ul);
        printf("%.17g %.17g %d\n", ur, ul, s.saturated);
    }
    return 0;
}
"""


def _scenario(name: str, duration: float, **controller):
    sc = load_scenario(ROOT / name if name.endswith(".toml") else name)
    cfg = dataclasses.replace(sc.controller, **controller) if controller else sc.controller
    return sc.with_changes(duration_s=duration, controller=cfg)


def _recorded(sc, *, noise: float = 0.0, seed: int = 0):
    """(reference rows, readings) of a closed-loop run of ``sc`` on the analytic plant; the
    readings optionally perturbed (a sensor-like sequence the loop did not produce)."""
    res = run(sc, plant="analytic")
    rng = np.random.default_rng(seed)
    rows, reads = [], []
    ts = sc.controller.period_s
    for k in range(res.n_samples - 1):
        vals = np.array([res.x_m[k], res.y_m[k], res.theta_rad[k], res.wheel_speed_rad_s[k, 0],
                         res.wheel_speed_rad_s[k, 1], res.current_a[k, 0],
                         res.current_a[k, 1]])
        if noise:
            vals = vals + noise * rng.standard_normal(7) * np.array([1e-3, 1e-3, 1e-2, 1.0,
                                                                     1.0, 0.1, 0.1])
        reads.append(Reading(*map(float, vals)))
        rows.append(sc.reference.sample(k * ts))
    return rows, reads


def _c_voltages(tmp_path: Path, header: str, rows, reads) -> np.ndarray:
    (tmp_path / "gains.h").write_text(header, encoding="utf-8")
    (tmp_path / "main.c").write_text(MAIN, encoding="utf-8")
    exe = tmp_path / "main"
    cc = find_compiler()
    build = subprocess.run([*cc, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror",
                            "-ffp-contract=off", "-I", str(tmp_path), str(tmp_path / "main.c"),
                            "-o", str(exe), "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    data = "\n".join(" ".join(repr(float(v)) for v in (*ref, *rd))
                     for ref, rd in zip(rows, reads, strict=True)) + "\n"
    out = subprocess.run([str(exe)], input=data, capture_output=True, text=True, check=True)
    return np.loadtxt(out.stdout.splitlines()).reshape(-1, 3)


CASES = {
    # name: (scenario, duration [s], controller changes, latency, reading noise)
    "eight": ("eight", 4.0, {}, 0, 0.0),
    "latency_predictor": ("eight", 3.0, {}, 2, 0.0),
    "holding_a_resting_reference": ("examples/spline.toml", 12.0, {}, 0, 0.0),
    "turn_on_the_spot": ("examples/circle_facing_away.toml", 3.0, {}, 0, 0.0),
    "velocity_feedback_measured": ("eight", 2.0, {"velocity_feedback": "measured"}, 0, 1.0),
    "velocity_feedback_command_reverse": ("circle", 2.0, {"velocity_feedback": "command",
                                                          "allow_reverse": True}, 1, 1.0),
    "lqr_tuned_poles": ("eight", 2.0, {"inner_design": "lqr",
                                       "outer_poles": (-3.3, -4.4, -6.1, -7.7)}, 0, 0.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_c_header_gives_the_python_controllers_voltages(tmp_path: Path, case: str) -> None:
    name, duration, changes, latency, noise = CASES[case]
    sc = _scenario(name, duration, **changes)
    rows, reads = _recorded(sc, noise=noise)
    ctrl, _ = registry.build(sc, latency_periods=latency)
    ctrl.reset()
    want, holding, turning = [], False, False
    for k, rd in enumerate(reads):
        want.append(ctrl.update(k * sc.controller.period_s, rd))
        holding |= ctrl.outer.holding
        turning |= abs(ctrl.omega_ref) == sc.controller.omega_max_rad_s and ctrl.nu_ref == 0.0
    got = _c_voltages(tmp_path, gains_header(deployment(ctrl, sc.controller_params)), rows,
                      reads)
    assert got.shape == (len(reads), 3)
    np.testing.assert_allclose(got[:, :2], np.array(want), rtol=0.0, atol=TOL_V)
    if case == "holding_a_resting_reference":
        assert holding
    if case == "turn_on_the_spot":
        assert turning


def test_c_header_saturates_and_unwinds_as_python(tmp_path: Path) -> None:
    """Readings with large errors (wheel speeds off by ~10 rad/s, currents by ~1 A): the
    inner loop asks for more than the 24 V supply, the voltages clip and the anti-windup
    resets the integrator; the C loop does the same, period for period."""
    sc = _scenario("eight", 3.0)
    rows, reads = _recorded(sc, noise=10.0, seed=1)
    ctrl, _ = registry.build(sc)
    ctrl.reset()
    want, sat = [], []
    for k, rd in enumerate(reads):
        want.append(ctrl.update(k * sc.controller.period_s, rd))
        sat.append(ctrl.inner.saturated)
    got = _c_voltages(tmp_path, gains_header(deployment(ctrl, sc.controller_params)), rows,
                      reads)
    assert sum(sat) > 10                          # it does saturate
    np.testing.assert_array_equal(got[:, 2].astype(bool), np.array(sat))
    np.testing.assert_allclose(got[:, :2], np.array(want), rtol=0.0, atol=TOL_V)


def test_c_header_of_kanayama(tmp_path: Path) -> None:
    sc = _scenario("eight", 3.0, type="kanayama", options={"k_x": 7.0})
    rows, reads = _recorded(sc)
    ctrl, _ = registry.build(sc, latency_periods=1)
    ctrl.reset()
    want = [ctrl.update(k * sc.controller.period_s, rd) for k, rd in enumerate(reads)]
    got = _c_voltages(tmp_path, gains_header(deployment(ctrl, sc.controller_params)), rows,
                      reads)
    np.testing.assert_allclose(got[:, :2], np.array(want), rtol=0.0, atol=TOL_V)


def test_gains_json_holds_the_controllers_gains_and_matrices(tmp_path: Path) -> None:
    sc = _scenario("eight", 2.0, outer_poles=(-4.0, -7.0))
    ctrl, _ = registry.build(sc, latency_periods=1)
    path = tmp_path / "gains.json"
    write_gains_json(path, deployment(ctrl, sc.controller_params), about={"scenario": "x"})
    data = json.loads(path.read_text(encoding="utf-8"))     # strict JSON (inf as null)
    inner = data["inner"]
    np.testing.assert_array_equal(inner["k1"], ctrl.inner.k1)
    np.testing.assert_array_equal(inner["k2"], ctrl.inner.k2)
    np.testing.assert_array_equal(data["outer"]["k_fl"], ctrl.outer.k_fl)
    phi, gam = np.array(inner["phi"]), np.array(inner["gamma"])
    k = np.hstack([inner["k1"], inner["k2"]])
    # the closed loop the gains were placed on has the designed poles e^{sT}
    z = np.sort(np.abs(np.linalg.eigvals(phi - gam @ k)))
    want = np.sort(np.exp(np.array(sc.controller.inner_poles) * sc.controller.period_s))
    np.testing.assert_allclose(z, want, rtol=1e-9)
    # A_d, B_d are the ZOH of A, B: the augmented block of Phi
    np.testing.assert_allclose(phi[2:, 2:], inner["a_d"], rtol=0, atol=1e-15)
    assert inner["predictor"] is not None and len(inner["predictor"]["g_sent"]) == 1
    assert data["limits"]["yaw_accel_max_rad_s2"] is None       # unbounded: null


def test_export_refuses_a_controller_without_one() -> None:
    with pytest.raises(ParameterError, match="paper's or Kanayama's"):
        deployment(object(), load_scenario("eight").params)
