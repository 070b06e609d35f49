"""The DC motor as a MuJoCo actuator plugin (``ddwmr.dcmotor``): equal to the Python layer,
thread-safe, per-model in a batch, and what happens without a compiler or against another
MuJoCo.

Equality is asserted bit for bit (``np.array_equal``): the plugin repeats the Python layer's
arithmetic operation for operation (compiled without contraction or fast-math, docs/model.md
§3.1), and both drive the same MuJoCo steps.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import threading
from pathlib import Path

import mujoco
import numpy as np
import pytest
from plugin_env import child_env, run_python

from ddwmr_twin.errors import ModelError
from ddwmr_twin.io.resources import model_path
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.mujoco.model import build_model, build_spec, compile_spec, torque_motor_xml
from ddwmr_twin.plants.mujoco.plant import MujocoPlant
from ddwmr_twin.plants.mujoco.plugin import build as plugin_build
from ddwmr_twin.plants.mujoco.plugin.config import ATTRIBUTES, PLUGIN_NAME, motor_config
from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict

REPO = Path(__file__).resolve().parent.parent
SIGNALS = ("x_m", "y_m", "theta_rad", "wheel_speed_rad_s", "current_a", "voltage_v",
           "nu_m_s", "omega_rad_s")

OPEN_LOOP = {   # the open-loop profile of tests/test_open_loop.py: 6/6 V, 6/3 V, rest
    "name": "profile", "mode": "open_loop", "duration_s": 10.0,
    "open_loop": {"segments": [{"until_s": 2.0, "voltage_v": [6.0, 6.0]},
                               {"until_s": 6.0, "voltage_v": [6.0, 3.0]},
                               {"until_s": 10.0, "voltage_v": [0.0, 0.0]}]},
}


def _with_actuator(sc, actuator: str, **plant):
    return sc.with_changes(plant=dataclasses.replace(sc.plant, actuator=actuator, **plant))


def _assert_same(a, b) -> None:
    for name in SIGNALS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name




def test_plugin_is_the_default_and_the_xml_is_self_contained() -> None:
    assert load_scenario("circle").plant.actuator == "plugin"
    assert MujocoPlant(PAPER_PARAMS).actuator.name == "plugin"
    ensure_plugin()
    m = mujoco.MjModel.from_xml_path(str(model_path()))   # the file alone, with the plugin
    assert m.nplugin == 2 and list(m.actuator_plugin) == [0, 1]
    spec = mujoco.MjSpec.from_file(str(model_path()))
    for side in ("right", "left"):
        act = spec.actuator(f"{side}_wheel_torque")
        assert act.plugin.plugin_name == PLUGIN_NAME
        cfg = act.plugin.config
        assert sorted(cfg) == sorted(ATTRIBUTES)
        # the XML holds Table 2: the same doubles as the nominal parameters
        want = motor_config(PAPER_PARAMS, side)
        for key in ATTRIBUTES:
            if key == "current_limit_a":
                assert cfg[key] == want[key] == "none"
            else:
                assert float(cfg[key]) == float(want[key]), key


def test_loader_writes_the_parameters_into_the_plugin_config() -> None:
    p = PAPER_PARAMS.with_overrides({"right": {"resistance_ohm": 0.9, "gear_ratio": 2.5},
                                     "current_limit_a": 7.5, "supply_voltage_v": 18.0})
    spec = build_spec(p)
    for side in ("right", "left"):
        act = spec.actuator(f"{side}_wheel_torque")
        assert act.plugin.config == motor_config(p, side)
        assert list(act.ctrlrange) == [-18.0, 18.0]
    cfg = spec.actuator("right_wheel_torque").plugin.config
    assert float(cfg["resistance_ohm"]) == 0.9 and float(cfg["gear_ratio"]) == 2.5
    assert float(cfg["current_limit_a"]) == 7.5


def test_torque_motor_model_needs_no_plugin() -> None:
    text = torque_motor_xml()
    assert PLUGIN_NAME not in text
    m = mujoco.MjModel.from_xml_string(text)
    assert m.nplugin == 0 and m.nu == 2 and not m.actuator_ctrllimited.any()
    assert build_model(PAPER_PARAMS, wheel_actuators="torque").nplugin == 0


@pytest.mark.parametrize("name", ["profile", "circle", "eight"])
def test_plugin_equals_the_python_layer(name: str) -> None:
    sc = scenario_from_dict(OPEN_LOOP) if name == "profile" else load_scenario(name)
    a = run(_with_actuator(sc, "plugin"))
    b = run(_with_actuator(sc, "python"))
    assert a.info["actuator"] == "plugin" and b.info["actuator"] == "python"
    _assert_same(a, b)


@pytest.mark.parametrize("integrator", ["euler", "implicit", "rk4"])
def test_plugin_equals_the_python_layer_under_every_integrator(integrator: str) -> None:
    sc = load_scenario("eight").with_changes(duration_s=2.0)
    a = run(_with_actuator(sc, "plugin", integrator=integrator))
    b = run(_with_actuator(sc, "python", integrator=integrator))
    _assert_same(a, b)


@pytest.mark.parametrize("name", ["profile", "eight"])
def test_current_limit_clamps_the_same(name: str) -> None:
    sc = scenario_from_dict(OPEN_LOOP) if name == "profile" else load_scenario("eight")
    sc = sc.with_changes(duration_s=3.0)
    free = run(_with_actuator(sc, "plugin"))
    limit = 0.5 * float(np.max(np.abs(free.current_a)))   # half the unlimited peak: it clamps
    sc = sc.with_changes(params=dataclasses.replace(sc.params, current_limit_a=limit))
    a = run(_with_actuator(sc, "plugin"))
    b = run(_with_actuator(sc, "python"))
    _assert_same(a, b)
    i = a.current_a
    assert np.max(np.abs(i)) == limit                     # clamped exactly at the limit
    assert np.count_nonzero(np.abs(i) == limit) > 10      # and held there for a while


def _drive(model: mujoco.MjModel, data: mujoco.MjData, volts: tuple[float, float],
           periods: int, out: list) -> None:
    for k in range(periods):
        data.ctrl[:] = (volts[0] * np.sin(0.01 * k), volts[1])
        mujoco.mj_step(model, data, nstep=8)
        out.append(np.concatenate([data.qpos, data.qvel, data.plugin_state]))


def test_two_mjdata_in_two_threads_equal_sequential_runs() -> None:
    m = build_model(PAPER_PARAMS)
    profiles = ((12.0, 6.0), (-8.0, 10.0))
    seq = []
    for volts in profiles:
        d, out = mujoco.MjData(m), []
        _drive(m, d, volts, 400, out)
        seq.append(np.array(out))
    datas = [mujoco.MjData(m) for _ in profiles]
    outs: list[list] = [[], []]
    barrier = threading.Barrier(2)

    def work(j: int) -> None:
        barrier.wait()
        _drive(m, datas[j], profiles[j], 400, outs[j])

    threads = [threading.Thread(target=work, args=(j,)) for j in range(2)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    for j in range(2):
        np.testing.assert_array_equal(np.array(outs[j]), seq[j])
    assert not np.array_equal(seq[0][-1], seq[1][-1])     # the two runs did differ


def test_one_mjdata_serves_models_with_other_motor_constants() -> None:
    """mujoco.batch with per-simulation models on one thread: one MjData steps models whose
    plugin config differs; each simulation must equal its own sequential run."""
    from mujoco import batch as mjbatch

    params = [PAPER_PARAMS.with_overrides({"drive": {"resistance_ohm": r, "inductance_h": ind}})
              for r, ind in ((0.7424, 0.0172), (1.3, 0.01), (0.5, 0.03))]
    models = [build_model(p) for p in params]
    b = mjbatch.Batch(models[0], nsim=3, nthread=1)
    b.set_models(models)
    b.reset()
    ctrl, ps = b.bind("ctrl"), b.bind("plugin_state")
    for _ in range(200):
        ctrl[:] = 10.0
        b.step(nstep=8)
    for i, m in enumerate(models):
        d = mujoco.MjData(m)
        for _ in range(200):
            d.ctrl[:] = 10.0
            mujoco.mj_step(m, d, nstep=8)
        np.testing.assert_array_equal(ps[i], d.plugin_state)
    assert len({float(ps[i][0]) for i in range(3)}) == 3


def test_bad_plugin_config_is_a_model_error_naming_the_attribute() -> None:
    spec = build_spec(PAPER_PARAMS)
    act = spec.actuator("left_wheel_torque")
    act.plugin.config = {**act.plugin.config, "gear_efficiency": "1.5"}
    with pytest.raises(ModelError, match=r"gear_efficiency = '1.5' is invalid.*\(0, 1\]"):
        compile_spec(spec)


def test_without_a_compiler_the_twin_falls_back_with_one_line(tmp_path: Path) -> None:
    out = tmp_path / "m.json"
    for env in ({"CC": "/nonexistent/cc"},
                {"CC": "", "PATH": str(Path(sys.executable).parent)}):
        if env.get("PATH") and any((Path(env["PATH"]) / c).exists()
                                   for c in ("cc", "gcc", "clang")):
            continue      # a compiler next to the interpreter: this variant cannot hide it
        proc = subprocess.run(
            [sys.executable, "-m", "ddwmr_twin", "step", "--duration", "0.5", "--quiet",
             "--json", str(out)], capture_output=True, text=True, cwd=REPO, timeout=300,
            env=child_env(DDWMR_TWIN_CACHE_DIR=str(tmp_path / "cache"), **env))
        assert proc.returncode == 0, proc.stderr
        lines = proc.stderr.splitlines()
        assert len(lines) == 1, proc.stderr
        assert "plugin is unavailable" in lines[0] and "'python'" in lines[0]
        assert "compiler" in lines[0]
        m = json.loads(out.read_text())
        assert m["actuator"] == "python" and m["plant"] == "mujoco"
        assert not any(tmp_path.rglob("*.so"))


def test_plugin_command_fails_cleanly_without_a_compiler(tmp_path: Path) -> None:
    proc = subprocess.run([sys.executable, "-m", "ddwmr_twin", "plugin"], capture_output=True,
                          text=True, cwd=REPO, timeout=300,
                          env=child_env(DDWMR_TWIN_CACHE_DIR=str(tmp_path), CC="/nonexistent/cc"))
    assert proc.returncode == 1
    assert proc.stderr.count("\n") == 1 and "CC='/nonexistent/cc'" in proc.stderr


def test_plugin_command_prints_the_library(tmp_path: Path) -> None:
    env = child_env(DDWMR_TWIN_CACHE_DIR=str(tmp_path))
    proc = subprocess.run([sys.executable, "-m", "ddwmr_twin", "plugin", "--path"],
                          capture_output=True, text=True, cwd=REPO, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr
    lib = Path(proc.stdout.strip())
    assert lib.is_file() and lib.parent.parent == tmp_path / "plugin"
    assert json.loads(lib.with_suffix(".json").read_text())["mujoco_version"] == \
        mujoco.mj_versionString()


def test_library_built_for_another_mujoco_is_refused_before_loading_and_refuses_itself(
        tmp_path: Path) -> None:
    """Our loader reads the version string and refuses the library without loading it; loaded
    by MuJoCo itself (its viewer, ``mj_loadPluginLibrary``), the library's own check refuses
    to register, in one line on stderr."""
    lib = tmp_path / "old.so"
    plugin_build.build(extra_flags=("-DDDWMR_BUILT_FOR_MJVERSION=4000001",), destination=lib)
    lib.with_suffix(".json").unlink()          # no manifest: the version string decides
    code = (
        "import mujoco\n"
        "from ddwmr_twin.io.resources import model_path\n"
        "from ddwmr_twin.plants.mujoco.plugin.build import PluginUnavailable\n"
        "from ddwmr_twin.plants.mujoco.plugin.library import load_library\n"
        f"try:\n    load_library({str(lib)!r})\n"
        "except PluginUnavailable as exc:\n    print('REFUSED', exc, flush=True)\n"
        "import sys\nif sys.argv[1:] == ['direct']:\n"
        f"    mujoco.mj_loadPluginLibrary({str(lib)!r})\n"
        "try:\n    mujoco.MjSpec.from_file(str(model_path()))\n    print('LOADED')\n"
        "except ValueError as exc:\n    print('NOT REGISTERED', str(exc).splitlines()[0])\n")
    v = mujoco.mj_versionString()
    for how in ("loader", "direct"):
        proc = subprocess.run([sys.executable, "-c", code, how], capture_output=True,
                              text=True, cwd=REPO, timeout=300,
                              env=child_env(DDWMR_TWIN_CACHE_DIR=str(tmp_path / "cache")))
        assert proc.returncode == 0, proc.stderr
        assert f"REFUSED plugin library {lib} was built for MuJoCo 4.0.1 but this is MuJoCo " \
               f"{v}: refused" in proc.stdout
        assert "NOT REGISTERED" in proc.stdout and "LOADED" not in proc.stdout
        if how == "loader":
            assert proc.stderr == ""               # not loaded: none of its code ran
        else:
            assert proc.stderr.splitlines() == [
                f"ddwmr.dcmotor was built for MuJoCo 4.0.1 but is loaded into MuJoCo {v}: not "
                "registered; rebuild it against this MuJoCo"]


def test_manifest_of_another_mujoco_is_refused_before_loading(tmp_path: Path) -> None:
    lib = tmp_path / "lib.so"
    lib.write_bytes(b"not a shared library")    # were it loaded, loading would fail otherwise
    man = plugin_build.Manifest(format=1, mujoco_version="4.0.1", mj_version=4000001,
                                libmujoco="/elsewhere/libmujoco.so.4.0.1",
                                source_sha256=plugin_build.source_sha256(), compiler=("cc",),
                                flags=(), platform="linux-x86_64")
    lib.with_suffix(".json").write_text(man.to_json())
    proc = run_python(
        "from ddwmr_twin.plants.mujoco.plugin.library import load_library\n"
        f"load_library({str(lib)!r})\n", DDWMR_TWIN_CACHE_DIR=str(tmp_path / "cache"))
    assert proc.returncode != 0
    last = proc.stderr.strip().splitlines()[-1]
    assert f"was built for MuJoCo 4.0.1 but this is MuJoCo {mujoco.mj_versionString()}: " \
           "refused" in last


def test_stale_cache_entry_is_rebuilt_not_loaded(tmp_path: Path) -> None:
    """A cache entry whose manifest names another MuJoCo (here with a library that cannot
    load) is never loaded: it is rebuilt, and the twin runs on the plugin."""
    env = {"DDWMR_TWIN_CACHE_DIR": str(tmp_path)}
    code = ("from ddwmr_twin.plants.mujoco.plugin.build import entry_paths, find_compiler\n"
            "print(*entry_paths(find_compiler()), sep='\\n')\n")
    proc = run_python(code, **env)
    lib, man = (Path(p) for p in proc.stdout.split())
    lib.parent.mkdir(parents=True)
    lib.write_bytes(b"garbage")
    man.write_text(json.dumps({"format": 1, "mujoco_version": "4.0.1", "mj_version": 4000001,
                               "libmujoco": "x", "source_sha256": "x", "compiler": ["cc"],
                               "flags": [], "platform": "x"}))
    proc = run_python("import ddwmr_twin as dt\n"
                   "r = dt.run(dt.load_scenario('circle'), duration_s=0.2)\n"
                   "print(r.info['actuator'])\n", **env)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == ["plugin"] and proc.stderr == ""
    assert json.loads(man.read_text())["mujoco_version"] == mujoco.mj_versionString()
    assert lib.read_bytes()[:4] == b"\x7fELF" or sys.platform == "darwin"


def test_mujoco_entry_point_loads_a_built_library_and_never_builds(tmp_path: Path) -> None:
    code = ("from ddwmr_twin.plants.mujoco.plugin.entry import load_for_mujoco\n"
            "load_for_mujoco()\n"
            "from ddwmr_twin.plants.mujoco.plugin.library import loaded_library\n"
            "print(loaded_library())\n")
    proc = run_python(code, DDWMR_TWIN_CACHE_DIR=str(tmp_path))       # empty cache
    assert proc.returncode == 0 and proc.stdout.strip() == "None" and proc.stderr == ""
    assert not any(tmp_path.rglob("*.so"))
    ensure = run_python("from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin\n"
                     "print(ensure_plugin())\n", DDWMR_TWIN_CACHE_DIR=str(tmp_path))
    built = ensure.stdout.strip()
    proc = run_python(code + "import mujoco\n"
                   "from ddwmr_twin.io.resources import model_path\n"
                   "print(mujoco.MjModel.from_xml_path(str(model_path())).nplugin)\n",
                   DDWMR_TWIN_CACHE_DIR=str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [built, "2"]


def test_mujoco_rollout_sees_the_motors() -> None:
    """The motors are in the model now, so mujoco.rollout (C, open loop) replays a run of the
    twin from its voltages alone: the same pose and currents, bit for bit."""
    from mujoco import rollout

    sc = scenario_from_dict(OPEN_LOOP).with_changes(duration_s=1.0)
    res = run(sc)
    plant = MujocoPlant(sc.params)
    plant.reset(sc.initial_pose)
    per = plant.steps_for(sc.controller.period_s)
    m, d = plant.model, plant.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    states, _ = rollout.rollout(m, mujoco.MjData(m), state0[None],
                                      np.repeat(res.voltage_v[:-1], per, axis=0)[None])
    # sample k of the run is read after period k-1, from the state it ends with (the pose
    # sensor at the chassis frame origin is the free joint's qpos exactly)
    h = plant.handles
    q = 1 + h.free_qpos               # the state row starts with the time
    pos = states[0, per - 1::per, q:q + 2]
    np.testing.assert_array_equal(pos, np.column_stack([res.x_m[1:], res.y_m[1:]]))
    adr = [int(m.plugin_stateadr[m.actuator_plugin[a]]) for a in h.actuator]
    ps0 = mujoco.mj_stateSize(m, spec) - m.npluginstate
    np.testing.assert_array_equal(states[0, per - 1::per, [ps0 + adr[0], ps0 + adr[1]]].T,
                                  res.current_a[1:])


def test_the_plant_switches_the_bindings_stage_timers_off_but_leaves_a_users_timer() -> None:
    """MuJoCo's default per-stage timers read the clock ~40 times per RK4 step (issue 23):
    a plant switches them off, so a step leaves ``data.timer`` at zero; a timer the user
    installed stays in place and keeps being called."""
    mujoco.set_mjcb_time(None)               # the bindings' default timer
    bare = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><freejoint/><geom size="0.1"/></body></worldbody></mujoco>')
    bare_data = mujoco.MjData(bare)
    mujoco.mj_step(bare, bare_data)
    assert bare_data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0.0   # it is on
    plant = MujocoPlant(PAPER_PARAMS)
    plant.advance(0.002)
    step = plant.data.timer[mujoco.mjtTimer.mjTIMER_STEP]
    assert step.number == 1 and step.duration == 0.0
    calls = []

    def users_timer() -> float:
        calls.append(1)
        return float(len(calls))

    mujoco.set_mjcb_time(users_timer)
    try:
        other = MujocoPlant(PAPER_PARAMS)
        other.advance(0.002)
        assert mujoco.get_mjcb_time() is users_timer
        assert calls and other.data.timer[mujoco.mjtTimer.mjTIMER_STEP].duration > 0.0
    finally:
        mujoco.set_mjcb_time(None)
