"""Helpers for tests that compare study summaries."""

from __future__ import annotations

import json


def without_wall_clock(summary: dict) -> dict:
    """A study summary without its wall-clock figures (study and per-sample wall time, the
    worker count): everything else must be reproducible, bit for bit."""
    s = json.loads(json.dumps(summary))
    s.pop("wall_time_s")
    s.pop("workers")
    for row in s["per_sample"]:
        row.pop("wall_time_s")
    return s
