"""PNG figures with matplotlib: a run's (``run``, like the paper's Fig. 6–11) and a study's
(``study``, Fig. 12–16).

May import: matplotlib, ``sim``, ``studies``, ``io``.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.sinks.plots.run import figure_names as figure_names
    from ddwmr_twin.sinks.plots.run import write_plots as write_plots
    from ddwmr_twin.sinks.plots.study import write_study_plots as write_study_plots

__all__, __getattr__, __dir__ = exports(__name__, {
    "run": ("write_plots", "figure_names"),
    "study": ("write_study_plots",),
})
