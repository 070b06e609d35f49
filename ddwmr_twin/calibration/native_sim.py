"""The fit's dry-friction recursion in C (``native/dry_step.c``), built on first use.

A fit simulates its log hundreds of times; with dry friction each sample needs its own small
complementarity problem, which costs about 6 µs in NumPy or plain Python per sample and 0.1 µs
in C. The C function is the algorithm of :mod:`ddwmr_twin.calibration.dry_sim` step by step
(equal to rounding). It is compiled with the system C compiler (as the motor plugin is: ``$CC``
or cc/gcc/clang) into ``<cache>/calibration/dry_step-<hash of the source>.so``
(``DDWMR_TWIN_CACHE_DIR``, else ``$XDG_CACHE_HOME/ddwmr-twin``, else ``~/.cache/ddwmr-twin``),
written under a temporary name and renamed. Where it cannot be built, :func:`kernel` returns
``None`` and the fit runs the NumPy version (one line on stderr says so, once).
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["kernel", "run_kernel", "SOURCE"]

SOURCE = Path(__file__).with_name("native") / "dry_step.c"
_FLAGS = ("-O2", "-std=c11", "-fPIC", "-shared", "-ffp-contract=off", "-fno-fast-math")
_STATE: dict[str, object] = {}

_D = ctypes.POINTER(ctypes.c_double)


def _cache_root() -> Path:
    root = os.environ.get("DDWMR_TWIN_CACHE_DIR")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "ddwmr-twin"


def _build() -> Path:
    from ddwmr_twin.plants.mujoco.plugin.build import find_compiler  # compiler discovery

    compiler = find_compiler()
    text = SOURCE.read_bytes()
    key = hashlib.sha256(text + " ".join((*compiler, *_FLAGS)).encode()).hexdigest()[:16]
    out_dir = _cache_root() / "calibration"
    lib = out_dir / f"dry_step-{key}.so"
    if lib.exists():
        return lib
    out_dir.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=lib.stem, suffix=".so.tmp", dir=out_dir)
    os.close(fd)
    try:
        done = subprocess.run([*compiler, *_FLAGS, str(SOURCE), "-o", tmp, "-lm"],
                              capture_output=True, text=True, timeout=120)
        if done.returncode != 0:
            raise OSError(done.stderr.strip().splitlines()[-1] if done.stderr.strip()
                          else f"exit {done.returncode}")
        os.replace(tmp, lib)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def kernel():
    """The C function, or ``None`` where it cannot be built or loaded (said once)."""
    if "fn" in _STATE:
        return _STATE["fn"]
    fn = None
    try:
        lib = ctypes.CDLL(str(_build()))
        fn = lib.ddwmr_dry_sim
        fn.restype = ctypes.c_int
        fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int, _D, ctypes.c_long, _D,
                       ctypes.c_long, _D, ctypes.c_long, _D, ctypes.c_int, ctypes.c_int,
                       ctypes.c_double, ctypes.c_double, _D]
    except Exception as exc:          # no compiler, a failed build, an unloadable library
        print(f"ddwmr-twin: the fit's C dry-friction kernel is unavailable ({exc}); using the "
              "slower NumPy version", file=sys.stderr)
        fn = None
    _STATE["fn"] = fn
    return fn


def _ptr(a: np.ndarray):
    return a.ctypes.data_as(_D)


def run_kernel(fn, phi: np.ndarray, gam: np.ndarray, gam_e: np.ndarray, w: np.ndarray,
               rows: tuple[int, int], tau: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """States (N+1, n) of the recursion over the N rows of w from x0. ``phi``, ``gam``,
    ``gam_e`` are one matrix each (n×n, n×m, n×2) or one per step ((N, …))."""
    n = x0.size
    steps, m = w.shape
    mats = []
    strides = []
    for a, per in ((phi, n * n), (gam, n * m), (gam_e, n * 2)):
        a = np.ascontiguousarray(a, dtype=float)
        mats.append(a)
        strides.append(per if a.ndim == 3 else 0)
    w = np.ascontiguousarray(w, dtype=float)
    x = np.empty((steps + 1, n))
    x[0] = x0
    rc = fn(steps, n, m, _ptr(mats[0]), strides[0], _ptr(mats[1]), strides[1], _ptr(mats[2]),
            strides[2], _ptr(w), int(rows[0]), int(rows[1]), float(tau[0]), float(tau[1]),
            _ptr(x))
    if rc != 0:
        raise RuntimeError(f"dry-friction kernel failed ({rc})")
    return x
