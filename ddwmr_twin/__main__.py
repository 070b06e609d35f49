"""``python -m ddwmr_twin``: the command line (see :mod:`ddwmr_twin.cli`)."""

from ddwmr_twin.cli import entry

entry()
