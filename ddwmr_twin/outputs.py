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

__all__ = ["check_output_file", "check_output_dir", "atomic_path", "atomic_write_text"]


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
    umask = os.umask(0)
    os.umask(umask)
    tmp_path.chmod(0o666 & ~umask)   # mkstemp makes 0600; give the file the usual mode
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
