"""A scenario file with new controller settings: the input file, its comments and layout kept
(``tomlkit``, a style-preserving TOML library), the changed keys set and marked, a comment
block on top saying where they came from.

Used by ``tune --out tuned.toml``: the tuned file is the user's scenario with the tuned gains,
runnable as it is. With ``--params`` the ``[parameters]`` table becomes the effective
parameters the tuning ran on (every field, so the file does not depend on the parameter file
any more). A controller file named relative to the input's folder is renamed relative to the
output's. :func:`check_loads_as` loads the text back from the output's folder and compares it
with the scenario it must describe, so a file that would not reproduce the tuned scenario is
refused before it is written.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ddwmr_twin.errors import OutputError, ParameterError, ScenarioError

__all__ = ["tuned_scenario_text", "params_table", "check_loads_as", "write_checked"]


def params_table(params: Any) -> dict[str, Any]:
    """A :class:`~ddwmr_twin.model.params.RobotParams` as a ``[parameters]`` table: every
    field of it and of its sides and contact, ``None`` fields left out (TOML has no null:
    they keep their default, which is ``None``), so that Table 2 overridden by it is
    ``params`` again."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(params):
        v = getattr(params, f.name)
        if dataclasses.is_dataclass(v):
            out[f.name] = {g.name: getattr(v, g.name) for g in dataclasses.fields(v)
                           if getattr(v, g.name) is not None}
        elif v is not None:
            out[f.name] = v
    return out


def _controller_path(type_text: str, source_dir: Path, out_dir: Path) -> str:
    """``file.py:Class`` relative to the input's folder, renamed relative to the output's."""
    target, sep, attr = type_text.rpartition(":")
    if not sep or not target.endswith(".py") or Path(target).expanduser().is_absolute():
        return type_text
    absolute = (source_dir / target).resolve()
    return f"{os.path.relpath(absolute, out_dir.resolve())}:{attr}"


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def tuned_scenario_text(source: str | os.PathLike[str], out: str | os.PathLike[str], *,
                        controller: dict[str, Any], previous: dict[str, Any],
                        options: dict[str, Any] | None = None, params: Any | None = None,
                        comments: Sequence[str] = ()) -> str:
    """The text of ``source`` (a scenario file) with new controller settings.

    Args:
        source: the input scenario file.
        out: where the text will be written (relative controller paths are renamed for it).
        controller: ``[controller]`` keys to set (``type`` included if it changes).
        previous: their values before, for the ``# tuned; was ...`` marks.
        options: the whole ``[controller.options]`` table to set (``None``: left as it is).
        params: :class:`RobotParams` to write as ``[parameters]`` (``None``: left as it is).
        comments: lines of the comment block on top.

    Raises:
        ScenarioError: the input cannot be read or is not TOML.
    """
    import tomlkit  # lazy: only tune writes scenario files

    src = Path(source)
    try:
        doc = tomlkit.parse(src.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"cannot read scenario file {str(src)!r}: {exc}") from None
    except tomlkit.exceptions.ParseError as exc:
        raise ScenarioError(f"scenario file {src.name!r} is not valid TOML: {exc}") from None
    if "controller" not in doc:
        doc["controller"] = tomlkit.table()
    table = doc["controller"]
    for key, value in controller.items():
        if key == "type":
            value = _controller_path(value, src.parent, Path(out).parent)
        table[key] = _plain(value)
        if key in previous:
            table[key].comment(f"tuned; was {_plain(previous[key])}")
    if options is not None:
        table["options"] = _plain(options)
    if params is not None:
        doc["parameters"] = params_table(params)
    head = "".join(f"# {line}\n" if line else "#\n" for line in comments)
    return head + ("\n" if head else "") + tomlkit.dumps(doc)


def check_loads_as(text: str, path: str | os.PathLike[str], expected: Any,
                   same: Any) -> None:
    """Write ``text`` to a temporary file beside ``path``, load it as a scenario and check
    ``same(loaded, expected)``; the temporary file is removed.

    Raises:
        OutputError: the text does not load, or loads as another scenario (e.g. it names a
            file relative to a folder it is not in).
    """
    import tempfile

    from ddwmr_twin.sim.scenario import load_scenario

    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=".check.toml",
                                    dir=str(folder))
    except OSError as exc:
        raise OutputError(f"{str(target)!r}: {exc.strerror or exc}") from None
    probe = Path(name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        try:
            loaded = load_scenario(probe)
        except (ScenarioError, ParameterError) as exc:
            raise OutputError(f"{str(target)!r} would not load as a scenario: {exc}") from None
        if not same(loaded, expected):
            raise OutputError(f"{str(target)!r} would not reproduce the scenario it was tuned "
                              "on from its folder (a file named relative to the input's "
                              "folder?); write it beside the input scenario")
    except OSError as exc:
        raise OutputError(f"{str(target)!r}: {exc.strerror or exc}") from None
    finally:
        try:
            probe.unlink()
        except OSError:
            pass


def write_checked(text: str, path: str | os.PathLike[str], expected: Any, same: Any) -> None:
    """:func:`check_loads_as`, then write ``text`` to ``path`` atomically."""
    from ddwmr_twin.io.outputs import atomic_write_text

    check_loads_as(text, path, expected, same)
    atomic_write_text(path, text)
