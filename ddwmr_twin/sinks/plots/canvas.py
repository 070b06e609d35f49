"""What every PNG figure shares: a headless matplotlib figure and its atomic PNG write."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ddwmr_twin.errors import OutputError
from ddwmr_twin.io.outputs import atomic_path

__all__ = ["new_figure", "save_png"]


def new_figure(rows: int, cols: int, size: tuple[float, float], **subplots: Any) -> Any:
    """A figure of ``size`` [in] with a grid of ``rows`` × ``cols`` axes (Agg canvas, no
    display); returns (figure, axes array of shape (rows, cols))."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # lazy: matplotlib on use
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, cols, squeeze=False, **subplots)


def save_png(fig: Any, path: Path, *, dpi: int) -> Path:
    """Write ``fig`` as PNG to ``path`` atomically (the usual file mode); OutputError on
    failure."""
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
    except OSError as exc:
        raise OutputError(f"plot {str(path)!r} cannot be written: {exc}") from None
    return path
