"""The paper's robot gives the same results as the stored summary, to the bit.

``tests/data/paper_robot_summary.json`` was produced by ``python tests/paper_summary.py
--write`` on the code before the general MJCF front end (issue 19): the circle with
``--compare``, the eight and the open-loop step through the command line, every metric as
``float.hex`` and each run's whole robot log as a SHA-256. Only a change meant to alter the
physics (a new default timestep, a new integration of the motor current…) may regenerate it,
and that change says so in its commit. (Issue 21 rewrote it to add the keys it introduced,
``max_tracking_error_m``, ``verdict`` and ``warnings``: every value stored before and every
log digest compared equal, bit for bit, before the rewrite.)

Which library versions: the file records the mujoco, numpy, scipy and python-control it was
made with (mujoco 4.2.0 at first). Bit-for-bit equality holds only under those versions: a
new MuJoCo may legitimately reorder floating-point work (its solver, its contact code), and
a new numpy/scipy/python-control may change the last bits of the controller's gains. Under
other versions the test therefore does not pretend to compare bits and does not pass
silently either: it compares every metric to a relative 1e-4 (the docs print 3 significant
figures, so a change within this cannot alter a documented figure; a real change of the
physics is far larger), skips the log digests, and emits a warning naming the version
difference, so the run's summary says what was and was not checked. Regenerate the file
under the new versions once that check passes.
"""

from __future__ import annotations

import json
import math
import warnings

import pytest
from paper_summary import STORE, summary

_REL_OTHER_VERSIONS = 1e-4


@pytest.fixture(scope="module")
def stored_and_now():
    return json.loads(STORE.read_text()), summary()


def _close(a, b, path: str) -> list[str]:
    """Differences between two exact summaries beyond the cross-version tolerance."""
    if isinstance(a, dict) and isinstance(b, dict):
        if a.keys() != b.keys():
            return [f"{path}: keys {sorted(a)} != {sorted(b)}"]
        return [d for k in a for d in _close(a[k], b[k], f"{path}.{k}")]
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in _close(x, y, f"{path}[{i}]")]
    if isinstance(a, str) and isinstance(b, str) and a.startswith(("0x", "-0x")):
        x, y = float.fromhex(a), float.fromhex(b)
        if math.isclose(x, y, rel_tol=_REL_OTHER_VERSIONS, abs_tol=1e-12):
            return []
        return [f"{path}: stored {x!r}, now {y!r}"]
    return [] if a == b else [f"{path}: stored {a!r}, now {b!r}"]


def test_paper_robot_is_unchanged_to_the_bit(stored_and_now):
    stored, now = stored_and_now
    assert set(stored["cases"]) == set(now["cases"])
    if stored["versions"] == now["versions"]:
        for name, case in stored["cases"].items():
            assert now["cases"][name]["metrics"] == case["metrics"], \
                f"{name}: the metrics changed (bit for bit, same library versions)"
            assert now["cases"][name]["log_sha256"] == case["log_sha256"], \
                f"{name}: the run's samples changed (log digest, same library versions)"
        return
    diff = {k: (v, now["versions"][k]) for k, v in stored["versions"].items()
            if now["versions"][k] != v}
    said = ", ".join(f"{k} {a} (stored) vs {b} (installed)" for k, (a, b) in diff.items())
    warnings.warn(f"paper-robot summary stored under other library versions ({said}): "
                  f"compared to a relative {_REL_OTHER_VERSIONS:g}, not bit for bit; "
                  "regenerate with python tests/paper_summary.py --write", stacklevel=1)
    problems = _close(stored["cases"], now["cases"] | {
        n: {**c, "log_sha256": stored["cases"][n]["log_sha256"]}
        for n, c in now["cases"].items()}, "cases")
    assert not problems, (f"under {said}: " + "; ".join(problems[:5]))
