"""The command line's display of the twin's warnings: each :class:`~ddwmr_twin.errors.TwinWarning`
as its one line on stderr (the message, which names the twin, e.g. ``ddwmr-twin: the DC-motor
plugin is unavailable (…); using the Python actuator layer ('python') instead``); any other
warning as Python shows it."""

from __future__ import annotations

import sys
import warnings

__all__ = ["install"]


def install() -> None:
    """Show the twin's warnings as one line each from now on (in this process)."""
    from ddwmr_twin.errors import TwinWarning

    shown = warnings.showwarning
    if getattr(shown, "_ddwmr_one_line", False):
        return

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        if isinstance(category, type) and issubclass(category, TwinWarning):
            text = " ".join(str(message).split())
            if not text.startswith("ddwmr-twin"):
                text = f"ddwmr-twin: warning: {text}"
            try:
                print(text, file=sys.stderr if file is None else file)
            except (OSError, ValueError):   # stderr closed: nothing to say it on
                pass
            return
        shown(message, category, filename, lineno, file, line)

    show._ddwmr_one_line = True  # type: ignore[attr-defined]
    warnings.showwarning = show
