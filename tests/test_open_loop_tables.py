"""The ``[open_loop]`` table's refusals: segments and an excitation both given, a segment that
does not end after the one before, an excitation band that is not two frequencies. Each a
ScenarioError naming the key and what is accepted.

Gaps found by the sampled mutation run of ``sim`` (docs/testing.md)."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from ddwmr_twin.errors import ScenarioError
from ddwmr_twin.sim.scenario import scenario_from_dict

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"


def _table(name: str) -> dict:
    return tomllib.loads((SCENARIOS / f"{name}.toml").read_text())


def test_segments_and_an_excitation_together_are_refused_naming_both():
    data = _table("step")
    data["open_loop"]["excitation"] = _table("excitation")["open_loop"]["excitation"]
    with pytest.raises(ScenarioError, match=r"either segments or an \[open_loop\.excitation\]"):
        scenario_from_dict(data)


def test_a_segment_ending_where_the_one_before_ends_is_refused():
    """Segments end strictly later one after the other: a second segment with the first's
    ``until_s`` (a segment of zero length) names ``segments[1].until_s``."""
    data = _table("step")
    data["open_loop"]["segments"] = [{"until_s": 1.0, "voltage_v": [1.0, 0.0]},
                                     {"until_s": 1.0, "voltage_v": [0.0, 1.0]},
                                     {"until_s": 3.0, "voltage_v": [0.0, 0.0]}]
    with pytest.raises(ScenarioError, match=r"segments\[1\]\.until_s"):
        scenario_from_dict(data)
    data["open_loop"]["segments"][1]["until_s"] = 1.5
    sc = scenario_from_dict(data)
    assert sc.voltage_profile is not None


@pytest.mark.parametrize("band", [[0.1, 5.0, 20.0], [0.1]])
def test_an_excitation_band_of_other_than_two_frequencies_is_refused(band):
    data = _table("excitation")
    data["open_loop"]["excitation"]["band_hz"] = band
    with pytest.raises(ScenarioError, match=r"band_hz"):
        scenario_from_dict(data)
