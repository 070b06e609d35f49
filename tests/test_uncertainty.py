"""Parameter uncertainty: the [uncertainty] schema, the samplers and the sampled parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ddwmr_twin.errors import ParameterError, ScenarioError
from ddwmr_twin.model.params import PAPER_PARAMS
from ddwmr_twin.model.uncertainty import (
    DEFAULT_SPEC,
    DRIVE_PARAMETERS,
    UncertaintySpec,
    apply_factors,
    parse_table,
)
from ddwmr_twin.sim.scenario import scenario_from_dict

BASE = {"mode": "tracking", "duration_s": 1.0, "reference": {"type": "circle"},
        "plant": {"type": "analytic"}}


def test_defaults_are_the_papers_study():
    s = parse_table({})
    assert s == DEFAULT_SPEC
    assert s.spread == 0.10 and s.distribution == "uniform" and s.sampler == "random"
    assert s.parameters == DRIVE_PARAMETERS and s.dimensions == 16
    assert s.dimension_names[0] == "right.wheel_radius_m"
    assert s.dimension_names[8] == "left.wheel_radius_m"


def test_scenario_file_table_is_parsed():
    sc = scenario_from_dict({**BASE, "uncertainty": {
        "spread": 0.05, "distribution": "normal", "sampler": "lhs", "samples": 20, "seed": 3,
        "parameters": ["K_t", "resistance_ohm", "K_t"], "chassis": True, "payload_kg": 2.0,
        "max_final_error_m": 0.05}})
    s = sc.extra["uncertainty"]
    assert isinstance(s, UncertaintySpec)
    assert s.parameters == ("resistance_ohm", "torque_constant_nm_per_a")  # canonical, unique
    assert s.dimension_names == ("right.resistance_ohm", "right.torque_constant_nm_per_a",
                                 "left.resistance_ohm", "left.torque_constant_nm_per_a",
                                 "chassis_mass_kg", "chassis_yaw_inertia_kgm2", "payload_kg")


@pytest.mark.parametrize("table, word", [
    ({"spred": 0.1}, "unknown key 'uncertainty.spred'; accepted: spread"),
    ({"spread": math.nan}, "uncertainty.spread must be finite"),
    ({"spread": math.inf}, "uncertainty.spread must be finite"),
    ({"spread": -0.1}, "uncertainty.spread"),
    ({"spread": 1.0}, "must be below 1"),
    ({"spread": "10%"}, "uncertainty.spread must be a number"),
    ({"spread": True}, "uncertainty.spread must be a number"),
    ({"distribution": "cauchy"}, "uncertainty.distribution 'cauchy' is unknown; accepted: "
                                 "uniform, normal"),
    ({"sampler": "sobol"}, "uncertainty.sampler 'sobol' is unknown"),
    ({"samples": 0}, "uncertainty.samples"),
    ({"samples": 2.5}, "uncertainty.samples must be a whole number"),
    ({"seed": -1}, "uncertainty.seed"),
    ({"parameters": "K_t"}, "uncertainty.parameters must be a list"),
    ({"parameters": ["gear_ratio"]}, "uncertainty.parameters[0] 'gear_ratio' is unknown"),
    ({"parameters": []}, "nothing varies"),
    ({"chassis": 1}, "uncertainty.chassis must be true or false"),
    ({"payload_kg": math.inf}, "uncertainty.payload_kg must be finite"),
    ({"max_final_error_m": 0.0}, "uncertainty.max_final_error_m"),
    ([1, 2], "[uncertainty] must be a table"),
])
def test_bad_tables_are_refused_naming_the_key(table, word):
    with pytest.raises(ScenarioError) as info:
        parse_table(table)
    assert word in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_table_in_a_scenario_names_the_key():
    with pytest.raises(ScenarioError, match=r"uncertainty\.spread"):
        scenario_from_dict({**BASE, "uncertainty": {"spread": math.nan}})


@pytest.mark.parametrize("sampler", ["random", "lhs"])
@pytest.mark.parametrize("distribution", ["uniform", "normal"])
def test_factors_stay_within_the_spread(sampler, distribution):
    s = UncertaintySpec(spread=0.1, sampler=sampler, distribution=distribution, samples=200,
                        seed=5)
    g = np.array([s.deviates(k) for k in range(200)])
    assert g.shape == (200, 16)
    assert np.all(g >= -1.0) and np.all(g <= 1.0)
    f = np.array([list(s.factors(k).values()) for k in range(200)])
    assert np.all(f >= 0.9 - 1e-12) and np.all(f <= 1.1 + 1e-12)
    if distribution == "normal":  # σ = s/2 truncated at ±2σ: std of g ≈ 0.44 (vs 0.58 uniform)
        assert 0.38 < g.std() < 0.50
    else:
        assert 0.52 < g.std() < 0.63


def test_random_sample_depends_on_seed_and_k_only():
    a = UncertaintySpec(samples=10, seed=7)
    b = UncertaintySpec(samples=1000, seed=7)
    for k in (0, 3, 9):
        assert np.array_equal(a.unit_sample(k), b.unit_sample(k))
        expect = np.random.default_rng(np.random.SeedSequence([7, k])).random(16)
        assert np.array_equal(a.unit_sample(k), expect)
    assert not np.array_equal(a.unit_sample(0), UncertaintySpec(seed=8).unit_sample(0))
    # order of evaluation does not matter
    fwd = [a.unit_sample(k) for k in range(10)]
    back = [a.unit_sample(k) for k in reversed(range(10))][::-1]
    assert all(np.array_equal(x, y) for x, y in zip(fwd, back, strict=True))


def test_latin_hypercube_is_stratified_and_reproducible():
    n = 12
    s = UncertaintySpec(sampler="lhs", samples=n, seed=2)
    u = np.array([s.unit_sample(k) for k in range(n)])
    for j in range(s.dimensions):  # one point in each of the n strata of every dimension
        assert sorted(np.floor(u[:, j] * n).astype(int)) == list(range(n))
    again = UncertaintySpec(sampler="lhs", samples=n, seed=2)
    assert np.array_equal(u[5], again.unit_sample(5))
    with pytest.raises(ScenarioError, match="sample index"):
        s.unit_sample(n)


def test_sample_params_change_only_the_plant_fields():
    s = UncertaintySpec(spread=0.1, seed=1)
    p = s.sample_params(PAPER_PARAMS, 0)
    f = s.factors(0)
    for side in ("right", "left"):
        d, d0 = p.side(side), PAPER_PARAMS.side(side)
        for name in DRIVE_PARAMETERS:
            assert getattr(d, name) == pytest.approx(getattr(d0, name) * f[f"{side}.{name}"])
        assert d.gear_ratio == d0.gear_ratio
        assert d.back_emf_constant_vs is None  # K_e follows K_t: one motor constant
        assert d.ke_vs == d.torque_constant_nm_per_a
    assert p.chassis_mass_kg == PAPER_PARAMS.chassis_mass_kg
    assert p.right != p.left  # independent per side


def test_efficiency_is_clipped_at_one_and_explicit_ke_follows_kt():
    f = {"right.gear_efficiency": 1.3, "right.torque_constant_nm_per_a": 1.2}
    base = PAPER_PARAMS.with_overrides({"right": {"back_emf_constant_vs": 0.5}})
    p = apply_factors(base, f)
    assert p.right.gear_efficiency == 1.0
    assert p.right.back_emf_constant_vs == pytest.approx(0.6)
    assert p.left == base.left


def test_chassis_and_payload():
    s = UncertaintySpec(parameters=(), chassis=True, payload_kg=4.0, seed=3)
    f = s.factors(0)
    p = s.sample_params(PAPER_PARAMS, 0)
    m_p = f["payload_kg"]
    assert 0.0 <= m_p <= 4.0
    assert p.chassis_mass_kg == pytest.approx(15.0 * f["chassis_mass_kg"] + m_p)
    assert p.chassis_yaw_inertia_kgm2 == pytest.approx(
        0.35 * f["chassis_yaw_inertia_kgm2"] + m_p * PAPER_PARAMS.com_offset_m**2)
    assert p.right == PAPER_PARAMS.right


def test_unphysical_sample_names_the_sample():
    base = PAPER_PARAMS.with_overrides({"caster_radius_m": 0.06})
    s = UncertaintySpec(spread=0.5, parameters=("wheel_radius_m",), samples=50, seed=0)
    with pytest.raises(ParameterError, match=r"sample \d+: .*caster_radius_m"):
        for k in range(50):
            s.sample_params(base, k)


def test_overrides_ignore_none():
    s = DEFAULT_SPEC.with_overrides(spread=None, seed=4, samples=None)
    assert s.seed == 4 and s.spread == 0.1 and s.samples == 100
