"""Open-loop step of paper Fig. 12: u_aR = 1 V, u_aL = 0, from rest; prints peak and final ν, ω.

Run from the repository root::

    PYTHONPATH=. python benchmarks/step_response.py

Rows: the analytic model of eq. (4) (:class:`~ddwmr_twin.plants.analytic.AnalyticPlant`), the
MuJoCo twin with our DC-motor layer (the default integrator, at the largest step not above
the default that divides the 1 ms sampling period: 1 ms) and with MuJoCo's native dcmotor (at
0.25 ms: it is first order in the step, docs/model.md §3.2), and the paper's nominal values
(Tran & Vu 2024, §4.2). See docs/model.md for the discussion of the gap.
"""

from __future__ import annotations

import control

from ddwmr_twin.model.linear_model import motor_chassis_ss
from ddwmr_twin.model.names import DEFAULT_TIMESTEP_S
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams
from ddwmr_twin.plants.analytic import AnalyticPlant
from ddwmr_twin.plants.base import Plant, Pose
from ddwmr_twin.plants.mujoco.plant import MujocoPlant

PERIOD_S = 0.001            # sampling period [s]
DURATION_S = 4.0            # the slowest pole decays as e^{-22 t}: settled long before
PAPER_NU_M_S = 0.0317       # paper §4.2, nominal ν from u_aR
PAPER_OMEGA_RAD_S = 0.159   # paper §4.2, nominal ω from u_aR


def step_figures(plant: Plant) -> dict[str, float]:
    """Peak and final ν [m/s], ω [rad/s] and the peak times [s] of the 1 V right step."""
    plant.reset(Pose(0.0, 0.0, 0.0))
    plant.set_voltage(1.0, 0.0)
    best = {"nu": (0.0, 0.0), "omega": (0.0, 0.0)}
    nu = om = 0.0
    for k in range(1, round(DURATION_S / PERIOD_S) + 1):
        plant.advance(PERIOD_S)
        plant.read()                       # body_velocity uses the heading read() updates
        nu, om = plant.body_velocity()
        t = k * PERIOD_S
        if nu > best["nu"][0]:
            best["nu"] = (nu, t)
        if om > best["omega"][0]:
            best["omega"] = (om, t)
    return {"peak_nu": best["nu"][0], "t_peak_nu": best["nu"][1], "final_nu": nu,
            "peak_omega": best["omega"][0], "t_peak_omega": best["omega"][1], "final_omega": om}


def main(params: RobotParams = PAPER_PARAMS) -> None:
    """Print the table (Markdown)."""
    print(f"Step u_aR = 1 V, u_aL = 0 (paper Fig. 12); m = {params.total_mass_kg:.4g} kg, "
          f"J = {params.total_yaw_inertia_kgm2:.4f} kg·m²")
    gain = control.dcgain(motor_chassis_ss(params))
    print(f"DC gain of eq. (4): ν {gain[0, 0]:.5f} m/s/V, ω {gain[1, 0]:.5f} rad/s/V\n")
    rows = [("analytic, eq. (4)", step_figures(AnalyticPlant(params))),
            ("MuJoCo, our motor layer", step_figures(
                MujocoPlant(params, timestep_s=min(DEFAULT_TIMESTEP_S, PERIOD_S)))),
            ("MuJoCo, native dcmotor", step_figures(
                MujocoPlant(params, actuator="native", timestep_s=2.5e-4)))]
    print("| model | peak ν [m/s] (t) | final ν [m/s] | peak ω [rad/s] (t) | final ω [rad/s] |")
    print("|---|---|---|---|---|")
    for name, f in rows:
        print(f"| {name} | {f['peak_nu']:.5f} ({f['t_peak_nu']:.3f} s) | {f['final_nu']:.5f} | "
              f"{f['peak_omega']:.5f} ({f['t_peak_omega']:.3f} s) | {f['final_omega']:.5f} |")
    print(f"| paper §4.2 (nominal) | {PAPER_NU_M_S} | — | {PAPER_OMEGA_RAD_S} | — |")
    ana = rows[0][1]
    print(f"\nanalytic vs paper: peak ν {100 * (ana['peak_nu'] / PAPER_NU_M_S - 1):+.1f} %, "
          f"peak ω {100 * (ana['peak_omega'] / PAPER_OMEGA_RAD_S - 1):+.1f} %; "
          f"final ν {100 * (ana['final_nu'] / PAPER_NU_M_S - 1):+.1f} %, "
          f"final ω {100 * (ana['final_omega'] / PAPER_OMEGA_RAD_S - 1):+.1f} %")


if __name__ == "__main__":
    main()
