"""Many simulations of one scenario: parameter uncertainty (``uncertainty``), the work unit
run in a worker (``sample``), the runner over any executor (``runner``) and the figures over
the samples (``summary``); controllers compared on one scenario (``compare``).

May import: ``sim`` and below. Never the sinks or the CLI.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "uncertainty": ("UncertaintySpec", "apply_factors"),
    "sample": ("SampleOutcome", "SampleSeries", "run_sample", "simulate_sample", "spec_for"),
    "runner": ("StudyResult", "run_study", "process_executor"),
    "summary": ("summarize", "envelopes"),
    "compare": ("compare_controllers", "ControllerComparison"),
})
