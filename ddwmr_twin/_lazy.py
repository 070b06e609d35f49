"""Lazy package exports (PEP 562): a subpackage lists what it exports and from which of its
modules; a module is imported when one of its names is first used, so ``import ddwmr_twin``
and the command line's ``--help`` do not pay for mujoco, python-control or rerun."""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

__all__ = ["exports"]


def exports(package: str, table: dict[str, tuple[str, ...]]) -> tuple[
        list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """``__all__``, ``__getattr__`` and ``__dir__`` for ``package``.

    Args:
        package: the package's ``__name__``.
        table: module (relative to the package) → the names it exports.
    """
    where = {name: module for module, names in table.items() for name in names}

    def getattr_(name: str) -> Any:
        module = where.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(f"{package}.{module}"), name)

    def dir_() -> list[str]:
        return sorted(where)

    return sorted(where), getattr_, dir_
