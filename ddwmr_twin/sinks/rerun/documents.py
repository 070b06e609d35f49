"""The markdown documents of a recording: the metrics and the scenario that ran."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddwmr_twin.io.format import format_number
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sinks.rerun.compare import agreement_markdown
from ddwmr_twin.sinks.rerun.world import pose_source

__all__ = ["metrics_markdown", "scenario_markdown"]


def metrics_markdown(metrics: dict[str, Any] | None, results: Sequence[SimulationResult]) -> str:
    """Markdown of the run's metrics: a short table, then the full JSON."""
    lines = ["# Metrics", ""]
    if not metrics:
        return "\n".join([*lines, "No metrics were given."])
    if isinstance(metrics.get("agreement"), dict):   # --compare: the point of it, first
        lines += [agreement_markdown(metrics["agreement"]), "## Each plant", ""]
    per_plant = [metrics]
    if isinstance(metrics.get("analytic"), dict):
        per_plant.append(metrics["analytic"])
    head = "| | " + " | ".join(str(m.get("plant", "?")) for m in per_plant) + " |"
    lines += [head, "|---" * (len(per_plant) + 1) + "|"]

    def row(label: str, get) -> None:
        vals = []
        for m in per_plant:
            try:
                vals.append(format_number(get(m)))
            except (KeyError, TypeError):
                vals.append("n/a")
        lines.append(f"| {label} | " + " | ".join(vals) + " |")

    if "rrmse_percent" in metrics:
        row("tracking", lambda m: "yes" if m["tracking"] else "NO (lost the path)")
        row("worst error after settling [m]",
            lambda m: m["verdict"]["max_tracking_error_m"])
        row("worst error at [s]", lambda m: m["verdict"]["max_tracking_error_time_s"])
        row("worst error limit [m]", lambda m: m["verdict"]["max_tracking_error_limit_m"])
        row("final error [m]", lambda m: m["final_error"]["position_m"])
        row("RMSE θ [rad]", lambda m: m["rmse"]["theta_rad"])
        row("RMSE position [m]", lambda m: m["rmse"]["position_m"])
        row("RRMSE X [%]", lambda m: m["rrmse_percent"]["x"])
        row("RRMSE Y [%]", lambda m: m["rrmse_percent"]["y"])
        row("RRMSE θ [%]", lambda m: m["rrmse_percent"]["theta"])
        row("steady RMSE position [m]", lambda m: m["steady_rmse"]["position_m"])
        row("max wheel slip [m/s]", lambda m: m["max_wheel_slip_m_s"])
        row("settling time (band) [s]", lambda m: m["settling_time_s"])
    if "step_response" in metrics:
        row("step voltage [V]", lambda m: m["step_response"]["step_voltage_v"])
        row("ν peak [m/s per V]", lambda m: m["step_response"]["v_peak"])
        row("ν final [m/s per V]", lambda m: m["step_response"]["v_final"])
        row("ω peak [rad/s per V]", lambda m: m["step_response"]["omega_peak"])
        row("ω final [rad/s per V]", lambda m: m["step_response"]["omega_final"])
    row("max abs u [V]", lambda m: m["max_abs_voltage_v"])
    row("max abs i [A]", lambda m: m["max_abs_current_a"])
    row("electrical energy [J]", lambda m: m["electrical_energy_j"])
    row("wall time [s]", lambda m: m["wall_time_s"])
    warned = [(m.get("plant", "?"), w) for m in per_plant for w in m.get("warnings") or ()]
    if warned:
        lines += ["", "**Warnings:**"]
        lines += [f"- {plant}: **{w['kind'].replace('_', ' ')}** at t = {w['time_s']:.2f} s "
                  f"({format_number(w['value'], 3)} {w['unit']}, limit "
                  f"{format_number(w['limit'], 3)}): {w['hint']}" for plant, w in warned]
    elif per_plant and all("warnings" in m for m in per_plant):
        lines += ["", "No warnings (docs/warnings.md lists what is checked)."]
    events = [e for r in results for e in r.events]
    if events:
        lines += ["", "**Events:**"]
        lines += [f"- t = {e.time_s:g} s: {e.kind}: {e.description}" for e in events]
    lines += ["", "## All metrics (JSON)", "", "```json",
              json.dumps(metrics, indent=2, default=str), "```"]
    return "\n".join(lines)

def scenario_markdown(scenario: Scenario, results: Sequence[SimulationResult],
                       log_stride_hz: float) -> str:
    """Markdown of the scenario: what ran, then its TOML text (or a summary if built in code)."""
    r0 = results[0]
    lines = [f"# Scenario `{scenario.name}`", ""]
    if scenario.description:
        lines += [scenario.description, ""]
    lines += ["| what ran | |", "|---|---|",
              f"| mode | {scenario.mode} |",
              f"| plants | {', '.join(r.plant for r in results)} |",
              f"| simulated time [s] | {r0.time_s[-1]:g} |",
              f"| control rate [Hz] | {r0.control_rate_hz:g} |",
              f"| physics timestep [s] | {format_number(r0.physics_timestep_s)} |",
              f"| MuJoCo integrator / actuator | {scenario.plant.integrator} / "
              f"{scenario.plant.actuator} |",
              f"| logging rate [Hz] | {log_stride_hz:g} |",
              *[f"| 3D robot | {pose_source(r)} |" for r in results], ""]
    text = None
    if scenario.source:
        try:
            text = Path(scenario.source).read_text(encoding="utf-8")
        except OSError:
            text = None
    if text is not None:
        lines += [f"Source: `{scenario.source}` (values given on the command line, such as "
                  "the duration, override the file; the table above is what ran).", "",
                  "```toml", text.rstrip("\n"), "```"]
    else:
        p = scenario.initial_pose
        lines += ["Built in code (no file). Summary:", "", "```text",
                  f"duration_s    = {scenario.duration_s:g}",
                  f"initial_pose  = x {p.x_m:g} m, y {p.y_m:g} m, θ {p.theta_rad:g} rad",
                  f"reference     = {json.dumps(scenario.reference_spec, default=str)}",
                  f"voltage_profile = {_profile_text(scenario.voltage_profile)}",
                  f"controller    = {scenario.controller}",
                  f"plant         = {scenario.plant}",
                  "```"]
    return "\n".join(lines)


def _profile_text(profile: Any) -> str:
    if isinstance(profile, tuple):
        return str([(v.until_s, v.voltage_v) for v in profile])
    return (f"{profile.description or 'voltage series'} ({profile.time_s.size} samples, "
            f"peak {profile.peak_v:g} V)")
