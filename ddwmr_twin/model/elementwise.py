"""Python's own float arithmetic applied element by element to NumPy arrays.

The batched code of a study (the controller, :mod:`ddwmr_twin.controllers.batched`, and the
batch of MuJoCo plants, :mod:`ddwmr_twin.plants.mujoco.batch`) must give each run the value
the per-run code computes with Python floats, bit for bit; NumPy's SIMD transcendental
functions (``np.cos``, ``np.arctan2``, ``np.hypot``) may differ from ``math``'s in the last
bit, so those go through :func:`math_map`.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["math_map"]


def math_map(func: Callable[..., float], *xs: np.ndarray) -> np.ndarray:
    """``func`` (a Python function of floats, e.g. ``math.cos``) applied to every element of
    the arrays ``xs`` (same shape): the scalar code's own arithmetic, element by element."""
    first = xs[0]
    if first.ndim == 1:
        return np.fromiter(map(func, *[x.tolist() for x in xs]), dtype=float,
                           count=first.size)
    return np.fromiter(map(func, *[x.ravel().tolist() for x in xs]), dtype=float,
                       count=first.size).reshape(first.shape)
