"""Many simulations of one scenario (its parameter uncertainty is
:mod:`ddwmr_twin.model.uncertainty`): the work unit run in a worker (``sample``), the runner
over any executor that survives lost workers (``runner``), the journal of finished runs a
study resumes from (``journal``), its progress on stderr (``progress``) and the figures over
the samples (``summary``); controllers compared on one scenario (``compare``).

May import: ``sim`` and below. Never the sinks or the CLI.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.studies.compare import ControllerComparison as ControllerComparison
    from ddwmr_twin.studies.compare import compare_controllers as compare_controllers
    from ddwmr_twin.studies.journal import Journal as Journal
    from ddwmr_twin.studies.journal import journal_path as journal_path
    from ddwmr_twin.studies.runner import ProcessPool as ProcessPool
    from ddwmr_twin.studies.runner import StudyInterrupted as StudyInterrupted
    from ddwmr_twin.studies.runner import StudyResult as StudyResult
    from ddwmr_twin.studies.runner import process_executor as process_executor
    from ddwmr_twin.studies.runner import run_study as run_study
    from ddwmr_twin.studies.sample import SampleOutcome as SampleOutcome
    from ddwmr_twin.studies.sample import SampleSeries as SampleSeries
    from ddwmr_twin.studies.sample import run_sample as run_sample
    from ddwmr_twin.studies.sample import simulate_sample as simulate_sample
    from ddwmr_twin.studies.sample import spec_for as spec_for
    from ddwmr_twin.studies.summary import envelopes as envelopes
    from ddwmr_twin.studies.summary import summarize as summarize

__all__, __getattr__, __dir__ = exports(__name__, {
    "sample": ("SampleOutcome", "SampleSeries", "run_sample", "simulate_sample", "spec_for"),
    "runner": ("StudyResult", "StudyInterrupted", "ProcessPool", "run_study",
               "process_executor"),
    "journal": ("Journal", "journal_path"),
    "summary": ("summarize", "envelopes"),
    "compare": ("compare_controllers", "ControllerComparison"),
})
