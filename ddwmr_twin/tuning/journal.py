"""The journal of a tuning: every evaluated candidate on its own line, so a tuning that was
killed continues where it stopped and ends with the very gains of an uninterrupted one.

The search is deterministic (its random numbers come from its seed), so a resumed tuning
replays it from the start: every candidate it asks for that the journal holds is taken from
the journal instead of being run again; the first one it does not hold is where the work
goes on. A candidate whose study was cut short resumes that study from its own study journal
(:mod:`ddwmr_twin.studies.journal`), kept beside this one.

Format (UTF-8, one strict JSON object per line, values through
:mod:`ddwmr_twin.io.exact_json`, every float kept bit for bit):

* line 1, the **header**: ``{"journal": "ddwmr-twin tuning", "format": 1, ...identity,
  "created"}``, the identity being everything that decides the result (scenario content,
  plant, uncertainty, objective, tunables and their bounds, optimiser settings, held-out
  samples, package and optimiser versions; see :func:`tune_header`);
* then one **record** per evaluation: ``{"kind": "candidate" | "validation", "values":
  [...], "which": null | "start" | "tuned", "nominal": {figures}, "samples": [{figures}],
  "wall_time_s", "elapsed_s"}`` (figures: :func:`~ddwmr_twin.tuning.objective.run_figures`;
  ``elapsed_s``: the tuning's wall time over every session when it was written [s]).

A record is flushed and synced before the next evaluation starts; a last line cut short is
dropped on resume. The journal is locked while a tuning writes it.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
from pathlib import Path
from typing import Any

from ddwmr_twin import __version__
from ddwmr_twin.errors import JournalError, OutputError
from ddwmr_twin.io import exact_json

try:  # POSIX only; elsewhere journals are not locked
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

__all__ = ["TuneJournal", "tune_journal_path", "study_journal_path", "FORMAT"]

FORMAT = 1
_MAGIC = "ddwmr-twin tuning"
_KINDS = ("candidate", "validation")
_KEYS = ("kind", "values", "which", "nominal", "samples", "wall_time_s", "elapsed_s")


def tune_journal_path(out: str | os.PathLike[str]) -> Path:
    """The tuning journal of a tuning whose output is ``out`` (``tuned.toml`` →
    ``tuned.toml.tune.jsonl``)."""
    p = Path(out)
    return p.with_name(p.name + ".tune.jsonl")


def study_journal_path(out: str | os.PathLike[str]) -> Path:
    """The study journal of the candidate being evaluated (``tuned.toml`` →
    ``tuned.toml.candidate.samples.jsonl``)."""
    p = Path(out)
    return p.with_name(p.name + ".candidate.samples.jsonl")


def _line(obj: dict[str, Any]) -> bytes:
    return (json.dumps(exact_json.encode(obj), allow_nan=False, separators=(",", ":"))
            + "\n").encode("utf-8")


def _sync(fh: Any) -> None:
    fh.flush()
    os.fsync(fh.fileno())


class TuneJournal:
    """An open tuning journal. Use :meth:`open`.

    Attributes:
        path: the file.
        candidates: evaluated candidates from earlier sessions: values tuple → record.
        validations: held-out evaluations from earlier sessions: ``"start"``/``"tuned"`` →
            record.
        elapsed_s: the tuning's wall time over the earlier sessions [s].
    """

    def __init__(self, path: Path, fh: Any, candidates: dict[tuple[float, ...], dict],
                 validations: dict[str, dict], elapsed_s: float) -> None:
        self.path = path
        self._fh = fh
        self.candidates = candidates
        self.validations = validations
        self.elapsed_s = elapsed_s

    @classmethod
    def open(cls, path: str | os.PathLike[str], header: dict[str, Any], *,
             resume: bool) -> TuneJournal:
        """Start a new journal at ``path`` (``resume=False``; none may be there) or continue
        the one there (``resume=True``; it must have this ``header``'s identity).

        Raises:
            JournalError: no journal to resume, one already there, of another tuning,
                malformed, or in use.
            OutputError: the file cannot be created or read.
        """
        p = Path(path)
        try:
            fh = open(p, "r+b" if resume else "xb")
        except FileExistsError:
            raise JournalError(f"journal {str(p)!r} of an unfinished tuning is there: add "
                               f"--resume to continue it, or delete it to start over") from None
        except FileNotFoundError:
            raise JournalError(f"nothing to resume: no journal {str(p)!r} (a tuning removes "
                               f"its journal once its outputs are written); run without "
                               f"--resume to start") from None
        except OSError as exc:
            raise OutputError(f"journal {str(p)!r}: {exc.strerror or exc}") from None
        try:
            if fcntl is not None:
                try:
                    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                except BlockingIOError:
                    raise JournalError(f"journal {str(p)!r} is in use by a tuning running "
                                       f"now; wait for it or choose another --out") from None
            if resume:
                found = _read(fh, p, header)
            else:
                fh.write(_line({**header, "created": datetime.datetime.now(
                    datetime.UTC).isoformat(timespec="seconds")}))
                _sync(fh)
                found = ({}, {}, 0.0)
        except BaseException:
            fh.close()
            if not resume:
                with contextlib.suppress(OSError):
                    p.unlink()
            raise
        return cls(p, fh, *found)

    def append(self, record: dict[str, Any]) -> None:
        """Write one evaluation (flushed and synced before returning)."""
        if set(record) != set(_KEYS) or record["kind"] not in _KINDS:
            raise ValueError(f"a tuning record has the keys {', '.join(_KEYS)}")
        try:
            self._fh.write(_line(record))
            _sync(self._fh)
        except OSError as exc:
            raise OutputError(f"journal {str(self.path)!r}: cannot write: "
                              f"{exc.strerror or exc}") from None

    def close(self) -> None:
        """Release the journal (it stays on disk)."""
        if not self._fh.closed:
            self._fh.close()

    def remove(self) -> None:
        """Delete the journal: the tuning's outputs are complete."""
        with contextlib.suppress(FileNotFoundError):
            self.path.unlink()
        self.close()


def tune_header(**identity: Any) -> dict[str, Any]:
    """The header of a tuning journal: ``identity`` (JSON-able; compared key by key on
    resume) with the magic, format and package version."""
    return {"journal": _MAGIC, "format": FORMAT, "version": __version__, **identity}


def _read(fh: Any, path: Path, header: dict[str, Any]
          ) -> tuple[dict[tuple[float, ...], dict], dict[str, dict], float]:
    data = fh.read()
    end = data.rfind(b"\n") + 1          # a last line without its newline was cut short
    lines = data[:end].split(b"\n")[:-1]
    name = str(path)

    def parse(i: int) -> Any:
        try:
            return exact_json.decode(json.loads(lines[i].decode("utf-8")))
        except (UnicodeDecodeError, ValueError) as exc:
            raise JournalError(f"journal {name!r} line {i + 1} is not valid: {exc}; delete "
                               f"the journal to start over") from None

    if not lines:
        raise JournalError(f"journal {name!r} is empty (no header); delete it to start over")
    found = parse(0)
    if not isinstance(found, dict) or found.get("journal") != _MAGIC:
        raise JournalError(f"journal {name!r} is not a ddwmr-twin tuning journal; delete it "
                           f"or choose another --out")
    for key, want in header.items():
        if found.get(key) != want:
            raise JournalError(f"journal {name!r} belongs to another tuning: {key} "
                               f"{json.dumps(exact_json.encode(found.get(key)))} there, "
                               f"{json.dumps(exact_json.encode(want))} here; resume with the "
                               f"options it was started with, or delete it to start over")
    candidates: dict[tuple[float, ...], dict] = {}
    validations: dict[str, dict] = {}
    elapsed = 0.0
    for i in range(1, len(lines)):
        rec = parse(i)
        if not isinstance(rec, dict) or set(rec) != set(_KEYS) or rec["kind"] not in _KINDS \
                or not isinstance(rec["values"], list) or not isinstance(rec["samples"], list):
            raise JournalError(f"journal {name!r} line {i + 1} is not a tuning record; delete "
                               f"the journal to start over")
        if rec["kind"] == "candidate":
            candidates[tuple(rec["values"])] = rec
        else:
            validations[str(rec["which"])] = rec
        elapsed = max(elapsed, float(rec["elapsed_s"]))
    fh.seek(end)
    fh.truncate()
    return candidates, validations, elapsed
