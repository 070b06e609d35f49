"""The sensor settings' one-line description and bounds: the encoder's speed window said only
when there is one (more than one period), a pose noise beyond 1 m refused naming its key.

Gaps found by the sampled mutation run of ``sim`` (docs/testing.md)."""

from __future__ import annotations

import dataclasses

import pytest

from ddwmr_twin.errors import ParameterError
from ddwmr_twin.sim.sensors import EncoderConfig, PoseSensorConfig, SensorConfig


def test_the_description_names_a_speed_window_only_when_there_is_one():
    realistic = SensorConfig.preset("realistic")
    for periods in (1, 4):
        enc = dataclasses.replace(EncoderConfig(), window_periods=periods)
        text = dataclasses.replace(realistic, encoder=enc).describe()
        assert ("speed window" in text) == (periods > 1), text
        assert (f"{periods}-period speed window" in text) == (periods > 1), text


@pytest.mark.parametrize("sigma_m", [1.5, -0.01])
def test_a_pose_noise_outside_0_to_1_m_is_refused_naming_its_key(sigma_m):
    refusal = r"sensors\.pose\.sigma_position_m = .* is outside \[0, 1\]"
    with pytest.raises(ParameterError, match=refusal):
        PoseSensorConfig(sigma_position_m=sigma_m)
    assert PoseSensorConfig(sigma_position_m=1.0).sigma_position_m == 1.0
