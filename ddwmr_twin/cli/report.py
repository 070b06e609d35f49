"""What the CLI prints: the summary table of a run (study tables live in
:mod:`ddwmr_twin.cli.study`)."""

from __future__ import annotations

from typing import Any

from ddwmr_twin.io.format import format_number

__all__ = ["print_summary_table", "print_agreement"]


def _f(v: Any, unit: str = "", scale: float = 1.0, digits: int = 2) -> str:
    return format_number(v, digits, fixed=True, scale=scale, unit=unit)


def print_summary_table(m: dict[str, Any]) -> None:
    """Print the metrics ``m`` of one run (as :func:`ddwmr_twin.sim.metrics.metrics` gives)."""
    print(f"scenario {m['scenario']}  plant {m['plant']}  {m['sim_time_s']:.1f} s simulated "
          f"in {m['wall_time_s']:.2f} s")
    if "rrmse_percent" in m:
        e = m["rmse"]
        r = m["rrmse_percent"]
        print(f"  {'':<22}{'theta':>9}{'X':>9}{'Y':>9}")
        print(f"  {'RMSE [rad, m, m]':<22}{_f(e['theta_rad'], digits=4):>9}"
              f"{_f(e['x_m'], digits=4):>9}{_f(e['y_m'], digits=4):>9}")
        print(f"  {'RRMSE [%]':<22}{_f(r['theta']):>9}{_f(r['x']):>9}{_f(r['y']):>9}")
        s = m["steady_rmse"]
        print(f"  steady-state RMSE after {s['window_start_s']:g} s: heading "
              f"{_f(s['theta_rad'], ' rad', 1, 4)}, position {_f(s['position_m'], ' mm', 1e3)}")
        print(f"  settling time (1 cm band): {_f(m['settling_time_s'], ' s')}")
        f = m["final_error"]
        verdict = "yes" if m["tracking"] else "NO (lost the path)"
        print(f"  tracking: {verdict}: final error {_f(f['position_m'], ' mm', 1e3)} "
              f"(limit {m['max_final_error_m'] * 1e3:g} mm), heading "
              f"{_f(f['theta_rad'], ' rad', 1, 4)}")
    if "step_response" in m:
        sr = m["step_response"]
        print(f"  step {sr['step_voltage_v']:g} V, per volt: v peak {sr['v_peak']:.4f} m/s, "
              f"v final {sr['v_final']:.4f} m/s, omega peak {sr['omega_peak']:.4f} rad/s, "
              f"omega final {sr['omega_final']:.4f} rad/s")
    slip = m.get("max_wheel_slip_m_s")
    slip_txt = "" if slip is None else f", max wheel slip {slip:.3f} m/s"
    print(f"  max |u| {m['max_abs_voltage_v']:.2f} V, max |i| {m['max_abs_current_a']:.2f} A, "
          f"electrical energy {m['electrical_energy_j']:.1f} J{slip_txt}")


def print_agreement(a: dict[str, Any]) -> None:
    """Print the twin-vs-analytic agreement figures of ``--compare``."""
    print(f"agreement twin vs analytic: position RMS {_f(a['position_rms_m'], scale=1e3)}"
          f" mm (max {_f(a['position_max_m'], scale=1e3)} mm), heading RMS "
          f"{_f(a['theta_rms_rad'], digits=4)} rad")
