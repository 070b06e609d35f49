"""Output paths checked before a run and files written atomically.

A file is written to a temporary name in its own folder and renamed over the target only
when complete, so a failed or interrupted run never leaves a half-written file and never
replaces a good one.

An output path is checked by *trying*: a probe file (or folder) is created in the target's
folder and removed at once. Permission bits alone do not tell (``root`` passes
``os.access`` on ``/sys``, a read-only mount or a full disk refuses the write later), and a
refusal after a whole run would waste it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ddwmr_twin.errors import OutputError

__all__ = ["check_output_file", "check_output_dir", "distinct_outputs", "atomic_path",
           "atomic_write_text", "set_default_mode"]


def check_output_file(path: str | os.PathLike[str], option: str, *,
                      suffix: str | None = None) -> Path:
    """``path`` can be written as a file (its folder exists and takes a probe file, made and
    removed at once); else OutputError.

    Args:
        path: the target file.
        option: the option or argument that named it, for the message (e.g. ``"--json"``).
        suffix: required file ending (e.g. ``".rrd"``), if any.
    """
    p = Path(path)
    if suffix is not None and p.suffix != suffix:
        raise OutputError(f"{option} {str(p)!r}: the file name must end in {suffix}")
    if p.is_dir():
        raise OutputError(f"{option} {str(p)!r} is a directory; give a file path")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{option} {str(p)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {str(p)!r}: folder {str(parent)!r} is not writable")
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputError(f"{option} {str(p)!r} exists and is not writable")
    _probe(parent, option, p, folder=False)
    return p


def distinct_outputs(paths: dict[str, str | os.PathLike[str] | None]) -> None:
    """The outputs asked for (option → path, ``None``: not asked for) name different files;
    else OutputError naming both options (one would overwrite the other)."""
    seen: dict[str, str] = {}
    for option, path in paths.items():
        if path is None:
            continue
        key = os.path.abspath(os.path.expanduser(os.fspath(path)))
        if key in seen:
            raise OutputError(f"{seen[key]} and {option} name the same path {os.fspath(path)!r}; "
                              "give each output its own file")
        seen[key] = option


def _probe(parent: Path, option: str, target: Path, *, folder: bool) -> None:
    """Create a file (``folder``: a folder) in ``parent`` and remove it; OutputError naming
    ``option``, ``target`` and the system's reason if that is refused."""
    try:
        if folder:
            os.rmdir(tempfile.mkdtemp(prefix=".ddwmr-probe.", dir=str(parent)))
        else:
            fd, tmp = tempfile.mkstemp(prefix=".ddwmr-probe.", dir=str(parent))
            os.close(fd)
            os.unlink(tmp)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
        raise OutputError(f"{option} {str(target)!r}: cannot write into folder "
                          f"{str(parent)!r} ({why})") from None


def check_output_dir(path: str | os.PathLike[str], option: str) -> Path:
    """``path`` is (or can be made as) a writable folder (tried with a probe made and removed
    at once); else OutputError. Nothing is left behind."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{option} {str(p)!r} exists and is not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {str(p)!r} is not writable")
        _probe(p, option, p, folder=False)
        return p
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{option} {str(p)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {str(p)!r}: folder {str(parent)!r} is not writable")
    _probe(parent, option, p, folder=True)
    return p


def _umask() -> int:
    """The process's file-creation mask, read without changing it (Linux: /proc; elsewhere
    the common 0o022)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def set_default_mode(path: str | os.PathLike[str]) -> None:
    """Give ``path`` the mode a plain ``open(path, "w")`` would (0o666 less the umask)."""
    os.chmod(path, 0o666 & ~_umask())


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` if the block succeeds.

    On any exception (or interruption) the temporary file is removed and ``path`` is left
    untouched.
    """
    target = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part",
                                   dir=str(target.parent if str(target.parent) else "."))
    except OSError as exc:   # the folder became unwritable since it was checked
        raise OutputError(f"cannot write {str(target)!r}: "
                          f"{exc.strerror or type(exc).__name__}") from None
    os.close(fd)
    tmp_path = Path(tmp)
    set_default_mode(tmp_path)   # mkstemp makes 0600; give the file the usual mode
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically (UTF-8)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
