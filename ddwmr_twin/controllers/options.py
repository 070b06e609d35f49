"""Reading a controller's ``[controller.options]`` table: defaults, checks, unknown keys.

The built-in controllers read their options through :class:`OptionReader`, so every bad
value is one line naming ``controller.options.<key>`` and the accepted values, and an unknown
key is refused with the list of accepted ones.
"""

from __future__ import annotations

import math
from typing import Any

from ddwmr_twin import validation
from ddwmr_twin.errors import ParameterError

__all__ = ["OptionReader"]


class OptionReader:
    """Typed access to an options dict; call :meth:`finish` once every key was read.

    Args:
        options: the table (``None``: empty).
        owner: the controller's name, for the messages.
    """

    def __init__(self, options: dict[str, Any] | None, owner: str) -> None:
        if options is not None and not isinstance(options, dict):
            raise ParameterError(f"[controller.options] of {owner} must be a table, got "
                                 f"{options!r}")
        self._options = dict(options or {})
        self._owner = owner
        self._known: list[str] = []

    def _where(self, key: str) -> str:
        return f"controller.options.{key}"

    def _get(self, key: str, default: Any) -> Any:
        self._known.append(key)
        return self._options.get(key, default)

    def number(self, key: str, default: float, *, low: float = -math.inf,
               high: float = math.inf, low_open: bool = False) -> float:
        """A finite number in [low, high] (``low_open``: excluding ``low``)."""
        return validation.number(self._get(key, default), self._where(key), low=low,
                                 high=high, low_open=low_open, error=ParameterError)

    def optional_number(self, key: str, *, low: float = -math.inf, high: float = math.inf,
                        low_open: bool = False) -> float | None:
        """A finite number in [low, high], or ``None`` when the key is absent."""
        value = self._get(key, None)
        if value is None:
            return None
        return validation.number(value, self._where(key), low=low, high=high,
                                 low_open=low_open, error=ParameterError)

    def integer(self, key: str, default: int, *, low: int, high: int) -> int:
        """A whole number in [low, high]."""
        return validation.integer(self._get(key, default), self._where(key), low=low,
                                  high=high, error=ParameterError)

    def boolean(self, key: str, default: bool) -> bool:
        """``true`` or ``false``."""
        return validation.boolean(self._get(key, default), self._where(key),
                                  error=ParameterError)

    def choice(self, key: str, default: str, choices: tuple[str, ...]) -> str:
        """One of ``choices``."""
        return validation.choice(self._get(key, default), self._where(key), choices,
                                 error=ParameterError)

    def vector(self, key: str, default: tuple[float, ...], n: int, *,
               low: float = -math.inf, high: float = math.inf) -> tuple[float, ...]:
        """A list of ``n`` finite numbers, each in [low, high]."""
        return validation.vector(self._get(key, default), self._where(key), n, low=low,
                                 high=high, error=ParameterError)

    def finish(self) -> None:
        """Refuse the keys that were never read (unknown to this controller)."""
        unknown = [k for k in self._options if k not in self._known]
        if unknown:
            raise ParameterError(
                f"unknown key {self._where(unknown[0])!r} for the {self._owner} controller; "
                f"accepted: {', '.join(self._known)}")
