"""Long studies never lose finished work: the journal, --resume, lost workers, interrupts.

The work units that kill their own worker (``_die_on``) are module-level functions bound with
``functools.partial``, so they pickle by reference into fork, forkserver and Dask workers; the
number of attempts is counted in a file, so "the first time only" holds across processes.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import functools
import json
import math
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from study_json import without_wall_clock

from ddwmr_twin.cli.main import main
from ddwmr_twin.errors import JournalError, StudyError
from ddwmr_twin.io import exact_json
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import load_scenario
from ddwmr_twin.studies import journal as jn
from ddwmr_twin.studies import progress
from ddwmr_twin.studies import runner as mc
from ddwmr_twin.studies.sample import SampleSeries, run_sample

REPO = Path(__file__).resolve().parents[1]
N = 6
SEED = 11


@pytest.fixture(scope="module")
def eight2():
    """The paper's eight, 2 s, on the analytic plant (lost workers are not MuJoCo-specific)."""
    sc = load_scenario("eight")
    return sc.with_changes(duration_s=2.0, plant=dataclasses.replace(sc.plant, type="analytic"))


@pytest.fixture(scope="module")
def clean(eight2):
    """The uninterrupted study, in this process, with series (the reference of every test)."""
    return mc.run_study(eight2, samples=N, seed=SEED, series_rate_hz=50.0)


def _die_on(marker_dir: str, target: int | None, deaths: int, scenario, spec, k, **kwargs):
    """A work unit whose process SIGKILLs itself on sample ``target`` (``"all"``: on every
    run), the first ``deaths`` attempts; every attempt is counted in ``marker_dir/attempts``."""
    if target == "all" or k == target:
        log = Path(marker_dir) / "attempts"
        with open(log, "a") as f:
            f.write("x")
        if len(log.read_text()) <= deaths:
            os.kill(os.getpid(), signal.SIGKILL)
    return run_sample(scenario, spec, k, **kwargs)


def _attempts(tmp_path: Path) -> int:
    return len((tmp_path / "attempts").read_text())


def _same_series(a: SampleSeries | None, b: SampleSeries | None) -> bool:
    if a is None or b is None:
        return a is b
    return all(getattr(a, f.name).tobytes() == getattr(b, f.name).tobytes()
               and getattr(a, f.name).dtype == getattr(b, f.name).dtype
               for f in dataclasses.fields(SampleSeries))


def _same_study(a: mc.StudyResult, b: mc.StudyResult) -> None:
    assert without_wall_clock(a.summary()) == without_wall_clock(b.summary())
    for x, y in zip([a.nominal, *a.outcomes], [b.nominal, *b.outcomes], strict=True):
        assert x.index == y.index and x.factors == y.factors
        assert x.metrics == y.metrics and x.stable == y.stable and x.failed == y.failed
        assert _same_series(x.series, y.series)


# ------------------------------------------------------------------------ the value codec

def test_exact_json_round_trips_every_value_bit_for_bit():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2**64, size=200, dtype=np.uint64)
    floats = [float(v) for v in bits.view(np.float64)] + [0.0, -0.0, 5e-324, 1.7976931348623157e308,
                                                          math.nan, math.inf, -math.inf]
    arr = bits.view(np.float64).reshape(20, 10)  # NaN payloads and subnormals included
    value = {"floats": floats, "pair": (1.5, (2, "x")), "$odd": {"$float": "nan"},
             "arr": arr, "ints": np.arange(3, dtype=np.int32), "scalar": np.float64(0.1),
             "flag": np.bool_(True), "none": None, "nested": [{"t": (math.nan,)}]}
    text = json.dumps(exact_json.encode(value), allow_nan=False)  # strict JSON
    back = exact_json.decode(json.loads(text))
    assert list(back) == list(value)
    got = [float(v) for v in back["floats"]]
    assert np.array_equal(np.array(got).view(np.uint64), np.array(floats).view(np.uint64))
    assert back["pair"] == (1.5, (2, "x")) and isinstance(back["pair"][1], tuple)
    assert back["$odd"] == {"$float": "nan"}          # data that looks like a tag stays data
    assert back["arr"].tobytes() == arr.tobytes() and back["arr"].shape == (20, 10)
    assert back["ints"].dtype == np.int32 and type(back["scalar"]) is np.float64
    assert type(back["flag"]) is np.bool_ and math.isnan(back["nested"][0]["t"][0])
    with pytest.raises(TypeError):
        exact_json.encode({1, 2})
    with pytest.raises(ValueError, match="unknown tag"):
        exact_json.decode({"$bogus": 1})


# ------------------------------------------------------------------------------ the journal

def test_journal_records_every_run_and_resume_runs_only_the_rest(eight2, clean, tmp_path,
                                                                 monkeypatch):
    path = tmp_path / "s.json.samples.jsonl"
    ran: list[int | None] = []

    def interrupted_at_3(scenario, spec, k, **kwargs):
        if k == 3:
            raise KeyboardInterrupt
        ran.append(k)
        return run_sample(scenario, spec, k, **kwargs)

    monkeypatch.setattr(mc, "run_sample", interrupted_at_3)
    with pytest.raises(mc.StudyInterrupted) as info:
        mc.run_study(eight2, samples=N, seed=SEED, series_rate_hz=50.0, journal=path)
    assert (info.value.finished, info.value.total, info.value.journal) == (4, N + 1, path)
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    assert header["journal"] == "ddwmr-twin study" and header["samples"] == N
    assert header["seed"] == SEED and header["series_rate_hz"] == 50.0
    assert [json.loads(line)["sample"] for line in lines[1:]] == [None, 0, 1, 2]
    rec = json.loads(lines[2])
    assert rec["parameters"] == clean.outcomes[0].factors and rec["seed"] == SEED
    assert rec["stable"] is True and rec["metrics"]["rrmse_percent"]["x"] > 0

    ran.clear()
    monkeypatch.setattr(mc, "run_sample", functools.partial(_count, ran))
    resumed = mc.run_study(eight2, samples=N, seed=SEED, series_rate_hz=50.0, journal=path,
                           resume=True)
    assert ran == [3, 4, 5]                       # only what the journal did not have
    _same_study(resumed, clean)
    assert len(path.read_text().splitlines()) == 1 + N + 1   # the journal stays (API)
    assert resumed.wall_time_s >= json.loads(lines[-1])["elapsed_s"]


def _count(ran: list, scenario, spec, k, **kwargs):
    ran.append(k)
    return run_sample(scenario, spec, k, **kwargs)


def test_a_line_cut_short_is_dropped_and_the_run_redone(eight2, clean, tmp_path):
    path = tmp_path / "j.jsonl"
    mc.run_study(eight2, samples=N, seed=SEED, series_rate_hz=50.0, journal=path)
    data = path.read_bytes()
    lines = data.split(b"\n")
    keep = b"\n".join(lines[:4]) + b"\n" + lines[4][: len(lines[4]) // 2]  # killed mid-write
    path.write_bytes(keep)
    resumed = mc.run_study(eight2, samples=N, seed=SEED, series_rate_hz=50.0, journal=path,
                           resume=True)
    _same_study(resumed, clean)
    again = path.read_bytes().split(b"\n")
    assert all(json.loads(line) for line in again[:-1]) and again[-1] == b""


@pytest.mark.parametrize("change, word", [
    ({"seed": SEED + 1}, "seed 11 there, 12 here"),
    ({"samples": 3}, "samples 2 there, 3 here"),
    ({"spec": UncertaintySpec(spread=0.05)}, "spread 0.1 there, 0.05 here"),
    ({"spec": UncertaintySpec(sampler="lhs")}, 'sampler "random" there, "lhs" here'),
    ({"spec": UncertaintySpec(distribution="normal")}, "distribution"),
    ({"plant": "mujoco"}, 'plant "analytic" there, "mujoco" here'),
    ({"series_rate_hz": 25.0}, "--log-rate"),
    ({"series_rate_hz": None}, "--record/--plots"),
    ({"duration_s": 1.0}, "scenario file, --duration"),
])
def test_a_journal_of_another_study_is_refused(eight2, tmp_path, change, word):
    path = tmp_path / "j.jsonl"
    mc.run_study(eight2, samples=2, seed=SEED, series_rate_hz=50.0, journal=path)
    before = path.read_bytes()
    kwargs = {"samples": 2, "seed": SEED, "series_rate_hz": 50.0, **change}
    sc = eight2.with_changes(duration_s=kwargs.pop("duration_s")) if "duration_s" in kwargs \
        else eight2
    if "spec" in kwargs:
        kwargs["spec"] = dataclasses.replace(kwargs["spec"], samples=2, seed=SEED)
        kwargs.pop("samples"), kwargs.pop("seed")
    with pytest.raises(JournalError, match="belongs to another study") as info:
        mc.run_study(sc, journal=path, resume=True, **kwargs)
    assert word in str(info.value) and "\n" not in str(info.value)
    assert path.read_bytes() == before              # never mixed, never touched


def test_version_and_foreign_files_are_refused(eight2, tmp_path, monkeypatch):
    path = tmp_path / "j.jsonl"
    mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path)
    monkeypatch.setattr(jn, "__version__", "9.9.9")
    with pytest.raises(JournalError, match=re.escape('version "0.1.0" there, "9.9.9" here')):
        mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path, resume=True)
    monkeypatch.undo()
    other = tmp_path / "notes.jsonl"
    other.write_text('{"hello": 1}\n')
    with pytest.raises(JournalError, match="not a ddwmr-twin study journal"):
        mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=other, resume=True)
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], "{not json", *lines[1:]]) + "\n")
    with pytest.raises(JournalError, match="line 2 is not valid JSON"):
        mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path, resume=True)
    rec = json.loads(lines[2])
    rec["parameters"]["right.wheel_radius_m"] += 1e-3   # edited: not sample 0 of this seed
    path.write_text("\n".join([lines[0], lines[1], json.dumps(rec)]) + "\n")
    with pytest.raises(JournalError, match="line 3: sample 0's seed or parameters"):
        mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path, resume=True)


def test_new_study_over_a_journal_resume_without_one_and_a_busy_journal(eight2, tmp_path):
    path = tmp_path / "j.jsonl"
    with pytest.raises(JournalError, match="nothing to resume"):
        mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path, resume=True)
    assert not path.exists()
    mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path)
    with pytest.raises(JournalError, match=re.escape("add --resume (resume=True) to continue")):
        mc.run_study(eight2, samples=1, seed=0, series_rate_hz=None, journal=path)
    sp = UncertaintySpec(samples=1, seed=0)
    held = jn.Journal.open(path, scenario=eight2, spec=sp, plant="analytic",
                           series_rate_hz=None, resume=True)
    try:
        code = ("from ddwmr_twin.studies.runner import run_study\n"
                "from ddwmr_twin.sim.scenario import load_scenario\nimport dataclasses\n"
                "sc = load_scenario('eight')\n"
                "sc = sc.with_changes(duration_s=2.0, plant=dataclasses.replace(sc.plant, "
                "type='analytic'))\n"
                f"run_study(sc, samples=1, seed=0, series_rate_hz=None, journal={str(path)!r}, "
                "resume=True)\n")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={**os.environ, "PYTHONPATH": str(REPO)}, timeout=120)
        assert out.returncode != 0 and "is in use by another study" in out.stderr
    finally:
        held.close()


# ------------------------------------------------------------------------------ lost workers

def test_a_killed_worker_is_replaced_and_its_sample_rerun(eight2, clean, tmp_path, monkeypatch,
                                                          capsys):
    monkeypatch.setattr(mc, "run_sample", functools.partial(_die_on, str(tmp_path), 2, 1))
    with mc.process_executor(2) as pool:
        assert isinstance(pool, mc.ProcessPool) and isinstance(pool, cf.Executor)
        study = mc.run_study(eight2, samples=N, seed=SEED, executor=pool, series_rate_hz=50.0,
                             progress="lines", workers=2)
        assert pool.replacements == 1
    assert _attempts(tmp_path) == 2
    _same_study(study, clean)
    assert study.summary()["failed_samples"] == []
    err = capsys.readouterr().err
    assert re.search(r"a worker process died running [^;]*\bsample 2\b[^;]*; pool replaced, "
                     r"rerunning them alone", err), err
    assert "Traceback" not in err


def test_a_worker_killed_while_idle_is_replaced_before_the_next_run(eight2, clean):
    from concurrent.futures.process import BrokenProcessPool

    with mc.process_executor(2) as pool:
        os.kill(pool.submit(os.getpid).result(timeout=60), signal.SIGKILL)  # an idle worker
        # a run that ends only when the pool notices the death (an event, on any load; the
        # broken pool terminates the sleeping worker), within a generous deadline
        with pytest.raises(BrokenProcessPool):
            pool.submit(time.sleep, 3600.0).result(timeout=600)
        study = mc.run_study(eight2, samples=N, seed=SEED, executor=pool, series_rate_hz=50.0)
        assert pool.replacements == 1
    _same_study(study, clean)


def test_a_sample_that_always_kills_its_worker_fails_alone(eight2, clean, tmp_path,
                                                           monkeypatch):
    monkeypatch.setattr(mc, "run_sample", functools.partial(_die_on, str(tmp_path), 1, 99))
    with mc.process_executor(2) as pool:
        study = mc.run_study(eight2, samples=N, seed=SEED, executor=pool, series_rate_hz=None,
                             workers=2)
    assert _attempts(tmp_path) == 1 + mc.MAX_RERUNS
    s = study.summary()
    assert s["failed_samples"] == [1] and s["unstable_samples"] == []
    assert s["stable_fraction"] == (N - 1) / N
    row = s["per_sample"][1]
    assert row["failed"] is True and row["stable"] is False and "rrmse_percent" not in row
    assert "died 3 times" in row["error"] and row["wall_time_s"] is None
    assert row["factors"] == clean.outcomes[1].factors
    for k in set(range(N)) - {1}:                      # every other sample as in a clean run
        assert study.outcomes[k].metrics == clean.outcomes[k].metrics
    rr = [clean.outcomes[k].metrics["rrmse_percent"]["x"] for k in range(N) if k != 1]
    assert s["rrmse_percent"]["x"]["max"] == max(rr)   # statistics over the finished ones


def test_workers_that_die_whatever_they_run_stop_the_study(eight2, tmp_path, monkeypatch):
    monkeypatch.setattr(mc, "MAX_LOSSES_IN_A_ROW", 3)
    monkeypatch.setattr(mc, "run_sample", functools.partial(_die_on, str(tmp_path), "all", 99))
    with mc.process_executor(2) as pool, pytest.raises(StudyError, match="4 times in a row"):
        mc.run_study(eight2, samples=2, seed=0, executor=pool, series_rate_hz=None)


def test_cli_study_stopped_by_dying_workers_exits_1_and_says_how_to_resume(tmp_path,
                                                                           monkeypatch,
                                                                           capsys):
    monkeypatch.setattr(mc, "MAX_LOSSES_IN_A_ROW", 1)
    out = tmp_path / "s.json"
    argv = ["eight", "--plant", "analytic", "--duration", "1", "--samples", "2", "--workers",
            "2", "--no-progress", "--quiet", "--json", str(out)]
    monkeypatch.setattr(mc, "run_sample", functools.partial(_die_on, str(tmp_path), "all", 99))
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith("ddwmr-twin: error: worker processes died 2 times in a row")
    assert err.endswith(f"0 of 3 runs are kept in {str(out) + '.samples.jsonl'!r}; resume "
                        f"with: python -m ddwmr_twin {shlex.join([*argv, '--resume'])}")
    assert not out.exists() and jn.journal_path(out).exists()


def test_an_executor_that_cannot_replace_its_worker_says_so(eight2, tmp_path, monkeypatch):
    monkeypatch.setattr(mc, "run_sample", functools.partial(_die_on, str(tmp_path), 0, 1))
    with cf.ProcessPoolExecutor(2) as ex, \
            pytest.raises(StudyError, match="cannot replace it; use process_executor"):
        mc.run_study(eight2, samples=2, seed=0, executor=ex, series_rate_hz=None)


def test_cli_study_survives_a_killed_worker_and_reports_a_failed_sample(tmp_path, monkeypatch,
                                                                       capsys):
    out = tmp_path / "s.json"
    common = ["eight", "--plant", "analytic", "--duration", "2", "--samples", "4", "--seed",
              "1", "--workers", "2", "--no-progress"]
    assert main([*common, "--json", str(tmp_path / "ref.json"), "--quiet"]) == 0
    monkeypatch.setattr(mc, "run_sample", functools.partial(_die_on, str(tmp_path), 3, 99))
    assert main([*common, "--json", str(out)]) == 0
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    assert "failed: 1/4 samples could not finish" in cap.out
    assert ("sample 3 (seed 1): the worker process running it died 3 times; replay it alone "
            "with --sample 3 --samples 4 --seed 1") in cap.out
    got = json.loads(out.read_text())
    ref = json.loads((tmp_path / "ref.json").read_text())
    assert got["failed_samples"] == [3] and ref["failed_samples"] == []
    assert [r["rrmse_percent"] for r in got["per_sample"][:3]] == \
        [r["rrmse_percent"] for r in ref["per_sample"][:3]]
    assert not jn.journal_path(out).exists()            # outputs complete: journal removed


def _alone_on(address: str, key: str, *, dask_scheduler) -> bool:
    """Whether the scheduler counts only ``key`` as processing on worker ``address`` (the
    tasks it charges when that worker dies) and has no task left to hand out (none waiting,
    queued or unrunnable, so none can be sent to that worker before it dies)."""
    ws = dask_scheduler.workers.get(address)
    if ws is None or [str(ts.key) for ts in ws.processing] != [key]:
        return False
    return not any(ts.state in ("waiting", "queued", "no-worker")
                   for ts in dask_scheduler.tasks.values())


DASK_EVENT_DEADLINE_S = 600.0
"""How long a unit waits for the scheduler's state it needs before it fails the test [s]: no
timing, a guard against a hang (the wait ends on the event, normally within a second)."""


def _die_alone_on(marker_dir: str, target: int, deaths: int, scenario, spec, k, **kwargs):
    """:func:`_die_on` for a Dask worker, killing it only once the scheduler counts this run
    alone as processing on it: Dask charges a death to *every* task assigned to the dead
    worker, and which ones are assigned at a given moment depends on the load (tasks of a
    small group are sent to the workers as they are submitted). Waiting for that event, not
    for a time, makes the charged runs exactly the target's, on a loaded machine too (the
    worker's second thread drains the runs queued behind this one)."""
    if k == target:
        import distributed

        worker = distributed.get_worker()
        key = str(worker.get_current_task())
        client = distributed.get_client()
        deadline = time.monotonic() + DASK_EVENT_DEADLINE_S
        while not client.run_on_scheduler(_alone_on, worker.address, key):
            if time.monotonic() > deadline:
                raise AssertionError(f"sample {k} never ran alone on its Dask worker")
            time.sleep(0.05)      # a poll: the wait ends on the scheduler's state
    return _die_on(marker_dir, target, deaths, scenario, spec, k, **kwargs)


def test_dask_survives_a_killed_worker(eight2, clean, tmp_path, monkeypatch):
    """A Dask worker killed running a sample: the sample is rerun on a new worker and the
    study equals the clean one; a sample that kills every worker it runs on fails with
    KilledWorker after 3 deaths (allowed-failures 2, as the process pool gives up), and only
    it. The deaths happen when the sample is alone on its worker and each study starts with
    both workers connected (events, not times), so the outcome does not depend on the load."""
    distributed = pytest.importorskip("distributed")
    import dask

    # allowed-failures 2: Dask gives up after 3 deaths, as the process pool does; worker
    # saturation 1.0: a worker holds only the tasks it runs; no work stealing: a task moves
    # to another worker only when its own dies; the connect timeouts are deadlines far
    # beyond a loaded start-up (a worker's import of numpy, MuJoCo)
    with dask.config.set({"distributed.scheduler.allowed-failures": 2,
                          "distributed.scheduler.worker-saturation": 1.0,
                          "distributed.scheduler.work-stealing": False,
                          "distributed.comm.timeouts.connect": "300s",
                          "distributed.comm.timeouts.tcp": "300s"}), \
            distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=2,
                                     dashboard_address=None, timeout="300s") as cluster, \
            distributed.Client(cluster, timeout="300s") as client:
        once, always = tmp_path / "once", tmp_path / "always"
        once.mkdir(), always.mkdir()
        client.wait_for_workers(2, timeout=DASK_EVENT_DEADLINE_S)
        monkeypatch.setattr(mc, "run_sample", functools.partial(_die_alone_on, str(once), 2, 1))
        study = mc.run_study(eight2, samples=N, seed=SEED, executor=client.get_executor(),
                             series_rate_hz=50.0)
        _same_study(study, clean)  # sample 2 rerun by Dask on a new worker
        assert _attempts(once) == 2
        client.wait_for_workers(2, timeout=DASK_EVENT_DEADLINE_S)   # the replaced one is back
        monkeypatch.setattr(mc, "run_sample",
                            functools.partial(_die_alone_on, str(always), 4, 99))
        study = mc.run_study(eight2, samples=N, seed=SEED, executor=client.get_executor(),
                             series_rate_hz=None)
    s = study.summary()
    assert s["failed_samples"] == [4]
    # Dask gave up after the 3 deaths it charged to this sample (allowed-failures 2): its own
    # count, in the error. The runs of it that started are 2 or 3: Dask also charges a death to
    # the task when it is queued on a worker that dies before starting it (a CI run saw 2 runs
    # and "3 workers died"), and whether it is queued there is the scheduler's, not the test's
    assert "KilledWorker" in s["per_sample"][4]["error"]
    assert "on 3 different workers" in s["per_sample"][4]["error"]
    assert 2 <= _attempts(always) <= 3
    for k in set(range(N)) - {4}:
        assert study.outcomes[k].metrics == clean.outcomes[k].metrics


# ----------------------------------------------------------------------- interrupt, --resume

def _rrd_content(path: Path) -> list:
    """Every chunk of a recording but its row ids, start time and wall times."""
    from rerun.chunk import RrdReader

    out = []
    for ch in RrdReader(str(path)).stream():
        rb = ch.to_record_batch()
        for name in rb.schema.names:
            if "RowId" in name or name.endswith(":start_time"):
                continue
            col = rb.column(name).to_pylist()
            if name == "TextDocument:text":
                col = re.sub(r"(wall time |\"wall_time_s\": )[0-9.e+-]+", r"\1T", str(col))
            out.append((str(ch.entity_path), name, col))
    return out


def test_cli_interrupt_then_resume_equals_an_uninterrupted_run(tmp_path, monkeypatch, capsys):
    common = ["eight", "--plant", "analytic", "--duration", "2", "--samples", "5", "--seed",
              "4", "--no-progress", "--quiet"]

    def outputs(d: Path) -> list[str]:
        return ["--json", str(d / "s.json"), "--record", str(d / "s.rrd"), "--plots",
                str(d / "figs")]

    ref, cut = tmp_path / "ref", tmp_path / "cut"
    ref.mkdir(), cut.mkdir()
    assert main([*common, *outputs(ref)]) == 0

    def interrupted_at_2(scenario, spec, k, **kwargs):
        if k == 2:
            raise KeyboardInterrupt
        return run_sample(scenario, spec, k, **kwargs)

    monkeypatch.setattr(mc, "run_sample", interrupted_at_2)
    argv = [*common, *outputs(cut)]
    assert main(argv) == 130
    err = capsys.readouterr().err.strip()
    journal = cut / "s.json.samples.jsonl"
    assert err == (f"ddwmr-twin: interrupted (SIGINT); 3 of 6 runs are kept in "
                   f"{str(journal)!r}; resume with: python -m ddwmr_twin "
                   + shlex.join([*argv, "--resume"]))
    assert sorted(p.name for p in cut.iterdir()) == ["s.json.samples.jsonl"]  # nothing else
    monkeypatch.undo()
    before = journal.read_bytes()
    other_seed = [*argv[:argv.index("--seed")], "--seed", "5", *argv[argv.index("--seed") + 2:]]
    assert main([*other_seed, "--resume"]) == 2         # another study: refused, not mixed
    assert "belongs to another study: seed 4 there, 5 here" in capsys.readouterr().err
    assert main(argv) == 2                               # starting over would lose it: refused
    assert "add --resume (resume=True) to continue it" in capsys.readouterr().err
    assert journal.read_bytes() == before
    assert main([*argv, "--resume"]) == 0
    assert not journal.exists()
    a, b = json.loads((ref / "s.json").read_text()), json.loads((cut / "s.json").read_text())
    assert without_wall_clock(a) == without_wall_clock(b)
    for name in ("mc_paths.png", "mc_rrmse.png", "mc_velocity.png", "mc_voltage.png"):
        assert (ref / "figs" / name).read_bytes() == (cut / "figs" / name).read_bytes(), name
    assert _rrd_content(ref / "s.rrd") == _rrd_content(cut / "s.rrd")
    capsys.readouterr()


def test_cli_interrupt_without_file_outputs_says_nothing_was_kept(monkeypatch, capsys):
    def interrupted_at_1(scenario, spec, k, **kwargs):
        if k == 1:
            raise KeyboardInterrupt
        return run_sample(scenario, spec, k, **kwargs)

    monkeypatch.setattr(mc, "run_sample", interrupted_at_1)
    assert main(["eight", "--plant", "analytic", "--duration", "1", "--samples", "3",
                 "--no-progress"]) == 130
    assert capsys.readouterr().err.strip() == (
        "ddwmr-twin: interrupted (SIGINT); 2 of 4 runs had finished; nothing was kept (a study "
        "with --json, --record or --plots keeps a journal of its finished runs)")


def test_cli_resume_refuses_what_it_cannot_do(tmp_path, capsys):
    base = ["eight", "--plant", "analytic", "--duration", "1", "--no-progress"]
    for extra, word in [
        (["--resume"], "--resume continues a Monte Carlo study"),
        (["--samples", "2", "--resume"], "kept beside the study's --json, --record or --plots"),
        (["--samples", "2", "--sample", "1", "--resume"], "--sample replays one sample"),
        (["--samples", "2", "--json", str(tmp_path / "s.json"), "--resume"],
         "nothing to resume"),
    ]:
        assert main([*base, *extra]) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and word in err and "Traceback" not in err, err


def _workers_of(pid: int) -> list[int]:
    """The worker processes of the study ``pid`` (not multiprocessing's helpers); Linux."""
    children = Path(f"/proc/{pid}/task/{pid}/children")
    if not children.exists():
        return []
    return [int(c) for c in children.read_text().split() if "multiprocessing" not in
            Path(f"/proc/{c}/cmdline").read_bytes().decode(errors="replace")]


def _alive(pids: list[int]) -> list[int]:
    return [p for p in pids if Path(f"/proc/{p}").exists()
            and Path(f"/proc/{p}/stat").read_text().split()[2] != "Z"]


SUBPROCESS_STUDY = ["eight", "--plant", "analytic", "--duration", "2", "--samples", "24",
                    "--seed", "2", "--workers", "2", "--quiet", "--no-progress"]
"""The study that the tests below interrupt in a real process (25 runs)."""


@pytest.fixture(scope="module")
def subprocess_reference(tmp_path_factory):
    """The uninterrupted SUBPROCESS_STUDY's JSON, wall times stripped."""
    out = tmp_path_factory.mktemp("reference") / "ref.json"
    assert main([*SUBPROCESS_STUDY, "--json", str(out)]) == 0
    return without_wall_clock(json.loads(out.read_text()))


def test_sigterm_keeps_the_journal_and_resume_finishes_the_study(tmp_path, capsys,
                                                                 subprocess_reference):
    """A real SIGTERM to a real command; the resumed outputs equal an uninterrupted run's."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    args = SUBPROCESS_STUDY
    out = tmp_path / "s.json"
    journal = jn.journal_path(out)
    proc = subprocess.Popen([sys.executable, "-m", "ddwmr_twin", *args, "--json", str(out)],
                            env=env, cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 4:  # header + 3 runs
            break
        time.sleep(0.01)
    workers = _workers_of(proc.pid)
    assert len(workers) == 2 or not Path("/proc/self/task").exists(), workers
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert _alive(workers) == []            # stopped with the study, not left running
    kept = journal.read_text().count("\n") - 1
    assert err.strip() == (f"ddwmr-twin: interrupted (SIGTERM); {kept} of 25 runs are kept in "
                           f"{str(out) + '.samples.jsonl'!r}; resume with: python -m ddwmr_twin "
                           + shlex.join([*args, "--json", str(out), "--resume"]))
    assert 3 <= kept < 25 and not out.exists()
    assert main([*args, "--json", str(out), "--resume"]) == 0
    assert not journal.exists()
    assert without_wall_clock(json.loads(out.read_text())) == subprocess_reference
    capsys.readouterr()


@pytest.mark.skipif(not Path(f"/proc/{os.getpid()}/task/{os.getpid()}/children").exists(),
                    reason="needs Linux /proc children lists")
def test_a_study_killed_outright_leaves_no_workers_and_resumes(tmp_path, capsys,
                                                               subprocess_reference):
    """SIGKILL of the study itself: its workers exit by themselves, the journal resumes."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "OPENBLAS_NUM_THREADS": "1"}
    args = [*SUBPROCESS_STUDY, "--json", str(tmp_path / "s.json")]
    journal = tmp_path / "s.json.samples.jsonl"
    proc = subprocess.Popen([sys.executable, "-m", "ddwmr_twin", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 3:
            break
        time.sleep(0.01)
    workers = _workers_of(proc.pid)
    assert len(workers) == 2, workers
    proc.kill()
    proc.wait(timeout=30)
    deadline = time.monotonic() + 10 * mc.ORPHAN_CHECK_INTERVAL_S + 10
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = _alive(alive)
    assert alive == []
    assert main([*args, "--resume"]) == 0
    assert without_wall_clock(json.loads((tmp_path / "s.json").read_text())) == subprocess_reference
    capsys.readouterr()


def test_interrupted_while_writing_outputs_resumes_without_running(tmp_path, monkeypatch,
                                                                   capsys):
    import ddwmr_twin.cli.study as cli_study

    argv = ["eight", "--plant", "analytic", "--duration", "2", "--samples", "3", "--seed", "1",
            "--no-progress", "--quiet", "--json", str(tmp_path / "s.json"), "--plots",
            str(tmp_path / "figs")]

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli_study, "write_study_plots", interrupted)
    assert main(argv) == 130
    assert "4 of 4 runs are kept" in capsys.readouterr().err
    assert not (tmp_path / "s.json").exists()
    monkeypatch.undo()
    ran: list = []
    monkeypatch.setattr(mc, "run_sample", functools.partial(_count, ran))
    assert main([*argv, "--resume"]) == 0
    assert ran == [] and (tmp_path / "s.json").exists()
    assert sorted(p.name for p in (tmp_path / "figs").iterdir())[0] == "mc_paths.png"
    assert not (tmp_path / "s.json.samples.jsonl").exists()


def test_progress_lines_show_done_total_failures_and_time_left(eight2, tmp_path, monkeypatch,
                                                               capsys):
    monkeypatch.setattr(progress, "LINE_INTERVAL_S", 0.0)
    mc.run_study(eight2, samples=3, seed=0, series_rate_hz=None, progress="lines")
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 3                  # after runs 1..3 of 4 (none once the study is done)
    for i, line in enumerate(lines, start=1):
        assert re.fullmatch(rf"eight: nominal \+ 3 samples: {i}/4 runs done, 0 failed, "
                            r"\d+ s so far, about \d+ s left", line), line


def test_time_left_is_the_measured_run_time_times_what_is_left_over_the_workers(capsys):
    now = [100.0]
    bar = progress.Progress("lines", total=104, initial=4, desc="d", workers=2,
                            clock=lambda: now[0])
    now[0] += 10.0                            # 10 s of start-up before the first run ended
    bar.update(run_time_s=3.0)                # the first line is due only after the interval
    now[0] += progress.LINE_INTERVAL_S
    bar.update(failed=True)                   # a failed run has no time: the mean stays 3 s
    # 98 runs left × 3 s each / 2 workers = 147 s (the rate of runs per elapsed second, 2 in
    # 40 s, would say 32 min 40 s: the start-up counted as work)
    assert capsys.readouterr().err == ("d: 6/104 runs done, 1 failed, 40 s so far, about "
                                       "2 min 27 s left\n")


def test_time_left_is_not_guessed_before_a_run_has_finished(capsys):
    now = [0.0]
    bar = progress.Progress("lines", total=10, initial=0, desc="d", clock=lambda: now[0])
    now[0] += progress.LINE_INTERVAL_S
    bar.update(failed=True)
    assert bar.time_left_s() is None
    assert capsys.readouterr().err.endswith("30 s so far, time left not known yet\n")
