"""The DC-motor plugin's hardening: a prebuilt library without a compiler and its version
string, the transmissions it refuses, its state across time jumps, its clips, and its
warnings.

Where the plugin and the Python layer are meant to agree (the same integrator and step: the
plugin is ``PythonDCMotor``'s arithmetic in C, docs/model.md §3.1), they are compared with
``np.array_equal``.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import sys
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
from plugin_env import run_python

from ddwmr_twin.errors import ModelError, PluginUnavailable, PluginWarning
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.plants.mujoco import actuators
from ddwmr_twin.plants.mujoco.actuators import MotorStep, PythonDCMotor, make_actuator
from ddwmr_twin.plants.mujoco.model import build_model, build_spec, compile_spec
from ddwmr_twin.plants.mujoco.plugin import build as plugin_build
from ddwmr_twin.plants.mujoco.plugin import library
from ddwmr_twin.plants.mujoco.plugin.config import NSTATE, PLUGIN_NAME, PLUGIN_VERSION
from ddwmr_twin.plants.mujoco.plugin.library import (
    FALLBACK_ENV,
    LIBRARY_ENV,
    check_version,
    ensure_plugin,
    read_version,
)
from ddwmr_twin.sim.loop import run
from ddwmr_twin.sim.scenario import load_scenario, scenario_from_dict

REPO = Path(__file__).resolve().parent.parent
NO_CC = "/nonexistent/cc"
"""``$CC`` naming no executable: :func:`~.build.find_compiler` then finds no compiler."""

SIGNALS = ("x_m", "y_m", "theta_rad", "wheel_speed_rad_s", "current_a", "voltage_v",
           "nu_m_s", "omega_rad_s")




_LOAD = ("import warnings\nwarnings.simplefilter('always')\n"
         "from ddwmr_twin.plants.mujoco.plugin.library import ensure_plugin\n"
         "print(ensure_plugin())\n")
"""A process that loads the plugin and prints the library it loaded (mujoco only: cheap)."""


# ------------------------------------------------------------ 1. prebuilt library, version


def test_the_library_carries_the_version_the_python_side_expects() -> None:
    v = read_version(ensure_plugin())
    assert v is not None
    assert v.plugin_version == PLUGIN_VERSION and v.nstate == NSTATE
    assert v.mj_version == mujoco.mj_version() and v.mujoco_version == mujoco.mj_versionString()
    assert v.source_sha256 == plugin_build.source_sha256()      # the builder passed it


def test_without_a_compiler_a_library_built_earlier_in_the_cache_is_used(
        tmp_path, monkeypatch) -> None:
    cache = tmp_path / "cache"
    monkeypatch.setenv("DDWMR_TWIN_CACHE_DIR", str(cache))
    lib, _ = plugin_build.build()                  # built earlier, where a compiler was
    code = (_LOAD + "from ddwmr_twin.plants.mujoco.plugin.build import find_compiler\n"
            "try:\n    find_compiler()\nexcept Exception as exc:\n    print('NO', exc)\n")
    bindir = str(Path(sys.executable).parent)
    hide = [({"CC": NO_CC}, "NO the C compiler CC=")]
    if not any((Path(bindir) / c).exists() for c in ("cc", "gcc", "clang")):
        hide.append(({"CC": "", "PATH": bindir}, "NO no C compiler found"))   # none on PATH
    for env, says in hide:
        hidden = run_python(code, DDWMR_TWIN_CACHE_DIR=str(cache), **env)
        assert hidden.returncode == 0, hidden.stderr
        assert hidden.stdout.splitlines()[0] == str(lib) and hidden.stderr == ""
        assert hidden.stdout.splitlines()[1].startswith(says)
    assert list(cache.rglob("*.so")) == [lib]                     # nothing built


def test_without_a_compiler_the_library_named_by_the_environment_is_used(tmp_path) -> None:
    lib = tmp_path / "shipped" / "libddwmr_dcmotor.so"
    lib.parent.mkdir()
    shutil.copyfile(ensure_plugin(), lib)                          # no manifest beside it
    proc = run_python(_LOAD, DDWMR_TWIN_CACHE_DIR=str(tmp_path / "empty"), CC=NO_CC,
                   **{LIBRARY_ENV: str(lib)})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(lib) and proc.stderr == ""
    assert not (tmp_path / "empty").exists()


@pytest.fixture(scope="module")
def version_99(tmp_path_factory) -> Path:
    """A library of another plugin version (``-DDDWMR_PLUGIN_VERSION=99``), manifest gone."""
    lib = tmp_path_factory.mktemp("v99") / "ddwmr_dcmotor.so"
    plugin_build.build(extra_flags=("-DDDWMR_PLUGIN_VERSION=99",), destination=lib)
    lib.with_suffix(".json").unlink()
    return lib


def test_a_library_of_another_plugin_version_is_refused_naming_both(version_99) -> None:
    with pytest.raises(PluginUnavailable) as info:
        check_version(version_99)
    msg = str(info.value)
    assert "\n" not in msg
    assert f"is ddwmr.dcmotor plugin version 99 ({NSTATE} state values) but this ddwmr-twin " \
           f"expects plugin version {PLUGIN_VERSION} ({NSTATE} state values): refused" in msg


def test_a_file_without_a_version_string_is_refused(tmp_path) -> None:
    fake = tmp_path / "fake.so"
    fake.write_bytes(b"\x7fELF" + bytes(64))
    with pytest.raises(PluginUnavailable, match=r"carries no ddwmr\.dcmotor version string "
                       rf"\(this ddwmr-twin expects plugin version {PLUGIN_VERSION} for MuJoCo "):
        check_version(fake)


def test_a_refused_named_library_is_rebuilt_with_a_compiler_and_warned_about(
        version_99, monkeypatch) -> None:
    monkeypatch.setattr(library, "_state", {})          # a process that has loaded nothing
    monkeypatch.setenv(LIBRARY_ENV, str(version_99))
    with pytest.warns(PluginWarning, match=rf"{LIBRARY_ENV} ignored: plugin library "
                      r".* is ddwmr\.dcmotor plugin version 99 .*; building the plugin instead"):
        path = ensure_plugin()
    assert path != version_99 and read_version(path).plugin_version == PLUGIN_VERSION


def test_a_refused_named_library_without_a_compiler_falls_back_with_one_warning(
        version_99, tmp_path) -> None:
    code = ("import warnings\nwarnings.simplefilter('always')\n"
            "from ddwmr_twin.model.params import PAPER_PARAMS\n"
            "from ddwmr_twin.plants.mujoco.actuators import make_actuator\n"
            "with warnings.catch_warnings(record=True) as seen:\n"
            "    warnings.simplefilter('always')\n"
            "    a = make_actuator('plugin', PAPER_PARAMS)\n"
            "print(a.name)\n"
            "for w in seen:\n    print(w.category.__name__, '|', w.message)\n")
    proc = run_python(code, DDWMR_TWIN_CACHE_DIR=str(tmp_path), CC=NO_CC,
                   **{LIBRARY_ENV: str(version_99)})
    assert proc.returncode == 0, proc.stderr
    name, *seen = proc.stdout.splitlines()
    assert name == "python" and len(seen) == 1 and proc.stderr == ""
    assert seen[0].startswith("PluginWarning | ddwmr-twin: the DC-motor plugin is unavailable "
                              f"({LIBRARY_ENV}: plugin library {version_99} is ddwmr.dcmotor "
                              "plugin version 99")
    assert seen[0].endswith("using the Python actuator layer ('python') instead")


def test_the_fallback_is_a_plugin_warning_once(monkeypatch) -> None:
    def unavailable() -> None:
        raise PluginUnavailable("no C compiler found (test)")

    monkeypatch.setattr(actuators, "ensure_plugin", unavailable)
    monkeypatch.delenv(FALLBACK_ENV, raising=False)
    with pytest.warns(PluginWarning, match=r"^ddwmr-twin: the DC-motor plugin is unavailable "
                      r"\(no C compiler found \(test\)\); using the Python actuator layer "
                      r"\('python'\) instead$"):
        a = make_actuator("plugin", PAPER_PARAMS)
    assert isinstance(a, PythonDCMotor)
    with warnings.catch_warnings():     # once per process tree: no second warning
        warnings.simplefilter("error")
        assert isinstance(make_actuator("plugin", PAPER_PARAMS), PythonDCMotor)


# ------------------------------------------------------------------ 2. the transmission


def test_gear_other_than_1_is_refused_naming_actuator_joint_and_value() -> None:
    spec = build_spec(PAPER_PARAMS)
    spec.actuator("left_wheel_torque").gear = [2.5, 0.0, 0.0, 0.0, 0.0, 0.0]
    with pytest.raises(ModelError) as info:
        compile_spec(spec)
    msg = str(info.value)
    assert "\n" not in msg
    assert (f"{PLUGIN_NAME}: actuator 'left_wheel_torque' on joint 'left_wheel' has gear 2.5; "
            "accepted: gear 1 (the gearbox is the config attribute gear_ratio)") in msg


_ONE_JOINT = """
<mujoco>
  <extension><plugin plugin="ddwmr.dcmotor"/></extension>
  <worldbody>
    <body name="cart"><joint name="rail" type="{joint}"/><geom size="0.1" mass="1"/>
      <site name="tip"/></body>
  </worldbody>
  {tendon}
  <actuator>
    <plugin name="drive" plugin="ddwmr.dcmotor" {target}>
      <config key="resistance_ohm" value="1"/><config key="inductance_h" value="0.01"/>
      <config key="torque_constant_nm_per_a" value="0.1"/>
      <config key="back_emf_constant_vs" value="0.1"/><config key="gear_ratio" value="10"/>
      <config key="gear_efficiency" value="0.9"/><config key="viscous_friction_nms" value="0"/>
      <config key="supply_voltage_v" value="12"/><config key="current_limit_a" value="none"/>
    </plugin>
  </actuator>
</mujoco>
"""


@pytest.mark.parametrize(("joint", "tendon", "target", "says"), [
    ("slide", "", 'joint="rail"', "actuator 'drive' drives joint 'rail', a slide joint; "
                                  "accepted: a hinge joint"),
    ("ball", "", 'joint="rail"', "actuator 'drive' drives joint 'rail', a ball joint; "
                                 "accepted: a hinge joint"),
    ("hinge", '<tendon><fixed name="t"><joint joint="rail" coef="1"/></fixed></tendon>',
     'tendon="t"', "actuator 'drive' has a tendon transmission; accepted: a hinge joint"),
    ("hinge", "", 'site="tip"', "actuator 'drive' has a site transmission; accepted: a hinge"),
])
def test_a_transmission_other_than_a_hinge_is_refused(joint, tendon, target, says) -> None:
    ensure_plugin()
    xml = _ONE_JOINT.format(joint=joint, tendon=tendon, target=target)
    with pytest.raises(ValueError, match=f"{PLUGIN_NAME}: {says}"):
        mujoco.MjModel.from_xml_string(xml)
    ok = _ONE_JOINT.format(joint="hinge", tendon="", target='joint="rail"')
    assert mujoco.MjModel.from_xml_string(ok).nplugin == 1        # the accepted one compiles


PAPER_XML = (REPO / "models" / "ddwmr.xml").read_text()


@pytest.mark.parametrize(("edit", "says"), [
    (('joint="right_wheel" gear="1"', 'joint="right_wheel" gear="3"'),
     "actuator 'right_wheel_torque' on joint 'right_wheel' has gear 3; accepted: gear 1"),
    (('<joint name="left_wheel" type="hinge"', '<joint name="left_wheel" type="slide"'),
     "actuator 'left_wheel_torque' drives joint 'left_wheel', a slide joint; accepted: a "
     "hinge joint"),
])
def test_a_robot_file_with_a_refused_plugin_instance_is_one_line_exit_2(
        tmp_path, capsys, edit, says) -> None:
    from ddwmr_twin.cli.main import main

    assert edit[0] in PAPER_XML
    robot = tmp_path / "robot.xml"
    robot.write_text(PAPER_XML.replace(*edit))
    out = tmp_path / "m.json"
    code = main(["circle", "--robot", str(robot), "--duration", "0.1", "--quiet", "--json",
                 str(out)])
    stdout, err = capsys.readouterr()
    assert code == 2 and stdout == "" and not out.exists(), err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert lines[0].endswith(f"robot.xml: {PLUGIN_NAME}: {says}" + (
        " (the gearbox is the config attribute gear_ratio)" if "gear 1" in says else "")), err


# ------------------------------------------------------------------ 3. time jumps


def _drive(m: mujoco.MjModel, d: mujoco.MjData, steps: int, k0: int = 0) -> np.ndarray:
    """``steps`` steps under a varying voltage (k0: the profile's start); each row the state
    after a step: qpos, qvel, the plugin state but its time ([3])."""
    keep = [i for i in range(m.npluginstate) if i % NSTATE != 3]
    out = []
    for k in range(k0, k0 + steps):
        d.ctrl[:] = (16.0 * math.sin(0.02 * k), 10.0 - 0.1 * k)
        mujoco.mj_step(m, d)
        out.append(np.concatenate([d.qpos, d.qvel, d.plugin_state[keep]]))
    return np.array(out)


INTEGRATORS = ("rk4", "euler", "implicitfast")


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_after_mj_resetdata_the_trajectory_is_a_fresh_ones(integrator) -> None:
    m = build_model(PAPER_PARAMS, integrator=integrator)
    fresh = _drive(m, mujoco.MjData(m), 120)
    d = mujoco.MjData(m)
    _drive(m, d, 77, k0=500)
    mujoco.mj_resetData(m, d)
    assert np.array_equal(_drive(m, d, 120), fresh)


@pytest.mark.parametrize("integrator", INTEGRATORS)
def test_after_a_reset_to_a_keyframe_at_another_time_the_trajectory_is_the_same(
        integrator) -> None:
    """MuJoCo's motion is time-invariant here: a keyframe at t = 1.7 s gives the trajectory of
    one at t = 0, bit for bit (the plugin took the first step's stages for a jump before)."""
    spec = build_spec(PAPER_PARAMS, integrator=integrator)
    m0 = compile_spec(spec)
    spec.add_key(name="late", time=1.7, qpos=m0.qpos0.tolist())
    spec.add_key(name="zero", time=0.0, qpos=m0.qpos0.tolist())
    m = compile_spec(spec)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 1)
    at_zero = _drive(m, d, 120)
    _drive(m, d, 30, k0=300)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    assert d.time == 1.7
    assert np.array_equal(_drive(m, d, 120), at_zero)


def _restore_physics(m, d, state: np.ndarray, *, time_s: float) -> None:
    """Put ``d`` back to the integration ``state`` (time, qpos, qvel, the solver's warmstart,
    ctrl, the motors' currents) at ``time_s``, the plugin's other state values left as they
    were."""
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    old = d.plugin_state.copy()
    mujoco.mj_setState(m, d, state, spec)
    keep = [i for i in range(m.npluginstate) if i % NSTATE != 0]
    d.plugin_state[keep] = old[keep]            # the step's memory from the other trajectory
    d.time = time_s


@pytest.mark.parametrize("integrator", INTEGRATORS)
@pytest.mark.parametrize("jump", ["back", "forward"])
def test_a_time_jump_starts_a_fresh_trajectory(integrator, jump) -> None:
    """The state of t = 0 put back at t = 0 (d->time set backwards) or at t + 10 s (forwards
    by many steps) after another trajectory: the same trajectory as from a fresh MjData."""
    m = build_model(PAPER_PARAMS, integrator=integrator)
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, state0, spec)
    fresh = _drive(m, d, 120)
    t_end = d.time
    _restore_physics(m, d, state0, time_s=0.0 if jump == "back" else t_end + 10.0)
    assert np.array_equal(_drive(m, d, 120), fresh)


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_both_motor_layers_agree_across_a_time_jump(integrator) -> None:
    """A plant whose ``data.time`` is moved between periods: the plugin and the Python layer
    both start a fresh step memory there, and stay bit-equal."""
    from ddwmr_twin.plants.base import Pose
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant

    runs = []
    for actuator in ("plugin", "python"):
        plant = MujocoPlant(PAPER_PARAMS, actuator=actuator, integrator=integrator)
        assert plant.actuator.name == actuator
        plant.reset(Pose(0.0, 0.0, 0.0))
        out = []
        for k in range(150):
            plant.set_voltage(12.0 * math.sin(0.05 * k), 8.0)
            if k == 60:
                plant.data.time += 0.37                  # a jump forward between periods
            plant.advance(0.002)
            out.append(np.concatenate([plant.data.qpos, plant.data.qvel,
                                       plant.actuator.currents()]))
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])


# ------------------------------------------------------------------ 4. clips and timesteps


def _with_actuator(sc, actuator: str, **plant):
    return sc.with_changes(plant=dataclasses.replace(sc.plant, actuator=actuator, **plant))


def _equal(a, b) -> None:
    for name in SIGNALS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


@pytest.mark.parametrize(("integrator", "timestep_s"), [
    ("rk4", 0.0005), ("euler", 0.0005), ("implicitfast", 0.0005), ("implicitfast", 0.002),
    ("rk4", 0.001)])
def test_plugin_equals_the_python_layer_at_other_timesteps(integrator, timestep_s) -> None:
    sc = load_scenario("eight").with_changes(duration_s=0.4)
    a = run(_with_actuator(sc, "plugin", integrator=integrator, timestep_s=timestep_s))
    b = run(_with_actuator(sc, "python", integrator=integrator, timestep_s=timestep_s))
    assert a.info["actuator"] == "plugin" and b.info["actuator"] == "python"
    _equal(a, b)


def _limited_mean(i0: float, ss: float, lim: float, tau: float, h: float) -> tuple[float, float]:
    """Oracle: (end, mean over h) of i(t) = ss + (i0 - ss) e^{-t/tau} held at ±lim once it
    reaches it, i0 clipped to ±lim first, by quadrature of the clipped path (no closed form
    shared with the code)."""
    from scipy.integrate import quad

    i0 = min(max(i0, -lim), lim)

    def i(t: float) -> float:
        return min(max(ss + (i0 - ss) * math.exp(-t / tau), -lim), lim)

    mean, _ = quad(i, 0.0, h, epsabs=1e-13, epsrel=1e-13, limit=200)
    return i(h), mean / h


@pytest.mark.parametrize(("i0", "u", "w"), [
    (0.0, 24.0, 0.0),      # reaches +lim within the step
    (0.0, -24.0, 0.0),     # reaches -lim
    (9.0, 24.0, 0.0),      # starts beyond +lim (a set current): clipped, held
    (-9.0, 0.0, 30.0),     # starts beyond -lim, back-EMF pulls it further down
    (1.0, 3.0, 20.0),      # inside the limit all step
])
def test_the_current_limit_is_the_clipped_exponential(i0, u, w) -> None:
    """One step of the motor with a 4 A limit against quadrature of the clipped current; the
    step is 10 ms (τ_e = 23 ms), long enough for the crossing to fall inside it. Measured: the
    end current exact (0 A: the limit, or the same exponential), the torque within 4.2e-14
    N·m (the quadrature's rounding, on a torque of 3.6 N·m); asserted within a few ulps of
    4 A (4e-15 A) and 1.5e-13 N·m (3.5×)."""
    d = PAPER_PARAMS.side("right")
    lim, h = 4.0, 0.010
    step = MotorStep(d, current_limit_a=lim, supply_voltage_v=24.0, timestep_s=h)
    end, tau = step.step(i0, u, w)
    ss = (u - d.ke_vs * w) / d.resistance_ohm
    want_end, want_mean = _limited_mean(i0, ss, lim, step.tau_e, h)
    assert abs(end - want_end) <= 4e-15
    want_tau = d.gear_efficiency * d.gear_ratio * (d.torque_constant_nm_per_a * want_mean
                                                   - d.viscous_friction_nms * w)
    assert abs(tau - want_tau) <= 1.5e-13


OPEN_LOOP_REVERSAL = {   # launch, full reverse, coast: the current crosses both limits
    "name": "reversal", "mode": "open_loop", "duration_s": 1.2,
    "open_loop": {"segments": [{"until_s": 0.4, "voltage_v": [20.0, 14.0]},
                               {"until_s": 0.8, "voltage_v": [-20.0, -24.0]},
                               {"until_s": 1.2, "voltage_v": [0.0, 6.0]}]},
}


def test_the_current_limit_clips_both_ways_the_same_in_both_layers() -> None:
    sc = scenario_from_dict(OPEN_LOOP_REVERSAL)
    free = run(_with_actuator(sc, "python"))
    peak = float(np.max(np.abs(free.current_a)))
    lim = 0.4 * peak
    sc = sc.with_changes(params=dataclasses.replace(sc.params, current_limit_a=lim))
    a = run(_with_actuator(sc, "plugin"))
    b = run(_with_actuator(sc, "python"))
    _equal(a, b)
    i = a.current_a
    assert np.count_nonzero(i == lim) > 5 and np.count_nonzero(i == -lim) > 5
    assert np.max(np.abs(i)) == lim


@pytest.mark.parametrize("integrator", ["rk4", "euler"])
def test_a_current_set_beyond_the_limit_is_clipped_the_same_in_both_layers(integrator) -> None:
    """Currents of ±9 A set under a 4 A limit (``set_currents``: a start in motion): both
    layers start the step from the limit, bit for bit, and end it at the limit (the voltage
    drives the current further out)."""
    from ddwmr_twin.plants.base import Pose
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant

    params = dataclasses.replace(PAPER_PARAMS, current_limit_a=4.0)
    runs = []
    for actuator in ("plugin", "python"):
        plant = MujocoPlant(params, actuator=actuator, integrator=integrator)
        plant.reset(Pose(0.0, 0.0, 0.0))
        plant.actuator.set_currents(9.0, -9.0)
        mujoco.mj_forward(plant.model, plant.data)
        plant.set_voltage(24.0, -24.0)
        out = []
        for _ in range(5):
            plant.advance(0.002)
            out.append((*plant.actuator.currents(), *plant.data.qvel))
        runs.append(np.array(out))
    assert np.array_equal(runs[0], runs[1])
    assert np.array_equal(runs[0][:, :2], np.tile([4.0, -4.0], (5, 1)))
