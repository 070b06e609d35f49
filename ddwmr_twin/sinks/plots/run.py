"""Static PNG figures of a run, in the style of the paper's Fig. 6–12 (matplotlib, Agg).

Tracking runs (closed loop): trajectory against the reference in the x–y plane (Fig. 6, 9),
pose against its reference over time, tracking errors e_x, e_y, e_θ (Fig. 7, 10), the control
voltages of the right and left motors (Fig. 8, 11), and ν, ω against the inner-loop
references. Open-loop runs: ν and ω step responses (Fig. 12), the applied voltages and the
travelled path. With two results (``--compare``) every figure overlays both plants.

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas (no display, no
pyplot state) and each file is written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ddwmr_twin.errors import OutputError
from ddwmr_twin.sim.result import SimulationResult
from ddwmr_twin.sinks.plots.canvas import new_figure, save_png

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

__all__ = ["write_plots", "figure_names", "DPI"]

DPI = 120
"""Resolution of the PNG files [dots per inch]."""

_PLANT_COLORS = {"mujoco": "#1f77b4", "analytic": "#ff7f0e"}
_OTHER = ("#9467bd", "#8c564b", "#e377c2")
_REF = "#2ca02c"
_SIDE = (("#d62728", "#1f77b4"), ("#ff9896", "#9ecae1"))  # (right, left) per plant index


def _color(plant: str, k: int) -> str:
    return _PLANT_COLORS.get(plant, _OTHER[k % len(_OTHER)])


def _style(k: int) -> str:
    """Line style of the k-th plant: solid for the first, dashed for the others."""
    return "-" if k == 0 else "--"


def figure_names(results: Sequence[SimulationResult]) -> list[str]:
    """File names :func:`write_plots` writes for ``results`` (``<scenario>_<figure>.png``)."""
    r0 = results[0]
    kinds = (["trajectory", "pose", "tracking_errors", "voltages", "velocities"]
             if r0.mode == "tracking" else ["step_response", "voltages", "trajectory"])
    return [f"{r0.scenario}_{k}.png" for k in kinds]


def _new_figure(rows: int, *, height: float = 2.3, width: float = 7.0) -> tuple[Figure, Any]:
    fig, axes = new_figure(rows, 1, (width, 0.8 + height * rows), sharex=True)
    return fig, axes[:, 0]


def _finish_time_axes(axes: Sequence[Axes]) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time t [s]")


def _label(r: SimulationResult, name: str, multi: bool) -> str:
    return f"{name} ({r.plant})" if multi else name


def _rrmse_title(metrics: dict[str, Any] | None) -> str:
    if not metrics or "rrmse_percent" not in metrics:
        return ""
    r = metrics["rrmse_percent"]
    try:
        plant = metrics.get("plant", "")
        return (f"\nθ RMSE {metrics['rmse']['theta_rad']:.4f} rad; RRMSE X {r['x']:.2f} %, "
                f"Y {r['y']:.2f} %, θ {r['theta']:.2f} %" + (f" ({plant})" if plant else ""))
    except (KeyError, TypeError, ValueError):
        return ""


def _trajectory(results: Sequence[SimulationResult], metrics: dict[str, Any] | None) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    r0 = results[0]
    multi = len(results) > 1
    if r0.mode == "tracking":
        ax.plot(r0.x_ref_m, r0.y_ref_m, color=_REF, lw=2.5, alpha=0.6, label="reference")
    for k, r in enumerate(results):
        ax.plot(r.x_m, r.y_m, _style(k), color=_color(r.plant, k), lw=1.4,
                label=_label(r, "robot", multi))
        ax.plot(r.x_m[0], r.y_m[0], "o", color=_color(r.plant, k), ms=6)
        ax.annotate("start" if k == 0 else "", (r.x_m[0], r.y_m[0]), xytext=(6, -12),
                    textcoords="offset points", fontsize=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    kind = "Trajectory vs reference" if r0.mode == "tracking" else "Travelled path"
    ax.set_title(f"{r0.scenario}: {kind}{_rrmse_title(metrics)}", fontsize=9)
    return fig


def _pose(results: Sequence[SimulationResult]) -> Figure:
    fig, axes = _new_figure(3)
    r0 = results[0]
    multi = len(results) > 1
    for ax, key, ref, name in ((axes[0], "x_m", "x_ref_m", "X [m]"),
                               (axes[1], "y_m", "y_ref_m", "Y [m]"),
                               (axes[2], "theta_rad", "theta_ref_rad", "θ [rad]")):
        ax.plot(r0.time_s, getattr(r0, ref), color=_REF, lw=2.2, alpha=0.6, label="reference")
        for k, r in enumerate(results):
            ax.plot(r.time_s, getattr(r, key), _style(k), color=_color(r.plant, k), lw=1.2,
                    label=_label(r, "robot", multi))
        ax.set_ylabel(name)
    _finish_time_axes(axes)
    fig.suptitle(f"{r0.scenario}: pose vs reference", fontsize=10)
    return fig


def _errors(results: Sequence[SimulationResult]) -> Figure:
    fig, axes = _new_figure(3)
    multi = len(results) > 1
    for k, r in enumerate(results):
        e = (r.x_ref_m - r.x_m, r.y_ref_m - r.y_m, r.theta_ref_rad - r.theta_rad)
        for ax, ek, name in zip(axes, e, ("e_x", "e_y", "e_θ"), strict=True):
            ax.plot(r.time_s, ek, _style(k), color=_color(r.plant, k), lw=1.2,
                    label=_label(r, name, multi))
    for ax, name in zip(axes, ("e_x = X_ref − X [m]", "e_y = Y_ref − Y [m]",
                               "e_θ = θ_ref − θ [rad]"), strict=True):
        ax.set_ylabel(name, fontsize=8)
        ax.axhline(0.0, color="k", lw=0.6, alpha=0.5)
    _finish_time_axes(axes)
    fig.suptitle(f"{results[0].scenario}: position and orientation tracking errors",
                 fontsize=10)
    return fig


def _voltages(results: Sequence[SimulationResult]) -> Figure:
    fig, axes = _new_figure(2)
    multi = len(results) > 1
    for k, r in enumerate(results):
        for j, (ax, side) in enumerate(zip(axes, ("right", "left"), strict=True)):
            ax.plot(r.time_s, r.voltage_v[:, j], _style(k), color=_SIDE[min(k, 1)][j], lw=1.2,
                    label=_label(r, f"u_{side[0].upper()}", multi))
    axes[0].set_ylabel("right motor u_aR [V]")
    axes[1].set_ylabel("left motor u_aL [V]")
    _finish_time_axes(axes)
    fig.suptitle(f"{results[0].scenario}: control voltages", fontsize=10)
    return fig


def _velocities(results: Sequence[SimulationResult], *, step: bool) -> Figure:
    fig, axes = _new_figure(2)
    multi = len(results) > 1
    for k, r in enumerate(results):
        c = _color(r.plant, k)
        axes[0].plot(r.time_s, r.nu_m_s, _style(k), color=c, lw=1.2, label=_label(r, "ν", multi))
        axes[1].plot(r.time_s, r.omega_rad_s, _style(k), color=c, lw=1.2,
                     label=_label(r, "ω", multi))
        if not step:
            axes[0].plot(r.time_s, r.nu_ref_m_s, ":", color=_REF, lw=1.6,
                         label=_label(r, "ν_ref (outer loop)", multi))
            axes[1].plot(r.time_s, r.omega_ref_rad_s, ":", color=_REF, lw=1.6,
                         label=_label(r, "ω_ref (outer loop)", multi))
    axes[0].set_ylabel("forward speed ν [m/s]")
    axes[1].set_ylabel("yaw rate ω [rad/s]")
    _finish_time_axes(axes)
    r0 = results[0]
    if step:
        u = r0.voltage_v[0]
        title = (f"{r0.scenario}: open-loop step response (u_R = {u[0]:g} V, "
                 f"u_L = {u[1]:g} V)")
    else:
        title = f"{r0.scenario}: speeds vs inner-loop references"
    fig.suptitle(title, fontsize=10)
    return fig


def _save(fig: Figure, target: Path) -> Path:
    return save_png(fig, target, dpi=DPI)


def write_plots(results: Sequence[SimulationResult], directory: Path,
                metrics: dict[str, Any] | None = None) -> list[Path]:
    """Write the figures of ``results`` as PNG files into ``directory``.

    Args:
        results: one result, or several plants of the same scenario (overlaid).
        directory: output folder; created (with parents) if missing.
        metrics: the run's metrics (the trajectory title quotes the RRMSE), optional.

    Returns:
        The written paths, in the order of :func:`figure_names`.

    Raises:
        OutputError: the folder cannot be made or a file cannot be written.
    """
    results = list(results)
    if not results:
        raise ValueError("write_plots needs at least one result")
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"plots folder {str(directory)!r} cannot be made: {exc}") from None
    r0 = results[0]
    if r0.mode == "tracking":
        figs = [_trajectory(results, metrics), _pose(results), _errors(results),
                _voltages(results), _velocities(results, step=False)]
    else:
        figs = [_velocities(results, step=True), _voltages(results),
                _trajectory(results, metrics)]
    out: list[Path] = []
    for fig, name in zip(figs, figure_names(results), strict=True):
        out.append(_save(fig, directory / name))
    return out
