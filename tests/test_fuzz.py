"""Bad input never gives a traceback: property-based tests of scenario files and CLI arguments.

Every input either runs (exit 0), stops because the simulation failed (exit 1), or is refused
with exit code 2 and exactly one line on stderr naming the culprit. ``ddwmr_twin.cli.main.main`` is
called in-process; an exception escaping it fails the test (hypothesis prints the input).
Generated scenarios are short (at most 0.05 s simulated) and mostly on the analytic plant, so
the whole file runs in a few minutes; in total it draws more than 1000 examples.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from ddwmr_twin.cli.main import main

PROG = "ddwmr-twin"
SCALE = float(os.environ.get("DDWMR_FUZZ_SCALE", "1"))
"""Multiplies every example count (e.g. DDWMR_FUZZ_SCALE=10 for a long local hunt)."""


def _n(count: int) -> int:
    return max(1, int(count * SCALE))

FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                     HealthCheck.data_too_large])


@pytest.fixture(scope="module")
def workdir():
    with tempfile.TemporaryDirectory(prefix="ddwmr-fuzz-") as d:
        yield Path(d)


# -------------------------------------------------------------------------------- TOML writer

def _toml_string(s: str) -> str:
    out = []
    for ch in s:
        o = ord(ch)
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif o < 0x20 or o == 0x7F:
            out.append(f"\\u{o:04X}")
        elif 0xD800 <= o <= 0xDFFF:      # a lone surrogate cannot be written at all
            out.append("\\uFFFD")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _toml_string(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_string(str(k))} = {_toml_value(x)}"
                               for k, x in v.items()) + "}"
    raise TypeError(type(v))


def to_toml(doc: dict[str, Any]) -> str:
    """A TOML document (every table inline) for a dict of TOML-representable values."""
    return "".join(f"{_toml_string(str(k))} = {_toml_value(v)}\n" for k, v in doc.items())


# -------------------------------------------------------------------------------- strategies

SHORT = st.sampled_from([0.002, 0.01, 0.02, 0.05])
scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.sampled_from([0, -1, 1, 1e308, -1e308, 1e-300, 2**62, 0.5, 3.0]),
    st.text(max_size=12),
    st.booleans(),
)
junk = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=4),
    st.dictionaries(st.text(max_size=8), inner, max_size=3)), max_leaves=8)


def maybe(value_strategy, bad=junk, odds: int = 15):
    """Mostly a sensible value; once in ``odds + 1`` draws anything at all."""
    # (hypothesis favours the ends of an integer range, so the rare pick is in the middle)
    return st.integers(0, odds).flatmap(lambda i: bad if i == odds // 2 else value_strategy)


def _rare(draw, odds: int) -> bool:
    return draw(st.integers(0, odds)) == odds // 2


references = st.one_of(
    st.fixed_dictionaries({"type": st.just("circle")}, optional={
        "radius_m": maybe(st.floats(0.1, 2.0)), "period_s": maybe(st.floats(1.0, 60.0)),
        "center_m": maybe(st.tuples(st.floats(-1, 1), st.floats(-1, 1)).map(list)),
        "clockwise": maybe(st.booleans())}),
    st.fixed_dictionaries({"type": st.just("eight")}, optional={
        "amplitude_m": maybe(st.tuples(st.floats(0.1, 1), st.floats(0.1, 1)).map(list)),
        "period_s": maybe(st.floats(1.0, 60.0))}),
    st.fixed_dictionaries({"type": st.just("lissajous"),
                           "center_m": maybe(st.just([0.0, 0.0])),
                           "amplitude_m": maybe(st.just([0.5, 0.3])),
                           "angular_rate_rad_s": maybe(st.just([0.2, 0.4]))}),
    st.fixed_dictionaries({"type": st.just("spline"),
                           "times_s": maybe(st.lists(st.floats(0, 10), max_size=5)),
                           "waypoints_m": maybe(st.lists(
                               st.tuples(st.floats(-2, 2), st.floats(-2, 2)).map(list),
                               max_size=5))}),
    junk,
)

sensors = st.fixed_dictionaries({}, optional={
    "mode": maybe(st.sampled_from(["ideal", "realistic"])),
    "seed": maybe(st.integers(0, 2**32)),
    "latency_periods": maybe(st.integers(0, 5)),
    "encoder": maybe(st.fixed_dictionaries({}, optional={
        "enabled": maybe(st.booleans()), "counts_per_rev": maybe(st.integers(1, 10**6)),
        "location": maybe(st.sampled_from(["motor", "wheel"])),
        "window_periods": maybe(st.integers(1, 10))})),
    "pose": maybe(st.fixed_dictionaries({}, optional={
        "enabled": maybe(st.booleans()), "rate_hz": maybe(st.floats(1.0, 1000.0)),
        "sigma_position_m": maybe(st.floats(0.0, 0.01)),
        "sigma_heading_rad": maybe(st.floats(0.0, 0.01))})),
    "current": maybe(st.fixed_dictionaries({}, optional={
        "enabled": maybe(st.booleans()), "sigma_a": maybe(st.floats(0.0, 0.1))})),
})

fault_time = maybe(st.sampled_from([0.0, 0.004, 0.01, 0.03]))
faults = st.lists(st.one_of(
    st.fixed_dictionaries({"type": st.just("payload"), "time_s": fault_time,
                           "mass_kg": maybe(st.floats(0.1, 20.0))},
                          optional={"offset_m": maybe(st.just([0.1, 0.0, 0.05]))}),
    st.fixed_dictionaries({"type": st.just("weak_motor"), "time_s": fault_time,
                           "side": maybe(st.sampled_from(["right", "left"])),
                           "voltage_factor": maybe(st.floats(0.0, 1.0))},
                          optional={"duration_s": maybe(st.floats(0.001, 0.05))}),
    st.fixed_dictionaries({"type": st.just("slip_patch"),
                           "center_m": maybe(st.just([0.8, 0.0])),
                           "size_m": maybe(st.just([0.3, 0.3]))},
                          optional={"friction": maybe(st.floats(0.001, 1.0)),
                                    "time_s": fault_time}),
    st.fixed_dictionaries({"type": st.just("push"), "time_s": fault_time,
                           "force_n": maybe(st.just([50.0, -20.0]))},
                          optional={"duration_s": maybe(st.floats(0.001, 0.05)),
                                    "torque_nm": maybe(st.floats(-5, 5))}),
    st.fixed_dictionaries({"type": st.just("encoder_dropout"), "time_s": fault_time,
                           "duration_s": maybe(st.floats(0.001, 0.05))},
                          optional={"side": maybe(st.sampled_from(["right", "left", "both"])),
                                    "reading": maybe(st.sampled_from(["hold", "zero"]))}),
    junk), max_size=3)

plants = st.fixed_dictionaries({}, optional={
    "type": maybe(st.sampled_from(["analytic", "analytic", "analytic", "mujoco"])),
    "timestep_s": maybe(st.sampled_from([0.00025, 0.0005, 0.001, 0.002])),
    "integrator": maybe(st.sampled_from(["euler", "implicit", "implicitfast", "rk4"])),
    "actuator": maybe(st.sampled_from(["plugin", "python", "native"])),
})

parameters = st.fixed_dictionaries({}, optional={
    "chassis_mass_kg": maybe(st.floats(0.5, 100.0)),
    "supply_voltage_v": maybe(st.floats(1.0, 100.0)),
    "current_limit_a": maybe(st.floats(0.5, 50.0), odds=2),
    "com_offset_m": maybe(st.floats(0.0, 0.2)),
    "drive": maybe(st.fixed_dictionaries({}, optional={
        "gear_ratio": maybe(st.floats(0.5, 50.0)),
        "resistance_ohm": maybe(st.floats(0.1, 10.0))})),
    "contact": maybe(st.fixed_dictionaries({}, optional={
        "wheel_friction": maybe(st.floats(0.1, 3.0))})),
})

controller = st.fixed_dictionaries({}, optional={
    "rate_hz": maybe(st.sampled_from([500.0, 250.0, 1000.0])),
    "outer_poles": maybe(st.lists(st.floats(-20, -0.5), min_size=2, max_size=2),
                         st.lists(st.floats(-20, 1), max_size=5)),
    "inner_design": maybe(st.sampled_from(["place", "lqr"])),
    "velocity_feedback": maybe(st.sampled_from(["measured", "command"])),
    "allow_reverse": maybe(st.booleans()),
    "type": maybe(st.sampled_from(["paper", "kanayama", "mpc", "nope", "x.py:C", "os:path"])),
})


@st.composite
def scenario_docs(draw) -> dict[str, Any]:
    mode = draw(maybe(st.sampled_from(["tracking", "tracking", "open_loop"])))
    doc: dict[str, Any] = {"mode": mode, "duration_s": draw(maybe(SHORT, st.sampled_from(
        [0.0, -1.0, math.nan, math.inf, 1e9, 0.0031, "1", True, [0.01]])))}
    if mode == "open_loop" or _rare(draw, 9):
        until = st.lists(st.floats(0.001, 1.0), min_size=1, max_size=3, unique=True).map(sorted)
        volts = st.tuples(st.floats(-30, 30), st.floats(-30, 30)).map(list)
        segments = until.flatmap(lambda us: st.tuples(*[
            st.fixed_dictionaries({"until_s": maybe(st.just(u)), "voltage_v": maybe(volts)})
            for u in us]).map(list))
        doc["open_loop"] = draw(maybe(st.fixed_dictionaries({"segments": maybe(segments)})))
    if mode != "open_loop" or _rare(draw, 9):
        doc["reference"] = draw(references)
    for key, strat in (("plant", plants), ("parameters", parameters),
                       ("controller", controller), ("sensors", sensors), ("faults", faults),
                       ("initial_pose", st.fixed_dictionaries({}, optional={
                           "x_m": maybe(st.floats(-2, 2)), "theta_rad": maybe(
                               st.floats(-20, 20))})),
                       ("metrics", st.fixed_dictionaries({}, optional={
                           "settle_band_m": maybe(st.floats(0.001, 0.1))}))):
        if draw(st.booleans()):
            doc[key] = draw(strat)
    if "plant" not in doc or not isinstance(doc["plant"], dict):
        doc.setdefault("plant", {"type": "analytic"})
    if _rare(draw, 5):              # a stray key somewhere
        doc[draw(st.text(min_size=1, max_size=8))] = draw(junk)
    if _rare(draw, 5):
        doc["name"] = draw(maybe(st.text(max_size=10)))
    return doc


def _call(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exc:
            # argparse's --help (also abbreviated: --he) exits 0 after printing the help;
            # anything else leaving main is a bug.
            assert exc.code == 0 and "usage:" in out.getvalue(), (argv, exc.code)
            code = 0
    return code, out.getvalue(), err.getvalue()


def _check(code: int, err: str, what: Any, *, in_hypothesis: bool = True) -> None:
    if in_hypothesis:
        event(f"exit {code}")
    assert code in (0, 1, 2), (code, err, what)
    assert "Traceback" not in err, (err, what)
    if code == 2:
        lines = err.strip("\n").split("\n")
        assert len(lines) == 1, (err, what)
        assert lines[0].startswith(f"{PROG}: error: "), (err, what)
        assert len(lines[0]) > len(f"{PROG}: error: ") + 5, (err, what)
    if code == 1:
        assert err.strip(), what


_counter = iter(range(10**9))


def _write(workdir: Path, text: str | bytes) -> str:
    p = workdir / f"s{next(_counter)}.toml"
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text, encoding="utf-8")
    return str(p)


# -------------------------------------------------------------------------------- the tests

@settings(FUZZ, max_examples=_n(1200))
@given(doc=scenario_docs(), extra=st.lists(st.sampled_from(
    [["--plant", "analytic"], ["--sensors", "realistic"], ["--sensors", "ideal"],
     ["--duration", "0.01"]]), max_size=2))
def test_scenario_documents(workdir, doc, extra):
    """Random scenario documents: valid structure with random, malformed or missing values."""
    path = _write(workdir, to_toml(doc))
    argv = [path, "--quiet", "--json", str(workdir / "m.json")] + [a for e in extra for a in e]
    code, _, err = _call(argv)
    _check(code, err, doc)
    if code == 0:
        m = json.loads((workdir / "m.json").read_text())
        assert m["sim_time_s"] <= 0.05 + 1e-9


@settings(FUZZ, max_examples=_n(150))
@given(text=st.one_of(st.text(max_size=200), st.binary(max_size=100)))
def test_raw_text(workdir, text):
    """Arbitrary text or bytes as a scenario file (invalid TOML, bad UTF-8, empty)."""
    code, _, err = _call([_write(workdir, text), "--quiet"])
    _check(code, err, text)


VALID = """mode = "tracking"
duration_s = 0.02
[reference]
type = "circle"
[plant]
type = "analytic"
[sensors]
mode = "realistic"
[[faults]]
type = "push"
time_s = 0.004
force_n = [30.0, 0.0]
duration_s = 0.004
"""


@settings(FUZZ, max_examples=_n(100))
@given(cut=st.integers(0, len(VALID)), insert=st.text(max_size=6))
def test_mutated_file(workdir, cut, insert):
    """A valid file with a random cut and insertion."""
    text = VALID[:cut] + insert + VALID[cut:]
    code, _, err = _call([_write(workdir, text), "--quiet"])
    _check(code, err, text)


def _options(workdir: Path):
    num = st.sampled_from(["0", "1", "-1", "nan", "inf", "-inf", "abc", "", "1e400", "0.01",
                           "2", "0.5", "1e-12", "3"])
    path_json = st.sampled_from([str(workdir / "o.json"), "/nonexistent-dir/o.json",
                                 str(workdir), ""])
    path_rrd = st.sampled_from([str(workdir / "o.rrd"), str(workdir / "o.txt"),
                                "/nonexistent-dir/o.rrd"])
    return st.one_of(
        st.tuples(st.just("--plant"), st.sampled_from(["mujoco", "analytic", "gazebo", ""])),
        st.tuples(st.just("--actuator"), st.sampled_from(["plugin", "python", "native", "rust"])),
        st.tuples(st.just("--duration"), num),
        st.tuples(st.just("--json"), path_json),
        st.tuples(st.just("--record"), path_rrd),
        st.tuples(st.just("--log-rate"), num),
        st.tuples(st.just("--sensors"), st.sampled_from(["ideal", "realistic", "noisy"])),
        st.tuples(st.just("--samples"), st.sampled_from(["1", "2", "0", "-3", "x", "1.5"])),
        st.tuples(st.just("--spread"), num),
        st.tuples(st.just("--distribution"), st.sampled_from(["uniform", "normal", "cauchy"])),
        st.tuples(st.just("--sampler"), st.sampled_from(["random", "lhs", "sobol"])),
        st.tuples(st.just("--seed"), num),
        st.tuples(st.just("--workers"), st.sampled_from(["1", "0", "-1", "x"])),
        st.tuples(st.just("--sample"), st.sampled_from(["0", "1", "-1", "x"])),
        st.tuples(st.sampled_from(["--quiet", "--compare", "--no-progress", "--list", "--help",
                                   "--resume", "--bogus", "-z", "--", "--dur"])),
        st.tuples(st.text(max_size=6)),
    )


@settings(FUZZ, max_examples=_n(600))
@given(data=st.data())
def test_cli_arguments(workdir, data):
    """Random argument lists: options with good and bad values, unknown options, junk."""
    short = _write(workdir, VALID) if not (workdir / "short.toml").exists() else \
        str(workdir / "short.toml")
    if not (workdir / "short.toml").exists():
        os.replace(short, workdir / "short.toml")
        short = str(workdir / "short.toml")
    notoml = workdir / "plain.txt"
    notoml.write_text("hello")
    positional = data.draw(st.sampled_from(
        [short, short, "circle", "step", "fault_push", "nope", "", str(workdir),
         str(notoml), "/nonexistent/x.toml", None]))
    opts = data.draw(st.lists(_options(workdir), max_size=5))
    argv = [a for o in opts for a in o]
    if positional is not None:
        argv.insert(data.draw(st.integers(0, len(argv))), positional)
    if positional in ("circle", "step", "fault_push") or any(
            a in ("circle", "step", "fault_push") for a in argv):
        argv += ["--duration", "0.01"]          # built-ins last 30 s: keep it short
    argv.append("--no-progress")
    code, _, err = _call(argv)
    _check(code, err, argv)


@pytest.mark.parametrize("line, expected", [
    ('outer_poles = [-1.0, -1.0]', 0),                                 # Ackermann takes it
    ('inner_poles = [-50.0, -50.0, -50.0, -84.0, -120.0, -124.0]', 2),  # 3 > 2 inputs
])
def test_repeated_poles(workdir, line, expected):
    """Found by the fuzzer: repeated poles once escaped as a traceback from control.place."""
    text = ('mode = "tracking"\nduration_s = 0.01\n[reference]\ntype = "circle"\n'
            '[metrics]\nmax_final_error_m = 100.0\n'      # 10 ms: not yet on the path
            f'[plant]\ntype = "analytic"\n[controller]\n{line}\n')
    code, _, err = _call([_write(workdir, text), "--quiet"])
    _check(code, err, text, in_hypothesis=False)
    assert code == expected


@pytest.mark.parametrize("argv", [["circle", "--bogus\nx"], ["circle", "\n0"],
                                  ["circle\r\n", "--quiet"]])
def test_newlines_in_arguments_stay_one_line(argv):
    """Found by the fuzzer: an argument holding a newline once made a two-line message."""
    code, _, err = _call(argv)
    _check(code, err, argv, in_hypothesis=False)


FUZZ_TESTS = (test_scenario_documents, test_raw_text, test_mutated_file, test_cli_arguments)


def test_examples_counted():
    """The settings the fuzz tests really run with draw more than 1000 examples in total at
    the default scale, and DDWMR_FUZZ_SCALE multiplies every count."""
    counts = [f._hypothesis_internal_use_settings.max_examples for f in FUZZ_TESTS]
    assert counts == [_n(c) for c in (1200, 150, 100, 600)]
    if SCALE >= 1.0:
        assert sum(counts) >= 1000
