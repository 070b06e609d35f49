"""The drive limits' bounds against independent oracles (found by mutation testing of
``controllers/limits.py``, docs/testing.md): the forward, braking and yaw bounds at rest from
the traction with load transfer, the caster and drive-wheel lift, the supply and the caps; a
wheel's own damping in the top speed; partial grants (a0, α0) in ``scale``; ``CapLimits``."""

from __future__ import annotations

import dataclasses
import math

import pytest
from steady_voltage import steady_voltage

from ddwmr_twin.calibration.trials import drawn_robot
from ddwmr_twin.controllers.limits import GRAVITY_M_S2, CapLimits, DriveLimits
from ddwmr_twin.model.params import PAPER_PARAMS, RobotParams

G = GRAVITY_M_S2


def _wheel_load(p: RobotParams, side, a: float) -> float:
    """A drive wheel's normal load at forward acceleration a [N]: the chassis' share with load
    transfer, m_B (g (c − d) + a h) / (2c), plus its own weight."""
    h = 0.5 * (p.right.wheel_radius_m + p.left.wheel_radius_m)
    c, d = p.caster_distance_m, p.com_offset_m
    return p.chassis_mass_kg * (G * (c - d) + a * h) / (2 * c) + side.wheel_mass_kg * G


def _bound_1d(ok, sign: float) -> float:
    """The largest |a| with ok(sign·|a|), by bisection (the oracle: no formula of the code)."""
    lo, hi = 0.0, 1e4
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(sign * mid) else (lo, mid)
    return lo


def _feasible(p: RobotParams, a: float, alpha: float, *, tf: float, vf: float,
              cap: float | None = None, yaw_cap: float | None = None) -> bool:
    """(a, α) at rest within every bound, each checked from its physics."""
    h = 0.5 * (p.right.wheel_radius_m + p.left.wheel_radius_m)
    c, d, w = p.caster_distance_m, p.com_offset_m, p.half_track_m
    m, j = p.total_mass_kg, p.total_yaw_inertia_kgm2
    if cap is not None and abs(a) > cap:
        return False
    if yaw_cap is not None and abs(alpha) > yaw_cap:
        return False
    if d > 0 and a > tf * G * d / h:                 # the caster lifts
        return False
    if a < -tf * G * (c - d) / h:                    # the drive wheels lift
        return False
    mu = p.contact.wheel_friction * tf
    for side, sigma in ((p.right, 1.0), (p.left, -1.0)):
        force = 0.5 * (m * a + sigma * j * alpha / w)
        if abs(force) > mu * _wheel_load(p, side, a):
            return False
    u = steady_voltage(p, a, alpha, 0.0, 0.0)
    return bool(max(abs(u)) <= vf * p.supply_voltage_v)


ROBOTS = {
    "paper": PAPER_PARAMS,
    "no com offset": dataclasses.replace(PAPER_PARAMS, com_offset_m=0.0),
    "drawn, asymmetric": drawn_robot(5, spread=0.3),
    "slippery": PAPER_PARAMS.with_overrides({"contact": {"wheel_friction": 0.15}}),
    # braking lifts the drive wheels before they slide (μ = 8: the unloading wheels keep
    # their grip): the lift bound binds
    "short caster": dataclasses.replace(PAPER_PARAMS, caster_distance_m=0.07).with_overrides(
        {"contact": {"wheel_friction": 8.0}}),
    # the sides carry different loads: each side's traction is its own
    "uneven wheels": PAPER_PARAMS.with_overrides({"right": {"wheel_mass_kg": 0.3},
                                                  "left": {"wheel_mass_kg": 1.5}}),
}


@pytest.mark.parametrize("name", sorted(ROBOTS))
@pytest.mark.parametrize("tf, vf, cap, yaw_cap", [(0.8, 0.9, None, None),
                                                  (0.5, 0.3, None, None),
                                                  (1.0, 0.05, None, None),
                                                  (1.0, 1.0, 0.7, 4.0)])
def test_bounds_at_rest_are_the_largest_feasible_accelerations(name, tf, vf, cap, yaw_cap):
    p = ROBOTS[name]
    lim = DriveLimits(p, traction_fraction=tf, voltage_fraction=vf, accel_max_m_s2=cap,
                      yaw_accel_max_rad_s2=yaw_cap)
    if name == "short caster" and (tf, vf) == (1.0, 1.0):      # the case is what it says
        h = p.right.wheel_radius_m
        lift = G * (p.caster_distance_m - p.com_offset_m) / h
        assert lim.accel_brake_max_m_s2 == pytest.approx(min(lift, cap or math.inf), rel=1e-12)

    def ok(a=0.0, alpha=0.0):
        return _feasible(p, a, alpha, tf=tf, vf=vf, cap=cap, yaw_cap=yaw_cap)

    fwd = _bound_1d(lambda a: ok(a=a), 1.0)
    brake = _bound_1d(lambda a: ok(a=a), -1.0)
    yaw = _bound_1d(lambda al: ok(alpha=al), 1.0)
    # bisection to 1e4·2⁻²⁰⁰: the figures agree to the rounding of the code's closed forms
    assert lim.accel_forward_max_m_s2 == pytest.approx(fwd, rel=1e-9)
    assert lim.accel_brake_max_m_s2 == pytest.approx(brake, rel=1e-9)      # a magnitude
    assert lim.yaw_accel_max_rad_s2 == pytest.approx(yaw, rel=1e-9)
    # and a yaw request on top of a granted forward acceleration gets what the loads leave
    a1 = 0.5 * fwd
    al = lim.scale(0.0, 1e6, 0.0, 0.0, a0=a1) * 1e6
    assert al == pytest.approx(_bound_1d(lambda x: ok(a=a1, alpha=x), 1.0), rel=1e-9)


def test_a_wheels_own_damping_lowers_the_top_speed_to_what_the_supply_holds():
    p = PAPER_PARAMS.with_overrides({"right": {"wheel_damping_nms": 0.02},
                                     "left": {"wheel_damping_nms": 0.01}})
    lim = DriveLimits(p, traction_fraction=0.8, voltage_fraction=0.9)
    top = lim.top_speed_m_s
    assert top < DriveLimits(PAPER_PARAMS, traction_fraction=0.8,
                             voltage_fraction=0.9).top_speed_m_s
    u = steady_voltage(p, 0.0, 0.0, top, 0.0)
    assert max(abs(u)) == pytest.approx(0.9 * p.supply_voltage_v, rel=1e-12)


def test_scale_honours_a_part_already_granted():
    """(a0, α0) already granted: λ brings the total to the bound, from the total's side."""
    p = dataclasses.replace(PAPER_PARAMS, com_offset_m=0.0)
    lim = DriveLimits(p, traction_fraction=1.0, voltage_fraction=1.0, accel_max_m_s2=2.0,
                      yaw_accel_max_rad_s2=3.0)
    big = 1e6
    assert lim.scale(big, 0.0, 0.0, 0.0, a0=0.5) * big == pytest.approx(1.5, rel=1e-12)
    assert lim.scale(-big, 0.0, 0.0, 0.0, a0=0.5) * big == pytest.approx(2.5, rel=1e-12)
    assert lim.scale(0.0, big, 0.0, 0.0, alpha0=1.0) * big == pytest.approx(2.0, rel=1e-12)
    assert lim.scale(0.0, -big, 0.0, 0.0, alpha0=1.0) * big == pytest.approx(4.0, rel=1e-12)
    # a supply-bound grant on top of α0: near the top speed the yaw share of the voltage
    # counts (the oracle: the steady voltage of the total)
    # (on a robot whose sides differ: the yaw share goes to the side it loads)
    for q in (p, ROBOTS["drawn, asymmetric"]):
        free = DriveLimits(q, traction_fraction=1.0, voltage_fraction=1.0)     # no caps
        nu = 0.97 * free.top_speed_m_s
        for al0 in (0.5, -0.5):
            lam = free.scale(big, 0.0, nu, 0.0, alpha0=al0)
            assert 0.0 < lam * big < 0.5 * free.accel_forward_max_m_s2     # the supply binds
            u = steady_voltage(q, lam * big, al0, nu, 0.0)
            assert max(abs(u)) == pytest.approx(q.supply_voltage_v, rel=1e-9)
    # and the traction of the total on each side, with α0 and a request of both, on a robot
    # whose sides carry different loads (no caps: the traction binds)
    q = ROBOTS["uneven wheels"]
    uneven = DriveLimits(q, traction_fraction=1.0, voltage_fraction=1.0)
    for a0, al0 in ((0.3, 0.2), (0.3, -0.4), (-0.5, 0.6)):
        lam = uneven.scale(0.0, big, 0.0, 0.0, a0=a0, alpha0=al0)
        grant = al0 + lam * big
        assert _feasible(q, a0, grant * (1 - 1e-9), tf=1.0, vf=1.0)
        assert not _feasible(q, a0, grant * (1 + 1e-6), tf=1.0, vf=1.0)
        # a forward and a yaw request together: the total stays within, one bound reached
        lam = uneven.scale(big, big / 10, 0.0, 0.0, a0=a0, alpha0=al0)
        total = (a0 + lam * big, al0 + lam * big / 10)
        assert _feasible(q, *(v - 1e-9 * abs(v) for v in total), tf=1.0, vf=1.0)
        assert not _feasible(q, *(v + 1e-6 * abs(v) for v in total), tf=1.0, vf=1.0)


def test_cap_limits_bound_only_by_their_caps():
    none = CapLimits()
    assert none.bound(50.0, -400.0, 3.0, 2.0) == (50.0, -400.0)
    caps = CapLimits(accel_max_m_s2=1.5, yaw_accel_max_rad_s2=6.0)
    assert caps.bound(3.0, 0.0, 0.0, 0.0) == (1.5, 0.0)
    assert caps.bound(-3.0, -12.0, 0.0, 0.0) == (-1.5, -6.0)
    assert caps.bound(1.0, 2.0, 9.0, 9.0) == (1.0, 2.0)          # within: as asked
    assert caps.scale(4.0, 0.0, 0.0, 0.0, a0=0.5) == pytest.approx(0.25)
    assert caps.scale(-4.0, 0.0, 0.0, 0.0, a0=0.5) == pytest.approx(0.5)
    assert caps.scale(0.0, 8.0, 0.0, 0.0, alpha0=2.0) == pytest.approx(0.5)
    assert caps.scale(0.0, -8.0, 0.0, 0.0, alpha0=2.0) == pytest.approx(1.0)
    assert caps.scale(0.0, 8.0, 0.0, 0.0, alpha0=7.0) == 0.0       # over the cap already
    tight_yaw = CapLimits(accel_max_m_s2=1.5, yaw_accel_max_rad_s2=0.5)
    assert tight_yaw.bound(0.2, 0.0, 0.0, 0.0) == (0.2, 0.0)       # the yaw cap: yaw only
    only_a = CapLimits(accel_max_m_s2=1.0)
    assert only_a.bound(2.0, 1e6, 0.0, 0.0) == (1.0, 1e6)
    only_yaw = CapLimits(yaw_accel_max_rad_s2=1.0)
    assert only_yaw.bound(1e6, -2.0, 0.0, 0.0) == (1e6, -1.0)
    assert math.isinf(CapLimits().scale(1.0, 1.0, 0.0, 0.0)) is False
