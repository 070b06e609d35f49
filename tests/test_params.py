"""Parameters: validation (every refusal names its field) and the derived constants of eq. (4).

The constants k1 … k9 of :mod:`ddwmr_twin.model.linear_model` are checked against two oracles that
share no code with it: a Newton–Euler derivation solved numerically (any parameters, per side
different), and the closed form of the symmetric case written out below.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.model.linear_model import derived_constants, motor_chassis_ss, state_matrices
from ddwmr_twin.model.params import PAPER_PARAMS, ContactParams, DriveParams, RobotParams

# ---------------------------------------------------------------------------------------------
# Validation
# ---------------------------------------------------------------------------------------------

DRIVE_FIELDS = [f.name for f in dataclasses.fields(DriveParams)
                if f.name != "back_emf_constant_vs"]
ROBOT_FIELDS = ["chassis_mass_kg", "chassis_yaw_inertia_kgm2", "half_track_m", "com_offset_m",
                "caster_distance_m", "caster_radius_m", "supply_voltage_v", "input_delay_s"]
CONTACT_FIELDS = [f.name for f in dataclasses.fields(ContactParams)]
ZERO_ALLOWED = {"viscous_friction_nms", "wheel_damping_nms", "coulomb_friction_nm", "com_offset_m",
                "input_delay_s"}

BAD_VALUES = {
    "negative": -1.0,
    "zero": 0.0,
    "nan": math.nan,
    "inf": math.inf,
    "minus_inf": -math.inf,
    "none": None,
    "string": "1.0",
    "bool": True,
    "list": [1.0],
}


def _bad_cases(fields: list[str]) -> list[tuple[str, str]]:
    return [(name, kind) for name in fields for kind in BAD_VALUES
            if not (kind == "zero" and name in ZERO_ALLOWED)]


@pytest.mark.parametrize(("name", "kind"), _bad_cases(DRIVE_FIELDS))
def test_drive_params_refuse_bad_values(name: str, kind: str) -> None:
    with pytest.raises(ParameterError, match=rf"DriveParams\.{name}\b"):
        DriveParams(**{name: BAD_VALUES[kind]})


@pytest.mark.parametrize(("name", "kind"), _bad_cases(ROBOT_FIELDS))
def test_robot_params_refuse_bad_values(name: str, kind: str) -> None:
    with pytest.raises(ParameterError, match=rf"RobotParams\.{name}\b"):
        RobotParams(**{name: BAD_VALUES[kind]})


@pytest.mark.parametrize(("name", "kind"), _bad_cases(CONTACT_FIELDS))
def test_contact_params_refuse_bad_values(name: str, kind: str) -> None:
    with pytest.raises(ParameterError, match=rf"ContactParams\.{name}\b"):
        ContactParams(**{name: BAD_VALUES[kind]})


@pytest.mark.parametrize("kind", [k for k in BAD_VALUES if k != "none"])
def test_optional_fields_refuse_bad_values_but_accept_none(kind: str) -> None:
    with pytest.raises(ParameterError, match=r"RobotParams\.current_limit_a\b"):
        RobotParams(current_limit_a=BAD_VALUES[kind])
    with pytest.raises(ParameterError, match=r"DriveParams\.back_emf_constant_vs\b"):
        DriveParams(back_emf_constant_vs=BAD_VALUES[kind])
    assert RobotParams(current_limit_a=None).current_limit_a is None
    assert DriveParams(back_emf_constant_vs=None).back_emf_constant_vs is None


def test_upper_bounds_and_cross_field_constraints() -> None:
    with pytest.raises(ParameterError, match=r"DriveParams\.gear_efficiency\b"):
        DriveParams(gear_efficiency=1.01)
    assert DriveParams(gear_efficiency=1.0).gear_efficiency == 1.0
    with pytest.raises(ParameterError, match=r"RobotParams\.com_offset_m\b"):
        RobotParams(com_offset_m=0.25, caster_distance_m=0.25)   # at the caster: not allowed
    with pytest.raises(ParameterError, match=r"RobotParams\.caster_radius_m\b"):
        RobotParams(caster_radius_m=0.1)                          # larger than the wheels
    with pytest.raises(ParameterError, match=r"RobotParams\.chassis_yaw_inertia_kgm2\b"):
        RobotParams(chassis_yaw_inertia_kgm2=0.03, chassis_mass_kg=15.0, com_offset_m=0.05)


def test_sub_structures_must_have_their_type() -> None:
    with pytest.raises(ParameterError, match=r"RobotParams\.right\b"):
        RobotParams(right={"wheel_radius_m": 0.07})
    with pytest.raises(ParameterError, match=r"RobotParams\.left\b"):
        RobotParams(left=None)
    with pytest.raises(ParameterError, match=r"RobotParams\.contact\b"):
        RobotParams(contact=1.5)


def test_params_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        PAPER_PARAMS.chassis_mass_kg = 1.0  # type: ignore[misc]


@pytest.mark.parametrize(("overrides", "named"), [
    ({"chassis_mas_kg": 15.0}, "chassis_mas_kg"),
    ({"right": {"wheel_radius": 0.07}}, "right.wheel_radius"),
    ({"left": {"Kt": 0.6}}, "left.Kt"),
    ({"drive": {"gear": 3.0}}, "drive.gear"),
    ({"contact": {"mu": 1.0}}, "contact.mu"),
])
def test_unknown_override_keys_are_named(overrides: dict, named: str) -> None:
    with pytest.raises(ParameterError, match=rf"unknown parameter '?{named}'?"):
        PAPER_PARAMS.with_overrides(overrides)


@pytest.mark.parametrize(("overrides", "named"), [
    ({"chassis_mass_kg": None}, r"RobotParams\.chassis_mass_kg"),
    ({"drive": {"resistance_ohm": -0.7}}, r"DriveParams\.resistance_ohm"),
    ({"right": {"inductance_h": math.nan}}, r"DriveParams\.inductance_h"),
    ({"contact": {"wheel_friction": "high"}}, r"ContactParams\.wheel_friction"),
    ({"right": 0.07}, r"'right'"),
    ({"drive": [1]}, r"'drive'"),
])
def test_bad_override_values_are_named(overrides: dict, named: str) -> None:
    with pytest.raises(ParameterError, match=named):
        PAPER_PARAMS.with_overrides(overrides)


def test_overrides_apply_per_side_and_to_both() -> None:
    p = PAPER_PARAMS.with_overrides({"drive": {"gear_ratio": 3.0},
                                     "right": {"wheel_radius_m": 0.07}, "half_track_m": 0.25})
    assert p.right.gear_ratio == p.left.gear_ratio == 3.0
    assert p.right.wheel_radius_m == 0.07
    assert p.left.wheel_radius_m == PAPER_PARAMS.left.wheel_radius_m
    assert p.half_track_m == 0.25
    assert PAPER_PARAMS.right.gear_ratio == 2.0          # the original is untouched


@pytest.mark.parametrize("order", ["drive first", "side first"])
def test_a_sides_own_value_wins_over_drive(order) -> None:
    """[parameters.drive] for both sides, [parameters.right] for one: the side's own value
    wins, whichever order the tables come in."""
    drive, right = {"resistance_ohm": 0.8}, {"resistance_ohm": 0.9}
    table = {"drive": drive, "right": right} if order == "drive first" else \
        {"right": right, "drive": drive}
    p = PAPER_PARAMS.with_overrides(table)
    assert p.right.resistance_ohm == 0.9
    assert p.left.resistance_ohm == 0.8


def test_a_sides_own_value_wins_in_a_scenario_file(tmp_path) -> None:
    from ddwmr_twin.sim.scenario import load_scenario

    f = tmp_path / "s.toml"
    f.write_text('mode = "tracking"\nduration_s = 1.0\n[reference]\ntype = "circle"\n'
                 "[parameters.drive]\nresistance_ohm = 0.8\ninductance_h = 0.02\n"
                 "[parameters.right]\nresistance_ohm = 0.9\n")
    p = load_scenario(str(f)).params
    assert (p.right.resistance_ohm, p.left.resistance_ohm) == (0.9, 0.8)
    assert p.right.inductance_h == p.left.inductance_h == 0.02


def test_back_emf_constant_defaults_to_torque_constant() -> None:
    d = DriveParams()
    assert d.back_emf_constant_vs is None
    assert d.ke_vs == d.torque_constant_nm_per_a == 0.6303
    d2 = DriveParams(back_emf_constant_vs=0.5)
    assert d2.ke_vs == 0.5
    p = dataclasses.replace(PAPER_PARAMS, right=d2)
    k = derived_constants(p)
    assert k["R"].k2 == pytest.approx(0.5 / d2.inductance_h, rel=1e-12)
    assert k["L"].k2 == pytest.approx(0.6303 / 0.0172, rel=1e-12)


def test_totals() -> None:
    p = PAPER_PARAMS
    assert p.total_mass_kg == pytest.approx(16.0, rel=1e-15)
    # J = J_Z + Σ (m_W W² + J_W/2) = 0.35 + 2 (0.5·0.04 + 0.0001)
    assert p.total_yaw_inertia_kgm2 == pytest.approx(0.3902, rel=1e-12)


# ---------------------------------------------------------------------------------------------
# Derived constants against independent oracles
# ---------------------------------------------------------------------------------------------


def newton_euler_matrices(p: RobotParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A, B, C of eq. (4) by Newton–Euler, solved numerically (no code shared with the package).

    Unknowns at an instant: ν̇, ω̇, the ground forces F_R, F_L and the wheel accelerations
    ω̇_wR, ω̇_wL. Equations: chassis m ν̇ = F_R + F_L, J ω̇ = W (F_R − F_L); each wheel
    J_W ω̇_w = τ − r F with the gearbox output τ = η i_G (K_t i − B_m i_G ω_w); rolling
    r ω̇_w = ν̇ ± W ω̇. The armature: L di/dt = u − R i − K_e i_G ω_w.
    """
    sides = (p.right, p.left)
    m, w = p.total_mass_kg, p.half_track_m
    # J from its definition: chassis about the axle midpoint plus each wheel as a point mass
    # at ±W and a disc about a vertical diameter (J_W/2).
    j = p.chassis_yaw_inertia_kgm2 + sum(s.wheel_mass_kg * w**2 + s.wheel_inertia_kgm2 / 2
                                         for s in sides)
    a = np.zeros((4, 4))
    b = np.zeros((4, 2))
    for col in range(4):                       # response to a unit state (A's columns)
        x = np.zeros(4)
        x[col] = 1.0
        lhs = np.zeros((6, 6))                 # unknowns: nudot, omdot, FR, FL, wdR, wdL
        rhs = np.zeros(6)
        lhs[0, [0, 2, 3]] = [m, -1.0, -1.0]
        lhs[1, [1, 2, 3]] = [j, -w, w]
        for k, (s, sign) in enumerate(zip(sides, (1.0, -1.0), strict=True)):
            i_a, w_m = x[2 * k], x[2 * k + 1]
            tau = s.gear_efficiency * s.gear_ratio * (s.torque_constant_nm_per_a * i_a
                                                      - s.viscous_friction_nms * w_m)
            lhs[2 + k, 4 + k] = s.wheel_inertia_kgm2       # J_W ω̇_w + r F = τ
            lhs[2 + k, 2 + k] = s.wheel_radius_m
            rhs[2 + k] = tau
            lhs[4 + k, [0, 1, 4 + k]] = [1.0, sign * w, -s.wheel_radius_m]   # rolling
        sol = np.linalg.solve(lhs, rhs)
        for k, s in enumerate(sides):
            a[2 * k + 1, col] = s.gear_ratio * sol[4 + k]                    # ω̇_m = i_G ω̇_w
            if col == 2 * k:
                a[2 * k, col] = -s.resistance_ohm / s.inductance_h
            if col == 2 * k + 1:
                a[2 * k, col] = -s.ke_vs / s.inductance_h
    for k, s in enumerate(sides):
        b[2 * k, k] = 1.0 / s.inductance_h
    c = np.zeros((2, 4))
    for k, (s, sign) in enumerate(zip(sides, (1.0, -1.0), strict=True)):
        v_per_wm = s.wheel_radius_m / s.gear_ratio      # wheel-centre speed per motor rad/s
        c[0, 2 * k + 1] = v_per_wm / 2
        c[1, 2 * k + 1] = sign * v_per_wm / (2 * w)
    return a, b, c


def closed_form_symmetric(p: RobotParams) -> dict[str, float]:
    """k1 … k9 in closed form for identical sides (derivation in docs/model.md).

    Sum and difference of the two wheels decouple: the forward mode sees the motor-side
    inertia I₊ = (m r² + 2 J_W) / (2 η i_G²), the turning mode I₋ = (J r²/W² + 2 J_W) / (2 η i_G²),
    where the 2×2 mass coupling M = diag(a) + G·diag(d) has eigenvectors (1, 1) and (1, −1).
    Then k4 = K_t (1/I₊ + 1/I₋)/2, k6 = K_t (1/I₋ − 1/I₊)/2, and k5, k7 likewise with B_m.
    """
    d = p.right
    m, w = p.total_mass_kg, p.half_track_m
    j = p.chassis_yaw_inertia_kgm2 + 2 * (d.wheel_mass_kg * w**2 + d.wheel_inertia_kgm2 / 2)
    r, ig, eta, jw = d.wheel_radius_m, d.gear_ratio, d.gear_efficiency, d.wheel_inertia_kgm2
    i_plus = (m * r**2 + 2 * jw) / (2 * eta * ig**2)
    i_minus = (j * r**2 / w**2 + 2 * jw) / (2 * eta * ig**2)
    kt, bm = d.torque_constant_nm_per_a, d.viscous_friction_nms
    return dict(
        k1=d.resistance_ohm / d.inductance_h,
        k2=d.ke_vs / d.inductance_h,
        k3=1.0 / d.inductance_h,
        k4=kt * (1 / i_plus + 1 / i_minus) / 2,
        k5=bm * (1 / i_plus + 1 / i_minus) / 2,
        k6=kt * (1 / i_minus - 1 / i_plus) / 2,
        k7=bm * (1 / i_minus - 1 / i_plus) / 2,
        k8=r / (2 * ig),
        k9=r / (2 * w * ig),
    )


# Nominal values (Table 2; m = 16 kg, J = 0.3902 kg·m²), also quoted in docs/model.md.
NOMINAL_K = dict(k1=43.16279, k2=36.64535, k3=58.13953, k4=77.02226, k5=1.613032,
                 k6=18.54968, k7=0.3884750, k8=0.016875, k9=0.084375)


def test_closed_form_matches_newton_euler_oracle() -> None:
    # The two oracles are independent of each other and of linear_model.
    a, _, _ = newton_euler_matrices(PAPER_PARAMS)
    cf = closed_form_symmetric(PAPER_PARAMS)
    assert a[1, 0] == pytest.approx(cf["k4"], rel=1e-12)
    assert -a[1, 2] == pytest.approx(cf["k6"], rel=1e-12)
    assert -a[1, 1] == pytest.approx(cf["k5"], rel=1e-12)
    assert a[1, 3] == pytest.approx(cf["k7"], rel=1e-12)


def test_derived_constants_nominal_closed_form() -> None:
    k = derived_constants(PAPER_PARAMS)
    cf = closed_form_symmetric(PAPER_PARAMS)
    for side in ("R", "L"):
        for name, value in cf.items():
            # exact algebra on both sides: only floating-point rounding separates them
            assert getattr(k[side], name) == pytest.approx(value, rel=1e-12), (side, name)
            assert getattr(k[side], name) == pytest.approx(NOMINAL_K[name], rel=1e-6)
    # The nominal robot has J = 0.39 < m W² = 0.64 kg·m², so every k is positive.
    assert all(v > 0 for s in ("R", "L") for v in dataclasses.astuple(k[s]))


PERTURBED = PAPER_PARAMS.with_overrides({
    "chassis_mass_kg": 13.0, "chassis_yaw_inertia_kgm2": 0.9, "half_track_m": 0.23,
    "right": {"wheel_radius_m": 0.072, "gear_ratio": 2.3, "gear_efficiency": 0.8,
              "wheel_mass_kg": 0.6, "wheel_inertia_kgm2": 0.00025, "viscous_friction_nms": 0.015,
              "torque_constant_nm_per_a": 0.6, "back_emf_constant_vs": 0.58,
              "inductance_h": 0.019, "resistance_ohm": 0.8},
    "left": {"wheel_radius_m": 0.063, "gear_ratio": 1.8, "gear_efficiency": 0.9,
             "wheel_mass_kg": 0.45, "wheel_inertia_kgm2": 0.00017, "viscous_friction_nms": 0.011,
             "torque_constant_nm_per_a": 0.66, "inductance_h": 0.016, "resistance_ohm": 0.7},
})


@pytest.mark.parametrize("params", [PAPER_PARAMS, PERTURBED], ids=["nominal", "per-side"])
def test_state_matrices_match_newton_euler(params: RobotParams) -> None:
    a, b, c = state_matrices(params)
    a_o, b_o, c_o = newton_euler_matrices(params)
    np.testing.assert_allclose(a, a_o, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(b, b_o, rtol=1e-12)
    np.testing.assert_allclose(c, c_o, rtol=1e-12)
    k = derived_constants(params)
    # the paper's sign pattern of eq. (4)
    assert a[1, 0] == k["R"].k4 and a[1, 1] == -k["R"].k5
    assert a[1, 2] == -k["R"].k6 and a[1, 3] == k["R"].k7
    assert a[3, 2] == k["L"].k4 and a[3, 3] == -k["L"].k5
    assert a[3, 0] == -k["L"].k6 and a[3, 1] == k["L"].k7
    assert c[0, 1] == k["R"].k8 and c[0, 3] == k["L"].k8
    assert c[1, 1] == k["R"].k9 and c[1, 3] == -k["L"].k9


def test_turning_coupling_changes_sign_when_yaw_inertia_exceeds_m_w2() -> None:
    # J > m W² (1.0 > 0.64 kg·m²): a right-side torque now pushes the left wheel forward.
    p = dataclasses.replace(PAPER_PARAMS, chassis_yaw_inertia_kgm2=1.0)
    k = derived_constants(p)["R"]
    assert k.k6 < 0 and k.k7 < 0
    assert k.k4 > 0 and k.k5 > 0


def test_state_space_is_stable_and_named() -> None:
    sys = motor_chassis_ss(PAPER_PARAMS)
    assert np.all(np.linalg.eigvals(sys.A).real < 0)
    assert sys.input_labels == ["u_R", "u_L"]
    assert sys.output_labels == ["nu", "omega"]
