"""The one decimation of the package (``sim.result.capture_indices``): every stride-th sample
plus the last, down to a run of one sample; a run of none refused.

Gap found by the sampled mutation run of ``sim`` (docs/testing.md): a one-sample run
refused."""

from __future__ import annotations

import numpy as np
import pytest

from ddwmr_twin.sim.result import capture_indices


@pytest.mark.parametrize(("n", "expected"), [(1, [0]), (2, [0, 1]), (11, [0, 10]),
                                             (12, [0, 10, 11]), (21, [0, 10, 20])])
def test_every_stride_th_sample_plus_the_last_down_to_a_single_sample(n, expected):
    """At 500 Hz kept at 50 Hz the stride is 10 samples."""
    np.testing.assert_array_equal(capture_indices(n, 500.0, 50.0), expected)


def test_a_run_of_no_samples_is_refused():
    with pytest.raises(ValueError, match="at least one sample"):
        capture_indices(0, 500.0, 50.0)
