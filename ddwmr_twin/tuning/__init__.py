"""Tuning a controller's gains over the plant uncertainty set: the objective over seeded
samples (``objective``), one candidate's study (``evaluate``), the search (``search``,
CMA-ES), its journal (``journal``), and the whole tuning with its held-out validation
(``tune``).

May import: ``studies``, ``sim``, ``controllers`` and below. Never the sinks or the CLI.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "tune": ("tune", "TuneSettings", "TuneResult", "tuning_space"),
    "objective": ("Objective", "OBJECTIVES"),
    "search": ("SearchSettings",),
})
