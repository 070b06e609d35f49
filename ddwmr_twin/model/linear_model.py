"""The paper's linear motor + chassis model, eq. (1)–(4), derived from :class:`RobotParams`.

State x = [i_R, ω_R, i_L, ω_L] (armature currents [A], *motor* shaft speeds [rad/s]),
input u = [u_R, u_L] (terminal voltages [V]), output y = [ν, ω] (forward speed [m/s], yaw
rate [rad/s]). The derivation from first principles is in docs/model.md; in short, per side s:

    L_s di_s/dt = u_s - R_s i_s - K_e,s ω_s                          (armature circuit)
    F_s = [η_s i_G,s (K_t,s i_s - B_m,s ω_s) - b_W,s ω_s / i_G,s
           - J_W,s ω̇_s / i_G,s] / r_s                                   (gearbox, wheel)
    m ν̇ = F_R + F_L,   J ω̇ = W (F_R - F_L)                            (chassis)
    r_s ω_s / i_G,s = ν ± W ω                                          (rolling, no slip)

with b_W the viscous friction at the wheel (``wheel_damping_nms``, an MJCF joint's damping;
0 on the paper's robot). Eliminating F and ν̇, ω̇ gives M ω̇_m = G (diag(c K_t) i -
diag(c B_m + b_W/(i_G r)) ω_m) with the 2×2 mass coupling M; the k-constants of eq. (4) are
the entries of the resulting A, B, C.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ddwmr_twin.model.params import RobotParams

if TYPE_CHECKING:
    import control

__all__ = ["DerivedConstants", "derived_constants", "state_matrices", "shaft_torque_gain",
           "motor_chassis_ss",
           "STATE_NAMES", "INPUT_NAMES", "OUTPUT_NAMES"]

STATE_NAMES = ("i_R", "omega_R", "i_L", "omega_L")
INPUT_NAMES = ("u_R", "u_L")
OUTPUT_NAMES = ("nu", "omega")


@dataclass(frozen=True)
class DerivedConstants:
    """The constants k1 … k9 of eq. (4) for one side (``R`` or ``L``).

    Units: k1 [1/s], k2 [V·s/(rad·H)] = [A/(rad)], k3 [1/H], k4 [rad/(A·s²)], k5 [1/s],
    k6 [rad/(A·s²)], k7 [1/s], k8 [m/rad] (m/s of ν per rad/s of motor), k9 [-] (rad/s of yaw
    per rad/s of motor: dimensionless).
    """

    k1: float
    k2: float
    k3: float
    k4: float
    k5: float
    k6: float
    k7: float
    k8: float
    k9: float


def _side_terms(params: RobotParams) -> dict[str, np.ndarray]:
    sides = (params.right, params.left)
    r = np.array([s.wheel_radius_m for s in sides], dtype=float)
    ig = np.array([s.gear_ratio for s in sides], dtype=float)
    eta = np.array([s.gear_efficiency for s in sides], dtype=float)
    jw = np.array([s.wheel_inertia_kgm2 for s in sides], dtype=float)
    bm = np.array([s.viscous_friction_nms for s in sides], dtype=float)
    kt = np.array([s.torque_constant_nm_per_a for s in sides], dtype=float)
    ke = np.array([s.ke_vs for s in sides], dtype=float)
    la = np.array([s.inductance_h for s in sides], dtype=float)
    ra = np.array([s.resistance_ohm for s in sides], dtype=float)
    bw = np.array([s.wheel_damping_nms for s in sides], dtype=float)
    return dict(r=r, ig=ig, eta=eta, jw=jw, bm=bm, kt=kt, ke=ke, la=la, ra=ra, bw=bw)


def _coupling(params: RobotParams,
              p: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a_kin, c, M⁻¹G): wheel-centre speed per motor speed [m/rad], ground force per
    motor-shaft torque [1/m], and the motor accelerations per unit ground force."""
    m = params.total_mass_kg
    j = params.total_yaw_inertia_kgm2
    w = params.half_track_m
    alpha = 1.0 / m + w * w / j          # wheel-ground force on its own side's acceleration
    beta = 1.0 / m - w * w / j           # ... on the other side's
    g = np.array([[alpha, beta], [beta, alpha]])
    a_kin = p["r"] / p["ig"]             # wheel-centre speed per motor speed [m/rad]
    c = p["eta"] * p["ig"] / p["r"]      # ground force per motor-shaft torque [1/m]
    d = p["jw"] / (p["ig"] * p["r"])     # ground force per motor acceleration [kg·m/rad]
    mass = np.diag(a_kin) + g @ np.diag(d)
    return a_kin, c, np.linalg.solve(mass, g)


def shaft_torque_gain(params: RobotParams) -> np.ndarray:
    """Motor accelerations [ω̇_mR, ω̇_mL] [rad/s²] per N·m of torque on each motor shaft
    (ahead of the gearbox, as the motor's own torque K_t·i or a friction torque), shape
    (2, 2): column k is the response to side k's shaft torque."""
    _, c, minv_g = _coupling(params, _side_terms(params))
    return minv_g @ np.diag(c)


def state_matrices(params: RobotParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (4×4), B (4×2), C (2×4) of eq. (4) for ``params``."""
    p = _side_terms(params)
    w = params.half_track_m
    a_kin, c, minv_g = _coupling(params, p)
    torque_gain = minv_g @ np.diag(c * p["kt"])   # ω̇_m per ampere
    # ω̇_m per motor rad/s: the motor's B_m through the gearbox, the wheel's own damping b_W
    # (ground force b_W ω_m / (i_G r); + 0.0 exactly where there is none)
    friction = minv_g @ np.diag(c * p["bm"] + p["bw"] / (p["ig"] * p["r"]))

    a = np.zeros((4, 4))
    b = np.zeros((4, 2))
    # armature circuits
    a[0, 0] = -p["ra"][0] / p["la"][0]
    a[0, 1] = -p["ke"][0] / p["la"][0]
    a[2, 2] = -p["ra"][1] / p["la"][1]
    a[2, 3] = -p["ke"][1] / p["la"][1]
    b[0, 0] = 1.0 / p["la"][0]
    b[2, 1] = 1.0 / p["la"][1]
    # mechanics: rows of ω̇_R, ω̇_L over [i_R, ω_R, i_L, ω_L]
    for row, k in ((1, 0), (3, 1)):
        a[row, 0] = torque_gain[k, 0]
        a[row, 2] = torque_gain[k, 1]
        a[row, 1] = -friction[k, 0]
        a[row, 3] = -friction[k, 1]
    cm = np.zeros((2, 4))
    cm[0, 1] = a_kin[0] / 2.0
    cm[0, 3] = a_kin[1] / 2.0
    cm[1, 1] = a_kin[0] / (2.0 * w)
    cm[1, 3] = -a_kin[1] / (2.0 * w)
    return a, b, cm


def derived_constants(params: RobotParams) -> dict[str, DerivedConstants]:
    """k1 … k9 of eq. (4) per side: ``{"R": DerivedConstants, "L": DerivedConstants}``.

    Signs follow the paper's matrices, so every k is positive for a robot with J < m W²
    (Table 2: 0.39 < 0.64 kg·m²); k6 and k7 change sign when J > m W².
    """
    a, b, c = state_matrices(params)
    right = DerivedConstants(
        k1=float(-a[0, 0]), k2=float(-a[0, 1]), k3=float(b[0, 0]), k4=float(a[1, 0]),
        k5=float(-a[1, 1]), k6=float(-a[1, 2]), k7=float(a[1, 3]), k8=float(c[0, 1]),
        k9=float(c[1, 1]))
    left = DerivedConstants(
        k1=float(-a[2, 2]), k2=float(-a[2, 3]), k3=float(b[2, 1]), k4=float(a[3, 2]),
        k5=float(-a[3, 3]), k6=float(-a[3, 0]), k7=float(a[3, 1]), k8=float(c[0, 3]),
        k9=float(-c[1, 3]))
    return {"R": right, "L": left}


def motor_chassis_ss(params: RobotParams) -> control.StateSpace:
    """Eq. (4) as a python-control state space with named signals.

    States ``i_R, omega_R, i_L, omega_L``; inputs ``u_R, u_L`` [V]; outputs ``nu`` [m/s],
    ``omega`` [rad/s].
    """
    a, b, c = state_matrices(params)
    import control  # lazy: python-control (and matplotlib) only for this state space

    return control.ss(a, b, c, np.zeros((2, 2)), states=list(STATE_NAMES),
                      inputs=list(INPUT_NAMES), outputs=list(OUTPUT_NAMES),
                      name="motor_chassis")
