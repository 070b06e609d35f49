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
    motor = f" ({m['actuator']} motors)" if m.get("actuator") else ""
    print(f"scenario {m['scenario']}  plant {m['plant']}{motor}  {m['sim_time_s']:.1f} s "
          f"simulated in {m['wall_time_s']:.2f} s")
    if "rrmse_percent" in m:
        r = m["rrmse_percent"]
        print(f"  {'':<22}{'X':>9}{'Y':>9}{'theta':>9}")
        print(f"  {'RRMSE [%]':<22}{_f(r['x']):>9}{_f(r['y']):>9}{_f(r['theta']):>9}")
        e = m["rmse"]
        print(f"  {'RMSE [m, m, rad]':<22}{_f(e['x_m'], digits=4):>9}"
              f"{_f(e['y_m'], digits=4):>9}{_f(e['theta_rad'], digits=4):>9}")
        s = m["steady_rmse"]
        print(f"  steady-state RMSE after {s['window_start_s']:g} s: position "
              f"{_f(s['position_m'], ' mm', 1e3)}, heading {_f(s['theta_rad'], ' rad', 1, 4)}")
        print(f"  settling time (1 cm band): {_f(m['settling_time_s'], ' s')}")
    if "step_response" in m:
        sr = m["step_response"]
        print(f"  step {sr['step_voltage_v']:g} V, per volt: v peak {sr['v_peak']:.4f} m/s, "
              f"v final {sr['v_final']:.4f} m/s, omega peak {sr['omega_peak']:.4f} rad/s, "
              f"omega final {sr['omega_final']:.4f} rad/s")
    print(f"  max |u| {m['max_abs_voltage_v']:.2f} V, max |i| {m['max_abs_current_a']:.2f} A, "
          f"electrical energy {m['electrical_energy_j']:.1f} J")


def print_agreement(a: dict[str, Any]) -> None:
    """Print the twin-vs-analytic agreement figures of ``--compare``."""
    print(f"agreement twin vs analytic: position RMS {_f(a['position_rms_m'], scale=1e3)}"
          f" mm (max {_f(a['position_max_m'], scale=1e3)} mm), heading RMS "
          f"{_f(a['theta_rms_rad'], digits=4)} rad")
