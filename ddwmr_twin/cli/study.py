"""The study commands of the CLI: ``--samples N`` runs a Monte Carlo study (journaled,
``--resume`` continues it), ``--sample K`` replays sample K alone (with its recording, plots
and JSON)."""

from __future__ import annotations

import argparse
import contextlib
import shlex
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from ddwmr_twin.cli.report import announce, announce_figures, print_summary_table
from ddwmr_twin.errors import OutputError, ScenarioError, StudyError
from ddwmr_twin.io.format import format_number
from ddwmr_twin.io.json_out import write_json
from ddwmr_twin.io.outputs import check_output_file
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.metrics import scenario_metrics
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.sinks.plots.run import write_plots
from ddwmr_twin.sinks.plots.study import write_study_plots
from ddwmr_twin.sinks.rerun.record import record_results
from ddwmr_twin.sinks.rerun.study import record_study
from ddwmr_twin.studies.journal import Journal, journal_path
from ddwmr_twin.studies.runner import StudyInterrupted, process_executor, run_study
from ddwmr_twin.studies.sample import (
    AXES,
    DEFAULT_SERIES_RATE_HZ,
    OPEN_LOOP_SERIES_RATE_HZ,
    is_stable,
    simulate_sample,
    spec_for,
)

__all__ = ["cli_study"]


def cli_spec(args: argparse.Namespace, scenario: Scenario) -> UncertaintySpec:
    """The scenario's uncertainty with the command line's ``--spread``, ``--distribution``,
    ``--sampler``, ``--samples``, ``--seed`` over it (``None``: the scenario's); a bad value
    is named by its option (``study``, ``compare-controllers``, ``tune``)."""
    base = spec_for(scenario)
    try:
        return base.with_overrides(spread=args.spread, distribution=args.distribution,
                                   sampler=args.sampler, samples=args.samples, seed=args.seed)
    except ScenarioError as exc:
        msg = str(exc)
        for key in ("spread", "distribution", "sampler", "samples", "seed"):
            msg = msg.replace(f"uncertainty.{key}", f"--{key}")
        raise ScenarioError(msg) from None


def _pct(v: Any) -> str:
    return format_number(v, 2, fixed=True)


def _p(v: float) -> str:
    """A p-value for people (permutation p-values have a floor of 1e-4)."""
    return "< 0.001" if v < 1e-3 else f"{v:.3f}"


def _sensitivity_lines(s: dict[str, Any]) -> list[str]:
    sens = s.get("sensitivity") or {}
    labels = {"x": "RRMSE X", "y": "RRMSE Y", "theta": "RRMSE theta", "v_peak": "peak v",
              "omega_peak": "peak omega"}
    held = [r for r in sens.values() if not r.get("ranked")]
    if held and len(held) == len(sens):
        return [f"  sensitivity: {held[0].get('note', 'held back')}"]
    lines = ["  sensitivity (Spearman rho, permutation p, Bonferroni-adjusted over "
             f"{next(iter(sens.values()))['parameters']} parameters):"]
    for key, r in sens.items():
        rows = r.get("rows") or []
        sig = [d for d in rows if d["significant"]]
        if not r.get("ranked"):
            text = r.get("note", "held back")
        elif sig:
            text = ", ".join(f"{d['parameter']} ({d['rho']:+.2f}, p_adj {_p(d['p_adjusted'])})"
                             for d in sig[:3])
        elif rows:
            d = rows[0]
            text = (f"no parameter significant (strongest {d['parameter']} {d['rho']:+.2f}, "
                    f"p_adj {_p(d['p_adjusted'])})")
        else:
            text = r.get("note", "none")
        lines.append(f"    {labels.get(key, key):<12} {text}")
    return lines


def _print_study(s: dict[str, Any]) -> None:
    wk = f", {s['workers']} worker{'s' if s['workers'] != 1 else ''}" if s.get("workers") else ""
    print(f"Monte Carlo study: scenario {s['scenario']}, plant {s['plant']}, {s['samples']} "
          f"samples ({s['distribution']} ±{100 * s['spread']:g} %, {s['sampler']} sampler, "
          f"seed {s['seed']}){wk}: {s['wall_time_s']:.1f} s")
    nst = round(s["stable_fraction"] * s["samples"]) if s["stable_fraction"] is not None else 0
    crit = (f"no divergence, final position error <= {s['max_final_error_m']:g} m, never "
            "beyond max_tracking_error_m after the settling time"
            if s["mode"] == "tracking" else "no divergence")
    print(f"  {nst}/{s['samples']} stable ({crit})")
    if s["unstable_samples"]:
        print(f"  unstable samples: {', '.join(map(str, s['unstable_samples'][:20]))}")
    paper = s.get("paper") or {}
    if "rrmse_percent" in s:
        pr = paper.get("rrmse_percent")
        head = f"  {'RRMSE [%]':<10}{'nominal':>9}{'min':>9}{'median':>9}{'p95':>9}{'max':>9}"
        print(head + (f"{'paper':>9}" if pr else ""))
        for a, label in zip(AXES, ("X", "Y", "theta"), strict=True):
            r = s["rrmse_percent"][a]
            line = f"  {label:<10}" + "".join(f"{_pct(r[k]):>9}" for k in
                                             ("nominal", "min", "median", "p95", "max"))
            print(line + (f"{pr[a]:>9.2f}" if pr else ""))
        if pr:
            print(f"  paper column: its nominal for {paper['setup']}, the set-up this study ran")
    if "step_response" in s:
        sr = s["step_response"]
        print(f"  step {s['step_voltage_v']:g} V, per volt: {'nominal':>9}{'min':>9}{'max':>9}")
        for key, unit in (("v_peak", "m/s"), ("v_final", "m/s"), ("omega_peak", "rad/s"),
                          ("omega_final", "rad/s")):
            r = sr[key]
            vals = "".join("      n/a" if r[k] is None else f"{r[k]:>9.4f}"
                           for k in ("nominal", "min", "max"))
            print(f"  {key + ' [' + unit + ']':<26}{vals}")
        ps = paper.get("step_response")
        if ps:
            print(f"  paper Fig. 12: v {ps['v']['nominal']} in [{ps['v']['min']}, "
                  f"{ps['v']['max']}] m/s, omega {ps['omega']['nominal']} in "
                  f"[{ps['omega']['min']}, {ps['omega']['max']}] rad/s")
    if s.get("worst_sample") is not None:
        k = s["worst_sample"]
        row = s["per_sample"][k] if "per_sample" in s else {}
        replay = f"replay it with --sample {k} --samples {s['samples']}"
        if row.get("diverged"):
            print(f"  worst sample: {k} (diverged); {replay}")
        elif "rrmse_percent" in row:
            r = row["rrmse_percent"]
            print(f"  worst sample: {k} (largest RRMSE X + Y + theta: X {r['x']:.2f}, "
                  f"Y {r['y']:.2f}, theta {r['theta']:.2f} %); {replay}")
        elif "step_response" in row and "step_response" in s:
            r, nom = row["step_response"], s["step_response"]
            dv = 100.0 * (r["v_peak"] / nom["v_peak"]["nominal"] - 1.0)
            dw = 100.0 * (r["omega_peak"] / nom["omega_peak"]["nominal"] - 1.0)
            print(f"  farthest from nominal: sample {k} (peak v {dv:+.1f} %, peak omega "
                  f"{dw:+.1f} % per volt); {replay}")
    for line in _sensitivity_lines(s):
        print(line)


def _replay(args: argparse.Namespace, scenario: Scenario, spec: UncertaintySpec,
            *, print_summary: bool) -> int:
    k = int(args.sample)
    if k >= spec.samples:
        raise ScenarioError(f"--sample {k} is not in the study: samples are 0..{spec.samples - 1} "
                            f"(--samples {spec.samples}); give the study's --samples N")
    spec.sample_params(scenario.params, k)  # ParameterError before running
    recording = bool(args.record or args.spawn or args.connect is not None)
    result = simulate_sample(scenario, spec, k, plant=args.plant,
                             capture_rate_hz=args.log_rate if recording else None)
    metrics = scenario_metrics(scenario, result)
    probe = dict(metrics)
    probe.pop("wall_time_s", None)
    metrics["sample"] = {"index": k, "samples": spec.samples, "seed": spec.seed,
                         "spread": spec.spread, "distribution": spec.distribution,
                         "sampler": spec.sampler, "stable": is_stable(scenario, spec, probe),
                         "factors": spec.factors(k)}
    if args.record or args.spawn or args.connect is not None:
        record_results([result], scenario=scenario, metrics=metrics,
                       path=Path(args.record) if args.record else None, spawn=args.spawn,
                       connect=args.connect, log_rate_hz=args.log_rate)
        announce(args.record, "Rerun recording", quiet=args.quiet)
    if args.plots:
        announce_figures(args.plots, write_plots([result], Path(args.plots), metrics=metrics),
                         quiet=args.quiet)
    if args.json:
        write_json(args.json, metrics)
        announce(args.json, "metrics JSON", quiet=args.quiet)
    if print_summary:
        print(f"sample {k} of {spec.samples} (seed {spec.seed}, {spec.distribution} "
              f"±{100 * spec.spread:g} %, {spec.sampler}); stable: "
              f"{'yes' if metrics['sample']['stable'] else 'no'}")
        print_summary_table(metrics)
    return 0


def _print_failed(s: dict[str, Any]) -> None:
    """The runs that could not finish (their worker processes kept dying), by index and seed."""
    rows = {r["sample"]: r for r in s.get("per_sample", [])}
    if s.get("nominal_failed"):
        print("  the nominal run failed: its worker processes kept dying")
    failed = s.get("failed_samples") or []
    if failed:
        print(f"  failed: {len(failed)}/{s['samples']} samples could not finish (counted as "
              f"not stable)")
    for k in failed[:20]:
        why = rows.get(k, {}).get("error", "its worker processes kept dying")
        print(f"    sample {k} (seed {s['seed']}): {why}; replay it alone with --sample {k} "
              f"--samples {s['samples']} --seed {s['seed']}")


def _journal_of(args: argparse.Namespace) -> Path | None:
    """The study's journal: beside its first file output (--json, else --record, else
    --plots); ``None`` without file outputs."""
    first = args.json or args.record or args.plots
    return journal_path(first) if first else None


def _resume_command(args: argparse.Namespace) -> str:
    argv = getattr(args, "argv", None)
    if argv is None:
        return "the same command with --resume"
    return "python -m ddwmr_twin " + shlex.join([*argv, *([] if args.resume else ["--resume"])])


@contextlib.contextmanager
def _interrupts() -> Iterator[dict[str, int]]:
    """SIGINT and SIGTERM raise KeyboardInterrupt once (a second signal during the clean-up
    is ignored); yields ``{"signal": number}`` of the one received."""
    got: dict[str, int] = {}
    if threading.current_thread() is not threading.main_thread():
        yield got
        return

    def handler(signum: int, frame: Any) -> None:
        if not got:
            got["signal"] = signum
            raise KeyboardInterrupt

    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(sig) is not signal.SIG_IGN:  # an ignored signal stays ignored
            previous[sig] = signal.signal(sig, handler)
    try:
        yield got
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


def _kept(args: argparse.Namespace, jr: Journal | None, finished: int, total: int) -> str:
    if jr is None:
        return (f"{finished} of {total} runs had finished; nothing was kept (a study with "
                f"--json, --record or --plots keeps a journal of its finished runs)")
    return (f"{jr.records} of {total} runs are kept in {str(jr.path)!r}; resume with: "
            f"{_resume_command(args)}")


def cli_study(args: argparse.Namespace, scenario: Scenario, *, print_summary: bool = True) -> int:
    """The CLI's study: ``--samples N`` runs a study, ``--sample K`` replays sample K alone.

    Options used: ``--samples --spread --distribution --sampler --seed --workers --sample
    --resume --no-progress --no-batch --plant --json --record --spawn --connect --log-rate
    --plots``;
    CLI values override the scenario's ``[uncertainty]`` table. A study with file outputs
    keeps a journal of its finished runs (``PATH.samples.jsonl``), removed once its outputs
    are written; on SIGINT or SIGTERM it is kept and the line printed says how to resume.
    Returns the exit code (0: the study ran, whatever the share of unstable or failed
    samples; 130/143: interrupted by SIGINT/SIGTERM). Bad values raise
    ScenarioError/ParameterError/JournalError.
    """
    if getattr(args, "compare", False):
        raise ScenarioError("--compare cannot be combined with --samples or --sample")
    resume = bool(getattr(args, "resume", False))
    if resume and args.sample is not None:
        raise ScenarioError("--resume continues a whole study; --sample replays one sample "
                            "(drop one of them)")
    spec = cli_spec(args, scenario)
    if args.sample is not None:
        return _replay(args, scenario, spec, print_summary=print_summary)
    jpath = _journal_of(args)
    if resume and jpath is None:
        raise ScenarioError("--resume continues a study from its journal, kept beside the "
                            "study's --json, --record or --plots output: give the same "
                            "outputs as the interrupted study")
    if jpath is not None:
        check_output_file(jpath, "the study's journal")
    want_series = bool(args.record or args.spawn or args.connect is not None or args.plots)
    rate = float(args.log_rate) if args.log_rate else DEFAULT_SERIES_RATE_HZ
    if scenario.mode != "tracking":  # a step transient lasts ~0.1 s: keep it visible
        rate = max(rate, OPEN_LOOP_SERIES_RATE_HZ)
    series_rate = rate if want_series else None
    progress = None if args.no_progress else ("bar" if sys.stderr.isatty() else "lines")
    plant = args.plant or scenario.plant.type
    total = spec.samples + 1
    with _interrupts() as got:
        jr = study = None
        try:
            if jpath is not None:
                jr = Journal.open(jpath, scenario=scenario, spec=spec, plant=plant,
                                  series_rate_hz=series_rate, resume=resume)
            with process_executor(args.workers) as pool:
                study = run_study(scenario, spec=spec, executor=pool, plant=args.plant,
                                  series_rate_hz=series_rate, progress=progress,
                                  workers=args.workers, journal=jr,
                                  batch=not getattr(args, "no_batch", False))
            summary = study.summary()
            _write_outputs(args, study, summary)
            if jr is not None:
                jr.remove()
        except KeyboardInterrupt as exc:
            sig = got.get("signal", signal.SIGINT)
            finished = exc.finished if isinstance(exc, StudyInterrupted) else \
                (total if study is not None else 0)
            print(f"ddwmr-twin: interrupted ({signal.Signals(sig).name}); "
                  f"{_kept(args, jr, finished, total)}", file=sys.stderr)
            return 128 + int(sig)
        except (StudyError, OutputError) as exc:
            if jr is None or not jr.path.exists():
                raise
            raise type(exc)(f"{exc}; {_kept(args, jr, jr.records, total)}") from None
        finally:
            if jr is not None:
                jr.close()
    if print_summary:
        _print_study(summary)
        _print_failed(summary)
    return 0


def _write_outputs(args: argparse.Namespace, study: Any, summary: dict[str, Any]) -> None:
    if args.record or args.spawn or args.connect is not None:
        record_study(study, path=Path(args.record) if args.record else None,
                     spawn=args.spawn, connect=args.connect, summary=summary)
        announce(args.record, "Rerun recording of the study", quiet=args.quiet)
    if args.plots:
        announce_figures(args.plots, write_study_plots(study, Path(args.plots), summary=summary),
                         quiet=args.quiet)
    if args.json:
        write_json(args.json, summary)
        announce(args.json, "study JSON", quiet=args.quiet)
