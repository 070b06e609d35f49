"""Lazy package exports (PEP 562): a subpackage lists what it exports and from which of its
modules; a module is imported when one of its names is first used, so ``import ddwmr_twin``
and the command line's ``--help`` do not pay for mujoco, python-control or rerun.

The map is explicit and cannot flip: an exported name that is also the name of one of the
package's submodules is refused when the package is imported. (Python's import system sets
``package.<submodule>`` to the module when the submodule is first imported, so such a name
would be a function before that import and a module after it.) ``package.<submodule>`` is
always the module, imported on first use like the exported names. A package repeats its map
under ``if TYPE_CHECKING:`` as plain imports, for editors and type checkers;
``tests/test_lazy_exports.py`` checks that the two agree.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

__all__ = ["exports"]


def exports(package: str, table: dict[str, tuple[str, ...]]) -> tuple[
        list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """``__all__``, ``__getattr__`` and ``__dir__`` for ``package``.

    Args:
        package: the package's ``__name__`` (imported: its ``__path__`` is read).
        table: module (relative to the package) → the names it exports.

    Raises:
        ValueError: a name is exported twice, or is also a submodule of the package.
    """
    where: dict[str, str] = {}
    for module, names in table.items():
        for name in names:
            if name in where:
                raise ValueError(f"{package}: {name!r} is exported by both {where[name]!r} "
                                 f"and {module!r}")
            where[name] = module
    subs = _submodules(package)
    clash = sorted(set(where) & subs)
    if clash:
        raise ValueError(f"{package}: exported name(s) {', '.join(map(repr, clash))} are also "
                         f"submodules of the package (the name would turn into the module "
                         f"once it is imported); export them from their module only")

    def getattr_(name: str) -> Any:
        module = where.get(name)
        if module is not None:
            return getattr(importlib.import_module(f"{package}.{module}"), name)
        if name in subs:         # package.submodule: the module, imported or not yet
            return importlib.import_module(f"{package}.{name}")
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def dir_() -> list[str]:
        return sorted(where)

    return sorted(where), getattr_, dir_


def _submodules(package: str) -> set[str]:
    """Names of the modules and subpackages directly in ``package`` (from its folder: no
    import), but ``__main__`` (the command line: importing it runs it)."""
    out: set[str] = set()
    module = sys.modules.get(package) or importlib.import_module(package)
    for folder in getattr(module, "__path__", ()):
        for p in Path(folder).iterdir():
            if p.suffix == ".py" and p.stem not in ("__init__", "__main__"):
                out.add(p.stem)
            elif p.is_dir() and (p / "__init__.py").is_file():
                out.add(p.name)
    return out
