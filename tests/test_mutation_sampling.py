"""``benchmarks/mutation.py``'s sample and score: a seeded uniform sample that does not depend
on the order the mutants were listed in, and the Wilson interval of killed / tested."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parent.parent / "benchmarks" / "mutation.py"
_spec = importlib.util.spec_from_file_location("mutation_benchmark", _PATH)
mutation = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(mutation)

NAMES = [f"ddwmr_twin.sim.loop.x_run__mutmut_{i}" for i in range(1, 301)]


def test_the_same_seed_draws_the_same_sample_whatever_the_listing_order():
    a = mutation.sample_mutants(NAMES, n=50, seed=22)
    b = mutation.sample_mutants(list(reversed(NAMES)) + NAMES[:10], n=50, seed=22)
    assert a == b
    assert len(a) == len(set(a)) == 50 and set(a) <= set(NAMES)
    assert mutation.sample_mutants(NAMES, n=50, seed=23) != a
    assert sorted(mutation.sample_mutants(NAMES[:7], n=50, seed=22)) == sorted(NAMES[:7])


def test_the_sample_is_uniform_over_the_mutants():
    """Over 200 seeds each of 300 mutants is drawn 200 · 50/300 ≈ 33 times; a binomial count
    of mean 33.3 and sd 5.3 stays within 12-58 (±4 sd) for all 300 if the draw is uniform
    (the seeds are fixed, so the check is deterministic)."""
    counts = dict.fromkeys(NAMES, 0)
    for seed in range(200):
        for name in mutation.sample_mutants(NAMES, n=50, seed=seed):
            counts[name] += 1
    assert 12 <= min(counts.values()) and max(counts.values()) <= 58


def test_the_wilson_interval_of_killed_over_tested():
    """Wilson's 95 % interval: 45 of 50 is 0.786-0.957 (the closed form); none tested is
    the whole of [0, 1]."""
    lo, hi = mutation.wilson_interval(45, 50)
    z = 1.959964
    n, p = 50, 0.9
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * ((p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5) / (1 + z * z / n)
    assert (lo, hi) == pytest.approx((centre - half, centre + half), abs=1e-6)
    assert mutation.wilson_interval(0, 0) == (0.0, 1.0)
