"""The command line, ``python -m ddwmr_twin``: parsing and dispatch (``main``), the printed
reports (``report``), the study commands (``study``). The only place that knows flag names
and exit codes.

May import: everything. Heavy modules are imported where a command first needs them, so
``--help`` answers at once.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {"main": ("main", "entry", "build_parser")})
