"""The journal of a study: every finished run on its own line, written as it arrives, so an
interrupted study keeps its finished work and a resumed one runs only what is missing.

Format (UTF-8 text, one strict JSON object per line, values through
:mod:`ddwmr_twin.io.exact_json` so that every float, NaN and array comes back bit for bit):

* line 1, the **header**: what identifies the study, ``{"journal": "ddwmr-twin study",
  "format": 1, "version", "scenario", "scenario_sha256", "plant", "spread", "distribution",
  "sampler", "seed", "samples", "parameters", "chassis", "payload_kg", "max_final_error_m",
  "series_rate_hz", "created"}`` (``created`` is for people and is not compared);
* then one **record** per finished run, in the order they finished: ``{"sample": k (null: the
  nominal plant), "seed", "parameters": {dimension: factor}, "stable", "diverged", "error",
  "metrics", "series" (the decimated series, when recordings or charts are asked for, else
  null), "wall_time_s", "elapsed_s"}`` (``elapsed_s``: the study's wall time when the run was
  journaled, over every session [s]).

A record is written whole, flushed and synced to disk before the next; a last line cut short
(the process was killed while writing it) is dropped when the study resumes. Runs that failed
(their workers died) are not journaled: a resumed study tries them again. While a study writes
its journal it holds an exclusive lock on it (``flock``, where the platform has it), so two
studies never write one journal.

``scenario_sha256`` hashes the validated scenario (:func:`scenario_fingerprint`): everything
that changes a simulation (reference, duration, controller, plant, parameters, sensors,
faults), not its description or file path, nor its ``[uncertainty]`` table (the uncertainty as
run is in the header itself).
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import json
import math
import os
from pathlib import Path, PurePath
from typing import Any

import numpy as np

from ddwmr_twin import __version__
from ddwmr_twin.errors import JournalError, OutputError
from ddwmr_twin.io import exact_json
from ddwmr_twin.model.uncertainty import UncertaintySpec
from ddwmr_twin.sim.scenario import Scenario
from ddwmr_twin.studies.sample import SampleOutcome, SampleSeries, spec_for

try:  # POSIX only; elsewhere journals are not locked
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["JOURNAL_SUFFIX", "FORMAT", "journal_path", "scenario_fingerprint", "study_header",
           "Journal"]

JOURNAL_SUFFIX = ".samples.jsonl"
"""Appended to the study's first output path (``--json``, else ``--record``, else ``--plots``)."""
FORMAT = 1
"""Version of the journal format."""
_MAGIC = "ddwmr-twin study"
_IDENTITY = ("format", "version", "scenario", "scenario_sha256", "plant", "spread",
             "distribution", "sampler", "seed", "samples", "parameters", "chassis",
             "payload_kg", "max_final_error_m", "series_rate_hz")
_RECORD_KEYS = ("sample", "seed", "parameters", "stable", "diverged", "error", "metrics",
                "series", "wall_time_s", "elapsed_s")
_SERIES_FIELDS = tuple(f.name for f in dataclasses.fields(SampleSeries))
_HINTS = {
    "scenario_sha256": "its content differs (scenario file, --duration, --actuator or "
                       "--sensors changed)",
    "series_rate_hz": "it keeps the series of --record/--plots at another rate, or none "
                      "(give the same --record/--plots and --log-rate)",
}


def journal_path(output: str | os.PathLike[str]) -> Path:
    """The journal of a study whose first output is ``output`` (``s.json`` →
    ``s.json.samples.jsonl``; a folder ``figs/`` → ``figs.samples.jsonl`` beside it)."""
    p = Path(output)
    return p.with_name(p.name + JOURNAL_SUFFIX)


_LATER_FIELDS = {("DriveParams", "coulomb_friction_nm"): 0.0,
                 ("RobotParams", "input_delay_s"): 0.0}
"""Fields added after journals existed: at these values they are left out of the hash, so a
scenario without dry friction or input delay hashes as before and older journals resume."""


def _canonical(obj: Any) -> Any:
    """A plain, order-independent, exact description of ``obj`` for hashing."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        kind = type(obj).__qualname__
        return {"$type": kind,
                **{f.name: _canonical(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                   if not ((kind, f.name) in _LATER_FIELDS
                           and getattr(obj, f.name) == _LATER_FIELDS[(kind, f.name)])}}
    if isinstance(obj, dict):
        return {"$items": [[str(k), _canonical(v)] for k, v in
                           sorted(obj.items(), key=lambda kv: str(kv[0]))]}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        data = hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest()
        return {"$array": [obj.dtype.str, list(obj.shape), data]}
    if isinstance(obj, np.generic):
        return _canonical(obj.item())
    if isinstance(obj, float):
        return {"$float": repr(obj)}  # exact (repr round-trips), NaN included
    if isinstance(obj, PurePath):     # a user robot's MJCF file (its digest is in the robot)
        return {"$path": str(obj)}
    if obj is None or isinstance(obj, (bool, int, str)):
        return obj
    if hasattr(obj, "__dict__"):  # e.g. the spline reference: its public attributes
        return {"$type": type(obj).__qualname__,
                **{k: _canonical(v) for k, v in sorted(vars(obj).items())
                   if not k.startswith("_")}}
    raise TypeError(f"cannot fingerprint a {type(obj).__name__}")


def scenario_fingerprint(scenario: Scenario) -> str:
    """SHA-256 (hex) of what in ``scenario`` changes a simulation (see the module doc)."""
    extra = {k: v for k, v in scenario.extra.items() if k != "uncertainty"}
    content = dataclasses.replace(scenario, description="", source=None, extra=extra)
    canonical = _canonical(content)
    if scenario.initial_motion is None:      # a start at rest hashes as before the field
        del canonical["initial_motion"]       # existed: older journals still resume
    text = json.dumps(canonical, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def study_header(scenario: Scenario, spec: UncertaintySpec, *, plant: str,
                 series_rate_hz: float | None) -> dict[str, Any]:
    """The header line of the study's journal (its identity, see the module doc)."""
    spec = spec_for(scenario, spec)   # the thresholds as the study applies them
    return {"journal": _MAGIC, "format": FORMAT, "version": __version__,
            "scenario": scenario.name, "scenario_sha256": scenario_fingerprint(scenario),
            "plant": plant, "spread": spec.spread, "distribution": spec.distribution,
            "sampler": spec.sampler, "seed": spec.seed, "samples": spec.samples,
            "parameters": list(spec.parameters), "chassis": spec.chassis,
            "payload_kg": spec.payload_kg, "max_final_error_m": spec.max_final_error_m,
            "series_rate_hz": None if series_rate_hz is None else float(series_rate_hz),
            "created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}


def _show(value: Any) -> str:
    return "none" if value is None else json.dumps(value)


def _check_header(path: Path, found: Any, wanted: dict[str, Any]) -> None:
    if not isinstance(found, dict) or found.get("journal") != _MAGIC:
        raise JournalError(f"journal {str(path)!r} is not a ddwmr-twin study journal (its "
                           f"first line is not a study header); delete it or choose another "
                           f"output path")
    for key in _IDENTITY:
        if found.get(key) != wanted[key]:
            hint = _HINTS.get(key, f"{key} {_show(found.get(key))} there, {_show(wanted[key])} "
                                   f"here")
            raise JournalError(f"journal {str(path)!r} belongs to another study: {hint}; "
                               f"resume with the options it was started with, or delete it "
                               f"to start over")


def _record(outcome: SampleOutcome, *, seed: int, elapsed_s: float) -> dict[str, Any]:
    s = outcome.series
    series = None if s is None else {name: getattr(s, name) for name in _SERIES_FIELDS}
    return {"sample": outcome.index, "seed": seed, "parameters": outcome.factors,
            "stable": outcome.stable, "diverged": outcome.diverged, "error": outcome.error,
            "metrics": outcome.metrics, "series": series,
            "wall_time_s": outcome.wall_time_s, "elapsed_s": elapsed_s}


def _outcome(rec: Any, spec: UncertaintySpec, series_rate_hz: float | None,
             where: str) -> tuple[SampleOutcome, float]:
    """The outcome of a decoded record, checked against the study; and its ``elapsed_s``."""
    if not isinstance(rec, dict) or set(rec) != set(_RECORD_KEYS):
        raise JournalError(f"{where} is not a sample record (keys {', '.join(_RECORD_KEYS)})")
    k = rec["sample"]
    if k is not None and (isinstance(k, bool) or not isinstance(k, int)
                          or not 0 <= k < spec.samples):
        raise JournalError(f"{where}: sample {k!r} is not in the study (0..{spec.samples - 1} "
                           f"or null for the nominal)")
    factors = {} if k is None else spec.factors(k)
    if rec["seed"] != spec.seed or rec["parameters"] != factors:
        raise JournalError(f"{where}: sample {k}'s seed or parameters are not the study's")
    ok = (isinstance(rec["stable"], bool) and isinstance(rec["diverged"], bool)
          and (rec["error"] is None or isinstance(rec["error"], str))
          and (rec["metrics"] is None or isinstance(rec["metrics"], dict))
          and isinstance(rec["wall_time_s"], float)
          and isinstance(rec["elapsed_s"], float) and math.isfinite(rec["elapsed_s"]))
    raw = rec["series"]
    if (raw is None) != (series_rate_hz is None or rec["diverged"]):
        ok = False
    series = None
    if ok and raw is not None:
        if not isinstance(raw, dict) or set(raw) != set(_SERIES_FIELDS) or not all(
                isinstance(v, np.ndarray) for v in raw.values()):
            ok = False
        else:
            series = SampleSeries(**raw)
    if not ok:
        raise JournalError(f"{where}: a malformed record of sample {k}")
    return SampleOutcome(index=k, factors=factors, stable=rec["stable"],
                         diverged=rec["diverged"], error=rec["error"], metrics=rec["metrics"],
                         series=series, wall_time_s=rec["wall_time_s"]), rec["elapsed_s"]


def _encode_line(obj: dict[str, Any]) -> bytes:
    return (json.dumps(exact_json.encode(obj), allow_nan=False, separators=(",", ":"))
            + "\n").encode("utf-8")


class Journal:
    """An open journal (see the module doc). Use :meth:`open`.

    Attributes:
        path: the file.
        done: the runs already in it when it was opened (sample index → outcome; ``None``:
            the nominal), empty for a new journal.
        elapsed_s: the study's wall time over the earlier sessions [s] (0 for a new one).
    """

    def __init__(self, path: Path, fh: Any, header: dict[str, Any], spec: UncertaintySpec,
                 done: dict[int | None, SampleOutcome], elapsed_s: float) -> None:
        self.path = path
        self._fh = fh
        self._header = header
        self._spec = spec
        self.done = done
        self.elapsed_s = elapsed_s

    def check(self, *, scenario: Scenario, spec: UncertaintySpec, plant: str,
              series_rate_hz: float | None) -> None:
        """Raise JournalError unless this journal is that study's."""
        _check_header(self.path, self._header, study_header(
            scenario, spec, plant=plant, series_rate_hz=series_rate_hz))

    @classmethod
    def open(cls, path: str | os.PathLike[str], *, scenario: Scenario, spec: UncertaintySpec,
             plant: str, series_rate_hz: float | None, resume: bool) -> Journal:
        """Start the journal of a new study at ``path`` (``resume=False``; there must be none
        yet) or continue the one there (``resume=True``; it must be this study's).

        Raises:
            JournalError: no journal to resume, a journal already there for a new study, a
                journal of another study, a malformed one, or one in use.
            OutputError: the file cannot be created or read.
        """
        p = Path(path)
        header = study_header(scenario, spec, plant=plant, series_rate_hz=series_rate_hz)
        try:
            fh = open(p, "r+b" if resume else "xb")  # held open until close()
        except FileExistsError:
            raise JournalError(f"journal {str(p)!r} of an unfinished study is there: add "
                               f"--resume (resume=True) to continue it, or delete it to start "
                               f"over") from None
        except FileNotFoundError:
            raise JournalError(f"nothing to resume: no journal {str(p)!r} (a study removes "
                               f"its journal once its outputs are written); run without "
                               f"--resume (resume=False) to start the study") from None
        except OSError as exc:
            raise OutputError(f"journal {str(p)!r}: {exc.strerror or exc}") from None
        try:
            _lock(fh, p)
            if resume:
                done, elapsed = _read(fh, p, header, spec)
            else:
                fh.write(_encode_line(header))
                _sync(fh)
                done, elapsed = {}, 0.0
        except BaseException:
            fh.close()
            if not resume:
                with contextlib.suppress(OSError):
                    p.unlink()
            raise
        return cls(p, fh, header, spec, done, elapsed)

    def append(self, outcome: SampleOutcome, *, elapsed_s: float) -> None:
        """Write one finished run (flushed and synced before returning)."""
        try:
            self._fh.write(_encode_line(_record(outcome, seed=self._spec.seed,
                                                elapsed_s=elapsed_s)))
            _sync(self._fh)
        except OSError as exc:
            raise OutputError(f"journal {str(self.path)!r}: cannot write: "
                              f"{exc.strerror or exc}") from None

    @property
    def records(self) -> int:
        """The runs in the journal file now (the nominal counted), read from the file: exact
        even when a signal came between a write and its bookkeeping."""
        if not self._fh.closed:
            self._fh.flush()
        try:
            with open(self.path, "rb") as f:
                lines = sum(block.count(b"\n") for block in iter(lambda: f.read(1 << 20), b""))
        except FileNotFoundError:
            return 0
        return max(0, lines - 1)

    def close(self) -> None:
        """Release the journal (it stays on disk)."""
        if not self._fh.closed:
            self._fh.close()

    def remove(self) -> None:
        """Delete the journal: the study's outputs are complete."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        self.close()


def _lock(fh: Any, path: Path) -> None:
    if fcntl is None:  # pragma: no cover - Windows
        return
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        raise JournalError(f"journal {str(path)!r} is in use by another study that is "
                           f"running now; wait for it or choose other output paths") from None


def _sync(fh: Any) -> None:
    fh.flush()
    os.fsync(fh.fileno())


def _result_part(raw: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in raw.items() if k not in ("wall_time_s", "elapsed_s")}


def _read(fh: Any, path: Path, header: dict[str, Any], spec: UncertaintySpec
          ) -> tuple[dict[int | None, SampleOutcome], float]:
    """Read a journal to resume: check its header, decode its records, drop a last line cut
    short and leave the file positioned for appending."""
    data = fh.read()
    end = data.rfind(b"\n") + 1  # a last line without its newline was cut short
    lines = data[:end].split(b"\n")[:-1]
    name = str(path)

    def parse(i: int) -> Any:
        try:
            return json.loads(lines[i].decode("utf-8"))
        except (UnicodeDecodeError, ValueError) as exc:
            raise JournalError(f"journal {name!r} line {i + 1} is not valid JSON: {exc}; "
                               f"delete the journal to start over") from None

    def decoded(i: int, raw: Any) -> Any:
        try:
            return exact_json.decode(raw)
        except ValueError as exc:
            raise JournalError(f"journal {name!r} line {i + 1} is not valid: {exc}; delete "
                               f"the journal to start over") from None

    if not lines:
        raise JournalError(f"journal {name!r} is empty (no study header); delete it to start "
                           f"over")
    _check_header(path, decoded(0, parse(0)), header)
    done: dict[int | None, SampleOutcome] = {}
    first: dict[int | None, tuple[int, Any]] = {}
    elapsed = 0.0
    for i in range(1, len(lines)):
        raw = parse(i)
        out, t = _outcome(decoded(i, raw), spec, header["series_rate_hz"],
                          f"journal {name!r} line {i + 1}")
        k = out.index
        if k in done:  # the same run twice: harmless if the results agree (timings aside)
            j, other = first[k]
            if _result_part(raw) != _result_part(other):
                raise JournalError(f"journal {name!r}: lines {j + 1} and {i + 1} are two "
                                   f"different results of sample {k}; delete the journal to "
                                   f"start over")
            continue
        done[k], first[k] = out, (i, raw)
        elapsed = max(elapsed, t)
    fh.seek(end)
    fh.truncate()
    return done, elapsed
