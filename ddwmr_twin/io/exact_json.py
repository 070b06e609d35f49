"""JSON that gives back exactly what was written: the value codec of the study journal.

The outputs of the twin are strict JSON with NaN as ``null`` (:mod:`ddwmr_twin.io.json_out`);
that loses information a resumed study needs to rebuild its outputs bit for bit. This codec
keeps it, and still writes strict JSON (``jq`` reads it):

* finite floats as JSON numbers (Python writes them with ``repr``, which round-trips every
  float exactly); ±infinity and NaN as ``{"$float": "inf" | "-inf" | "nan"}``, a NaN of
  other bits than Python's ``float("nan")`` as ``{"$float": "nan:<its 64 bits in hex>"}``;
* tuples as ``{"$tuple": [...]}`` (JSON has only lists);
* NumPy arrays as ``{"$array": {"dtype", "shape", "data"}}`` with the raw bytes in base64
  (every bit, NaN payloads included) and NumPy scalars as ``{"$scalar": {"dtype", "data"}}``;
* a dict that has a key starting with ``$`` as ``{"$dict": {...}}``, so no data is mistaken
  for a tag.

Dict order is kept. Anything else (sets, objects, non-string keys) is refused with
:class:`TypeError`; :func:`decode` raises :class:`ValueError` on a malformed tag.
"""

from __future__ import annotations

import base64
import math
import struct
from typing import Any

import numpy as np

__all__ = ["encode", "decode"]

_NONFINITE = {"nan": math.nan, "inf": math.inf, "-inf": -math.inf}
_NAN_BITS = struct.pack("<d", math.nan)


def _nonfinite(v: float) -> str:
    bits = struct.pack("<d", v)
    if v == v or bits == _NAN_BITS:  # ±inf, or the usual NaN
        return repr(v)
    return "nan:" + bits[::-1].hex()


def _float_of(text: str) -> float:
    if text.startswith("nan:") and len(text) == 20:
        return struct.unpack("<d", bytes.fromhex(text[4:])[::-1])[0]
    return _NONFINITE[text]


def _bytes(a: np.ndarray | np.generic) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def encode(value: Any) -> Any:
    """``value`` as plain JSON data (dicts, lists, str, int, float, bool, None) that
    :func:`decode` turns back into an equal value of the same types, bit for bit."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject or value.dtype.fields is not None:
            raise TypeError(f"cannot encode an array of dtype {value.dtype}")
        return {"$array": {"dtype": value.dtype.str, "shape": list(value.shape),
                           "data": _bytes(value)}}
    if isinstance(value, np.generic):  # before float: np.float64 is a float subclass
        if value.dtype.hasobject:
            raise TypeError(f"cannot encode a NumPy scalar of dtype {value.dtype}")
        return {"$scalar": {"dtype": value.dtype.str, "data": _bytes(value)}}
    if isinstance(value, int):
        return int(value)
    if isinstance(value, float):
        return float(value) if math.isfinite(value) else {"$float": _nonfinite(float(value))}
    if isinstance(value, tuple):
        return {"$tuple": [encode(v) for v in value]}
    if isinstance(value, list):
        return [encode(v) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError("cannot encode a dict with keys that are not strings")
        out = {k: encode(v) for k, v in value.items()}
        return {"$dict": out} if any(k.startswith("$") for k in value) else out
    raise TypeError(f"cannot encode a value of type {type(value).__name__}")


def _tag(value: dict[str, Any]) -> tuple[str, Any] | None:
    if len(value) == 1:
        (key, body), = value.items()
        if key.startswith("$"):
            return key, body
    return None


def decode(value: Any) -> Any:
    """The inverse of :func:`encode`."""
    if isinstance(value, list):
        return [decode(v) for v in value]
    if not isinstance(value, dict):
        return value
    tag = _tag(value)
    if tag is None:
        return {k: decode(v) for k, v in value.items()}
    key, body = tag
    try:
        if key == "$float":
            return _float_of(body)
        if key == "$tuple":
            return tuple(decode(v) for v in body)
        if key == "$dict":
            return {k: decode(v) for k, v in body.items()}
        if key in ("$array", "$scalar"):
            dtype = np.dtype(body["dtype"])
            if dtype.hasobject:
                raise ValueError("object dtype")
            raw = base64.b64decode(body["data"], validate=True)
            if key == "$scalar":
                return np.frombuffer(raw, dtype=dtype)[0]
            shape = tuple(int(s) for s in body["shape"])
            return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise ValueError(f"malformed {key} value: {exc}") from None
    raise ValueError(f"unknown tag {key!r}")
