"""Output paths checked before a run and files written atomically.

A file is written to a temporary name in its own folder and renamed over the target only
when complete, so a failed or interrupted run never leaves a half-written file and never
replaces a good one.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from ddwmr_twin.errors import OutputError

__all__ = ["check_output_file", "check_output_dir", "atomic_path", "atomic_write_text",
           "set_default_mode"]


def check_output_file(path: str | os.PathLike[str], option: str, *,
                      suffix: str | None = None) -> Path:
    """``path`` can be written as a file (its folder exists and is writable); else OutputError.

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
    return p


def check_output_dir(path: str | os.PathLike[str], option: str) -> Path:
    """``path`` is (or can be made as) a writable folder; else OutputError. Nothing is made."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise OutputError(f"{option} {str(p)!r} exists and is not a directory")
        if not os.access(p, os.W_OK | os.X_OK):
            raise OutputError(f"{option} {str(p)!r} is not writable")
        return p
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"{option} {str(p)!r}: folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{option} {str(p)!r}: folder {str(parent)!r} is not writable")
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
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part",
                               dir=str(target.parent if str(target.parent) else "."))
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
