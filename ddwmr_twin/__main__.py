"""``python -m ddwmr_twin``: the command line (see :mod:`ddwmr_twin.cli.main`)."""

from ddwmr_twin.cli.main import entry

entry()
