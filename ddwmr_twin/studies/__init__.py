"""Many simulations of one scenario: parameter uncertainty (``uncertainty``), the work unit
run in a worker (``sample``), the runner over any executor that survives lost workers
(``runner``), the journal of finished runs a study resumes from (``journal``), its progress
on stderr (``progress``) and the figures over the samples (``summary``); controllers compared
on one scenario (``compare``).

May import: ``sim`` and below. Never the sinks or the CLI.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "uncertainty": ("UncertaintySpec", "apply_factors"),
    "sample": ("SampleOutcome", "SampleSeries", "run_sample", "simulate_sample", "spec_for"),
    "runner": ("StudyResult", "StudyInterrupted", "ProcessPool", "run_study",
               "process_executor"),
    "journal": ("Journal", "journal_path"),
    "summary": ("summarize", "envelopes"),
    "compare": ("compare_controllers", "ControllerComparison"),
})
