"""What the CLI prints: the summary table of a run (study tables live in
:mod:`ddwmr_twin.cli.study`)."""

from __future__ import annotations

import os
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddwmr_twin.io.format import format_bytes, format_number, format_si

__all__ = ["print_summary_table", "print_agreement", "output_line", "announce",
           "announce_figures", "silence_stdout", "verdict_line", "untracked_message",
           "warning_line"]


def _f(v: Any, unit: str = "", scale: float = 1.0, digits: int = 2) -> str:
    return format_number(v, digits, fixed=True, scale=scale, unit=unit)


def print_summary_table(m: dict[str, Any]) -> None:
    """Print the metrics ``m`` of one run (as :func:`ddwmr_twin.sim.metrics.metrics` gives)."""
    motor = f" ({m['actuator']} motors)" if m.get("actuator") else ""
    print(f"scenario {m['scenario']}  plant {m['plant']}{motor}  {m['sim_time_s']:.1f} s "
          f"simulated in {m['wall_time_s']:.2f} s")
    if "rrmse_percent" in m:
        e = m["rmse"]
        r = m["rrmse_percent"]
        print(f"  {'':<22}{'theta':>9}{'X':>9}{'Y':>9}")
        print(f"  {'RMSE [rad, m, m]':<22}{_f(e['theta_rad'], digits=4):>9}"
              f"{_f(e['x_m'], digits=4):>9}{_f(e['y_m'], digits=4):>9}")
        print(f"  {'RRMSE [%]':<22}{_f(r['theta']):>9}{_f(r['x']):>9}{_f(r['y']):>9}")
        s = m["steady_rmse"]
        print(f"  steady-state RMSE after {s['window_start_s']:g} s: heading "
              f"{format_si(s['theta_rad'], 'rad')}, position {format_si(s['position_m'], 'm')}")
        print(f"  settling time (1 cm band): {_f(m['settling_time_s'], ' s')}")
        print(f"  {verdict_line(m)}")
    if "step_response" in m:
        sr = m["step_response"]
        print(f"  step {sr['step_voltage_v']:g} V, per volt: v peak {sr['v_peak']:.4f} m/s, "
              f"v final {sr['v_final']:.4f} m/s, omega peak {sr['omega_peak']:.4f} rad/s, "
              f"omega final {sr['omega_final']:.4f} rad/s")
    slip = m.get("max_wheel_slip_m_s")
    slip_txt = "" if slip is None else f", max wheel slip {slip:.3f} m/s"
    print(f"  max |u| {m['max_abs_voltage_v']:.2f} V, max |i| {m['max_abs_current_a']:.2f} A, "
          f"electrical energy {m['electrical_energy_j']:.1f} J{slip_txt}")
    if m.get("physics_timestep_note"):
        print(f"  note: {m['physics_timestep_note']}")
    for w in m.get("warnings") or ():
        print(f"  {warning_line(w)}")


def warning_line(w: dict[str, Any]) -> str:
    """One run warning (:func:`ddwmr_twin.sim.diagnostics.run_warnings`) for people."""
    return (f"warning: {w['kind'].replace('_', ' ')} ({format_number(w['value'], 3)} "
            f"{w['unit']}, limit {format_number(w['limit'], 3)}): {w['hint']}")


def verdict_line(m: dict[str, Any]) -> str:
    """``tracking: yes|NO …``: the whole-run verdict of the metrics ``m`` of a closed-loop
    run: the worst position error after the settling time with its time, the final error
    (two lines)."""
    f = m["final_error"]
    v = m.get("verdict") or {}
    final = (f"final error {_f(f['position_m'], ' mm', 1e3)} (limit "
             f"{m['max_final_error_m'] * 1e3:g} mm), heading {_f(f['theta_rad'], ' rad', 1, 4)}")
    worst = v.get("max_tracking_error_m")
    whole = "" if worst is None else (
        f"worst error after {v['window_start_s']:g} s {format_si(worst, 'm')} at "
        f"{v['max_tracking_error_time_s']:.2f} s (limit "
        f"{format_si(v['max_tracking_error_limit_m'], 'm')}); ")
    if m["tracking"]:
        head = "tracking: yes"
    elif "max_tracking_error" in v.get("failed", ()):
        head = "tracking: NO (lost the path during the run)"
    else:
        head = "tracking: NO (ended off the path)"
    return f"{head}\n    {whole}{final}"


def untracked_message(m: dict[str, Any]) -> str:
    """One line: why the run of metrics ``m`` did not track (for the exit-1 error)."""
    v = m.get("verdict") or {}
    parts = []
    if "max_tracking_error" in v.get("failed", ()):
        parts.append(f"position error {v['max_tracking_error_m']:.4g} m at t = "
                     f"{v['max_tracking_error_time_s']:.3f} s > max_tracking_error_m = "
                     f"{v['max_tracking_error_limit_m']:.4g} m ({v['limit_source']})")
    if not v or "final_error" in v.get("failed", ()):
        parts.append(f"final position error {m['final_error']['position_m']:.4g} m > "
                     f"metrics.max_final_error_m = {m['max_final_error_m']:g} m")
    return (f"the robot did not track its reference on the {m['plant']} plant: "
            + "; ".join(parts))


def print_agreement(a: dict[str, Any]) -> None:
    """Print the twin-vs-analytic agreement figures of ``--compare``."""
    print(f"agreement twin vs analytic: position RMS {format_si(a['position_rms_m'], 'm')} "
          f"(max {format_si(a['position_max_m'], 'm')}), heading RMS "
          f"{format_si(a['theta_rms_rad'], 'rad')} "
          f"(max {format_si(a.get('theta_max_rad'), 'rad')})")


def output_line(path: str | os.PathLike[str], what: str) -> str:
    """The line said once an output file is complete: its path, its size, and for a Rerun
    recording how to open it. ``what`` names the content (``"metrics JSON"``, …)."""
    p = Path(path)
    size = format_bytes(p.stat().st_size)
    line = f"wrote {p} ({what}, {size})"
    if p.suffix == ".rrd":
        line += f"; open it with: rerun {shlex.quote(str(p))}"
    return line


def announce(path: str | os.PathLike[str] | None, what: str, *, quiet: bool = False) -> None:
    """Print :func:`output_line` on stderr (the summary on stdout stays pipeable); nothing
    for ``None`` (no file was asked for) or when ``quiet``."""
    if path is not None and not quiet:
        print(output_line(path, what), file=sys.stderr, flush=True)


def announce_figures(directory: str | os.PathLike[str], paths: Sequence[Path], *,
                     quiet: bool = False) -> None:
    """One line on stderr for the PNG figures written into ``directory``: count, total size,
    names (nothing when ``quiet``)."""
    if quiet:
        return
    if not paths:
        print(f"wrote no figures into {directory} (the run kept no series to draw)",
              file=sys.stderr, flush=True)
        return
    total = sum(Path(p).stat().st_size for p in paths)
    names = ", ".join(Path(p).name for p in paths)
    print(f"wrote {len(paths)} PNG figure{'s' if len(paths) != 1 else ''} into "
          f"{directory} ({format_bytes(total)}): {names}", file=sys.stderr, flush=True)


def silence_stdout() -> None:
    """The reader of stdout went away (``… | head``): send the rest of stdout to the null
    device, so neither later prints nor the flush at exit raise ``BrokenPipeError``."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (AttributeError, OSError, ValueError):  # not a real file (e.g. captured)
        sys.stdout = open(os.devnull, "w", encoding="utf-8")
