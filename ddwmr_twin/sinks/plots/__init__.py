"""PNG figures with matplotlib: a run's (``run``, like the paper's Fig. 6–11) and a study's
(``study``, Fig. 12–16).

May import: matplotlib, ``sim``, ``studies``, ``io``.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "run": ("write_plots", "figure_names"),
    "study": ("write_study_plots",),
})
