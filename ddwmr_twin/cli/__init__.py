"""The command line, ``python -m ddwmr_twin``: parsing and dispatch (``main``), the printed
reports (``report``), the study commands (``study``). The only place that knows flag names
and exit codes.

May import: everything. Heavy modules are imported where a command first needs them, so
``--help`` answers at once.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.cli.main import build_parser as build_parser
    from ddwmr_twin.cli.main import entry as entry

__all__, __getattr__, __dir__ = exports(__name__, {"main": ("entry", "build_parser")})
