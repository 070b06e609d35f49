"""PNG figures of a controller comparison: the run figures with one line per controller
(trajectory, pose, errors, voltages, speeds: :func:`~ddwmr_twin.sinks.plots.run.write_plots`),
the position error of every controller on a log scale, and a chart of the figures per
controller (bars for the nominal runs; with samples, box plots over the stable samples)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ddwmr_twin.sinks.plots.canvas import new_figure, save_png
from ddwmr_twin.sinks.plots.run import write_plots
from ddwmr_twin.studies.compare import ControllerComparison, figure

__all__ = ["write_comparison_plots", "CHART_FIGURES"]

CHART_FIGURES: tuple[tuple[str, str, float], ...] = (
    ("rmse.position_m", "position RMSE [mm]", 1e3),
    ("steady_rmse.position_m", "steady position RMSE [mm]", 1e3),
    ("rmse.theta_rad", "heading RMSE [rad]", 1.0),
    ("electrical_energy_j", "energy ∫u·i dt [J]", 1.0),
    ("voltage_saturation_s", "time in voltage saturation [s]", 1.0),
    ("controller_update_s.mean", "compute per update, mean [µs]", 1e6),
)
"""(dotted key, title, scale) of the panels of the comparison chart."""
_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")






def _error_chart(cmp: ControllerComparison, path: Path) -> Path:
    fig, ax = new_figure(1, 1, (7.5, 4.0))
    a = ax[0, 0]
    for k, r in enumerate(cmp.results()):
        e = np.hypot(r.x_m - r.x_ref_m, r.y_m - r.y_ref_m)
        a.semilogy(r.time_s, np.maximum(e, 1e-7), color=_COLORS[k % len(_COLORS)], lw=1.2,
                   label=r.plant)
    a.set_xlabel("time t [s]")
    a.set_ylabel("position error |p − p_ref| [m]")
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=8)
    a.set_title(f"{cmp.scenario.name}: position error per controller ({cmp.plant})",
                fontsize=10)
    return save_png(fig, path, dpi=110)


def _figures_chart(cmp: ControllerComparison, summary: dict[str, Any], path: Path) -> Path:
    names = list(summary["controllers"])
    labels = cmp.labels()
    fig, axes = new_figure(2, 3, (11.0, 6.2))
    for a, (key, title, scale) in zip(axes.ravel(), CHART_FIGURES, strict=True):
        nominal = [figure(summary["controllers"][n], key) for n in names]
        xs = np.arange(len(names))
        if cmp.samples is not None:
            data = []
            for t in cmp.controllers:
                vals = [figure(o["metrics"], key) for o in cmp.samples[t] if o["stable"]]
                data.append([scale * v for v in vals if v is not None] or [np.nan])
            a.boxplot(data, positions=xs, widths=0.5, showfliers=True)
            a.plot(xs, [np.nan if v is None else scale * v for v in nominal], "D",
                   color="k", ms=4, label="nominal")
        else:
            a.bar(xs, [0.0 if v is None else scale * v for v in nominal],
                  color=[_COLORS[k % len(_COLORS)] for k in range(len(names))])
        a.set_xticks(xs, [labels[t] for t in cmp.controllers], fontsize=8)
        a.set_title(title, fontsize=9)
        a.grid(True, axis="y", alpha=0.3)
    extra = (f", {cmp.spec.samples} samples ±{100 * cmp.spec.spread:g} %"
             if cmp.spec is not None else "")
    fig.suptitle(f"{cmp.scenario.name}: controllers compared on {cmp.plant}{extra}",
                 fontsize=10)
    return save_png(fig, path, dpi=110)


def write_comparison_plots(cmp: ControllerComparison, directory: Path, *,
                           summary: dict[str, Any] | None = None) -> list[Path]:
    """Write the comparison's figures into ``directory`` (made if missing).

    Returns:
        The written paths: the run figures (one line per controller), then
        ``<scenario>_position_error.png`` and ``<scenario>_controllers.png``.

    Raises:
        OutputError: the folder cannot be made or a file cannot be written.
        ValueError: no run to draw (every controller diverged).
    """
    results = cmp.results()
    if not results:
        raise ValueError("no run to draw: every controller diverged")
    directory = Path(directory)
    out = write_plots(results, directory)
    table = summary if summary is not None else cmp.summary()
    out.append(_error_chart(cmp, directory / f"{cmp.scenario.name}_position_error.png"))
    out.append(_figures_chart(cmp, table, directory / f"{cmp.scenario.name}_controllers.png"))
    return out
