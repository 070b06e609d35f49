"""Tuning a controller's gains over the plant uncertainty set: the objective over seeded
samples (``objective``), one candidate's study (``evaluate``), the search (``search``,
CMA-ES), its journal (``journal``), and the whole tuning with its held-out validation
(``tune``).

May import: ``studies``, ``sim``, ``controllers`` and below. Never the sinks or the CLI.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.tuning.objective import OBJECTIVES as OBJECTIVES
    from ddwmr_twin.tuning.objective import Objective as Objective
    from ddwmr_twin.tuning.search import SearchSettings as SearchSettings
    from ddwmr_twin.tuning.tune import TuneResult as TuneResult
    from ddwmr_twin.tuning.tune import TuneSettings as TuneSettings
    from ddwmr_twin.tuning.tune import tuning_space as tuning_space

__all__, __getattr__, __dir__ = exports(__name__, {
    "tune": ("TuneSettings", "TuneResult", "tuning_space"),
    "objective": ("Objective", "OBJECTIVES"),
    "search": ("SearchSettings",),
})
