"""Divergence is caught within one control period (SimulationError, exit 1, with the time and
the offending state), and a failed or interrupted run leaves no partial output and never
replaces a good one."""

from __future__ import annotations

import math
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ddwmr_twin import load_scenario, run
from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import SimulationError
from ddwmr_twin.io.outputs import atomic_path, atomic_write_text
from ddwmr_twin.plants.base import Reading
from ddwmr_twin.sim import loop as simulation_mod
from ddwmr_twin.sim.scenario import scenario_from_dict

TS = 1.0 / 500.0

HUGE_VOLTAGE_TINY_ROBOT = """
mode = "open_loop"
duration_s = 1.0
[open_loop]
segments = [{ until_s = 1.0, voltage_v = [10000.0, -10000.0] }]
[controller]
rate_hz = 100.0
[plant]
type = "mujoco"
timestep_s = 0.01
integrator = "euler"
[parameters]
supply_voltage_v = 10000.0
chassis_mass_kg = 0.01
chassis_yaw_inertia_kgm2 = 0.001
com_offset_m = 0.0
[parameters.drive]
wheel_mass_kg = 0.001
wheel_inertia_kgm2 = 1e-7
"""

# A closed loop that is unstable although its design is valid: the controller is designed for
# a 200:1 gearbox on a robot with 2:1 (it reads the wheel speeds 100× too fast and acts on
# them with gains for a motor 100× weaker); a 10 kV supply keeps the voltage from clipping.
# (Poles too fast for the rate, the former way to get there, are refused since the loops are
# designed for the rate.)
WRONG_DESIGN_MODEL = """
mode = "tracking"
duration_s = 2.0
[reference]
type = "circle"
[plant]
type = "{plant}"
[parameters]
supply_voltage_v = 10000.0
[controller_model.drive]
gear_ratio = 200.0
"""


def _file(tmp_path: Path, text: str, name: str = "s.toml") -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_mujoco_instability_is_an_error_exit_1(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)                     # MuJoCo would write MUJOCO_LOG.TXT here
    path = _file(tmp_path, HUGE_VOLTAGE_TINY_ROBOT)
    assert main([path, "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulation failed" in err[0] and "mjWARN_BAD" in err[0], err
    assert "t = 0.0000 s and 0.0100 s" in err[0]    # within the first control period
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


@pytest.mark.parametrize("plant", ["analytic", "mujoco"])
def test_sampled_instability_is_a_runaway(tmp_path, plant):
    sc = scenario_from_dict(tomllib.loads(WRONG_DESIGN_MODEL.replace("{plant}", plant)))
    with pytest.raises(SimulationError) as exc:
        run(sc)
    e = exc.value
    assert e.state.startswith("wheel_speed") and "runaway" in str(e)
    assert 0.0 < e.time_s < 0.2


class _Faulty:
    """Wraps a plant and corrupts its reading from ``t_bad`` on."""

    def __init__(self, plant, t_bad: float, field: int, value: float) -> None:
        self._p, self._t_bad, self._field, self._value = plant, t_bad, field, value
        self.name = plant.name
        self.timestep_s = getattr(plant, "timestep_s", math.nan)

    def __getattr__(self, name):
        return getattr(self._p, name)

    def read(self) -> Reading:
        r = self._p.read()
        if self._p.time_s >= self._t_bad - 1e-12:
            r = r._replace(**{r._fields[self._field]: self._value})
        return r


@pytest.mark.parametrize("field, value, state", [
    (0, math.nan, "x_m"), (2, math.inf, "theta_rad"), (6, math.nan, "current_left_a"),
    (3, 1e4, "wheel_speed_right_rad_s"), (4, -math.inf, "wheel_speed_left_rad_s"),
])
def test_bad_state_caught_at_the_first_tick(monkeypatch, field, value, state):
    real = simulation_mod.make_plant

    def faulty(*args, **kwargs):
        return _Faulty(real(*args, **kwargs), 0.5, field, value)

    monkeypatch.setattr(simulation_mod, "make_plant", faulty)
    sc = load_scenario("circle").with_changes(duration_s=1.0)
    with pytest.raises(SimulationError) as exc:
        run(sc, plant="analytic")
    assert exc.value.state == state
    assert exc.value.time_s == pytest.approx(0.5)
    assert "t = 0.5000 s" in str(exc.value)


def test_nan_injected_into_mujoco_is_caught_within_one_period(monkeypatch):
    real = simulation_mod.make_plant
    state: dict[str, float] = {}

    def poisoned(*args, **kwargs):
        plant = real(*args, **kwargs)
        advance = plant.advance

        def advance_then_poison(duration):
            advance(duration)
            if plant.time_s >= 0.3 and not state:
                state["t"] = plant.time_s
                plant.data.qvel[0] = np.nan

        plant.advance = advance_then_poison
        return plant

    monkeypatch.setattr(simulation_mod, "make_plant", poisoned)
    with pytest.raises(SimulationError) as exc:
        run(load_scenario("circle").with_changes(duration_s=1.0))
    e = exc.value
    assert "mjWARN_BADQVEL" in e.state and "chassis_free" in e.state
    assert state["t"] < e.time_s <= state["t"] + TS + 1e-9


def test_tipping_over_is_an_error():
    sc = load_scenario("circle").with_changes(duration_s=3.0)
    sc = sc.with_changes(extra={"faults": __import__("ddwmr_twin.sim.faults", fromlist=["x"])
                                .parse_table([{"type": "payload", "time_s": 0.5,
                                               "mass_kg": 40.0, "offset_m": [-0.5, 0, 0.3]}])})
    with pytest.raises(SimulationError) as exc:
        run(sc)
    assert exc.value.state == "chassis tilt" and exc.value.time_s > 0.5


# ------------------------------------------------------------------------------ outputs

def _no_partials(folder: Path) -> None:
    assert not [p for p in folder.iterdir() if p.name.endswith(".part")]


def test_failed_run_keeps_the_good_json(tmp_path, capsys):
    good = tmp_path / "m.json"
    good.write_text('{"good": true}\n')
    stamp = os.stat(good).st_mtime_ns
    path = _file(tmp_path, WRONG_DESIGN_MODEL.replace("{plant}", "analytic"))
    assert main([path, "--quiet", "--json", str(good), "--record", str(tmp_path / "r.rrd"),
                 "--plots", str(tmp_path / "plots")]) == 1
    assert good.read_text() == '{"good": true}\n' and os.stat(good).st_mtime_ns == stamp
    assert not (tmp_path / "r.rrd").exists() and not (tmp_path / "plots").exists()
    _no_partials(tmp_path)
    capsys.readouterr()


def test_interrupted_run_keeps_the_good_json(tmp_path, capsys, monkeypatch):
    good = tmp_path / "m.json"
    good.write_text('{"good": true}\n')

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(simulation_mod, "_loop", interrupted)
    assert main(["circle", "--quiet", "--duration", "0.1", "--plant", "analytic",
                 "--json", str(good)]) == 130
    assert good.read_text() == '{"good": true}\n'
    _no_partials(tmp_path)
    assert "interrupted" in capsys.readouterr().err


def test_successful_run_replaces_the_json(tmp_path, capsys):
    good = tmp_path / "m.json"
    good.write_text('{"good": true}\n')
    assert main(["step", "--quiet", "--duration", "0.1", "--plant", "analytic",
                 "--json", str(good)]) == 0
    assert '"step_response"' in good.read_text()
    _no_partials(tmp_path)
    capsys.readouterr()


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_atomic_path_never_half_writes(tmp_path, exc):
    target = tmp_path / "out.json"
    atomic_write_text(target, "old\n")
    with pytest.raises(exc), atomic_path(target) as tmp:
        tmp.write_text("half of a new fi")
        raise exc
    assert target.read_text() == "old\n"
    _no_partials(tmp_path)


# ------------------------------------------- one implementation of the checks, both paths

_EDGES = [0.0, -0.0, 1.0, -1.0, math.nan, math.inf, -math.inf, 1e308]


def test_the_loop_checks_decide_alike_on_floats_and_on_arrays():
    """The per-run loop calls the predicates of ``sim.divergence`` with floats, the batched
    loop with arrays of its runs: every combination of edge values (NaN, ±inf, ±0, each
    runaway bound, just above it, a sum that overflows) gets the same verdict both ways."""
    from ddwmr_twin.sim import divergence as dv

    lim, vlim, wlim = (dv.RUNAWAY_WHEEL_SPEED_RAD_S, dv.RUNAWAY_SPEED_M_S,
                       dv.RUNAWAY_YAW_RATE_RAD_S)
    speeds = [*_EDGES, lim, -lim, np.nextafter(lim, math.inf), -np.nextafter(lim, math.inf)]
    cases = [(x, ws, ws2) for x in _EDGES for ws in speeds for ws2 in (0.0, lim, math.nan)]
    x, ws_r, ws_l = (np.array(c) for c in zip(*cases, strict=True))
    big = np.full(x.shape, 1e308)               # x + big overflows where x is 1e308
    with np.errstate(over="ignore"):         # as the batched loop runs it
        got = dv.reading_ok(x, big, 0.0, ws_r, ws_l, 0.0, 0.0, isfinite=np.isfinite)
    want = [dv.reading_ok(a, 1e308, 0.0, b, c, 0.0, 0.0) for a, b, c in cases]
    assert got.tolist() == want and any(want) and not all(want)
    body = [(v, w) for v in (*_EDGES, vlim, -np.nextafter(vlim, math.inf))
            for w in (*_EDGES, wlim, np.nextafter(wlim, math.inf))]
    v, w = (np.array(c) for c in zip(*body, strict=True))
    want = [dv.body_ok(a, b) for a, b in body]
    assert dv.body_ok(v, w).tolist() == want and any(want) and not all(want)
    u = [(a, b) for a in _EDGES for b in _EDGES]
    ur, ul = (np.array(c) for c in zip(*u, strict=True))
    want = [dv.voltages_ok(a, b) for a, b in u]
    assert dv.voltages_ok(ur, ul, isfinite=np.isfinite).tolist() == want
    assert want.count(True) == 25               # the 5 finite values, pairwise


def test_the_plant_checks_decide_alike_on_floats_and_on_arrays():
    """The MuJoCo plant's tilt and sliding predicates (``plants.mujoco.checks.upright``,
    ``plants.mujoco.stepping.rolls``), called by the per-run plant on floats and by the batch
    of plants on arrays, agree on edge values; the tilt limit is where the docs put it."""
    from ddwmr_twin.plants.mujoco.checks import TIP_OVER_TILT_RAD, upright
    from ddwmr_twin.plants.mujoco.stepping import SLIDE_SPEED_M_S, rolls

    # a quaternion tilted by a about the x axis: (cos a/2, sin a/2, 0, 0)
    tilts = [0.0, 0.1, TIP_OVER_TILT_RAD - 1e-9, TIP_OVER_TILT_RAD + 1e-9, 1.0, math.nan]
    qx = np.array([math.sin(a / 2.0) for a in tilts])
    qy = np.zeros_like(qx)
    want = [upright(float(a), 0.0) for a in qx]
    assert upright(qx, qy).tolist() == want == [True, True, True, False, False, False]
    limit2 = SLIDE_SPEED_M_S ** 2
    r = 0.0675
    # (vx, vy, wx, wy): rolling exactly, creeping below the limit, sliding, NaN
    cases = [(r * 5.0, 0.0, 0.0, 5.0), (0.005, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 5.0),
             (0.0, 0.007, 0.0, 0.0), (math.nan, 0.0, 0.0, 0.0), (0.0, 0.0, math.inf, 0.0)]
    cols = [np.array(c) for c in zip(*cases, strict=True)]
    want = [rolls(*c, r, limit2) for c in cases]
    assert rolls(*cols, np.full(len(cases), r), limit2).tolist() == want
    assert want == [True, True, False, False, False, False]
