"""The MuJoCo plant's divergence checks after every control period.

MuJoCo's instability warnings (bad qpos / qvel / qacc / ctrl; MuJoCo then silently resets
the data, so the warning is the only trace) and a chassis tipped over raise
:class:`~ddwmr_twin.errors.SimulationError` with the time and the offending state.

The predicates :func:`upright` and :func:`unstable` are the one implementation of the two
checks: the per-run plant calls them on one run's state (:func:`raise_if_failed`), the batch
of plants (:mod:`~ddwmr_twin.plants.mujoco.batch`) on every run's at once, so both decide
alike (the plugin's own period call, ``ddwmr_period`` in ``dcmotor.c``, makes the same tilt
test in C with :data:`COS_TIP`).
"""

from __future__ import annotations

import ctypes
import math
import threading
from typing import Any

import mujoco
import numpy as np

from ddwmr_twin.errors import PluginUnavailable, SimulationError

__all__ = ["TIP_OVER_TILT_RAD", "COS_TIP", "INSTABILITY", "upright", "unstable",
           "install_warning_handler", "stage_timers_off", "clear_last_warning",
           "raise_if_failed"]

TIP_OVER_TILT_RAD = 0.5
"""Tilt of the chassis (angle between its z axis and the vertical) beyond which the robot is
declared tipped over [rad] (≈ 29°; in normal driving the tilt is a few mrad)."""

COS_TIP = math.cos(TIP_OVER_TILT_RAD)
"""cos :data:`TIP_OVER_TILT_RAD`: the check is 1 − 2 (x² + y²) >= COS_TIP on the chassis
quaternion's x, y."""

INSTABILITY = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQVEL,
               mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADCTRL)
"""MuJoCo's warnings that mean the simulation went numerically unstable."""

_INSTABILITY_IDS = [int(k) for k in INSTABILITY]


def upright(qx: Any, qy: Any) -> Any:
    """Whether the chassis stands within :data:`TIP_OVER_TILT_RAD` of the vertical, from the
    x, y components of its unit quaternion (its z axis makes cos tilt = 1 − 2 (x² + y²) with
    the vertical; NaN fails): floats give a bool, arrays (one entry per run) a bool array."""
    return 1.0 - 2.0 * (qx * qx + qy * qy) >= COS_TIP


def unstable(counts: np.ndarray) -> Any:
    """Whether any of the :data:`INSTABILITY` warnings was counted: ``counts`` is MuJoCo's
    warning counters, shape (mjNWARNING,) for one run (``data.warning.number``) or (runs,
    mjNWARNING) for a batch; a bool, resp. one per run."""
    return np.asarray(counts)[..., _INSTABILITY_IDS].any(axis=-1)

_last = threading.local()
"""The last MuJoCo warning text of this thread (runs may step in threads, e.g. a replay)."""


def _warning_handler(message: str) -> None:
    """MuJoCo warning callback: keep the text for the SimulationError (instead of MuJoCo's
    default of printing it and appending it to MUJOCO_LOG.TXT in the working directory)."""
    _last.text = str(message).strip()


def install_warning_handler() -> None:
    """Keep MuJoCo's warning texts for the errors (unless someone installed a handler)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_warning_handler)


def stage_timers_off() -> None:
    """Switch off MuJoCo's per-stage profiling timers (``data.timer``), unless someone
    installed their own ``mjcb_time``.

    The Python bindings install a default ``mjcb_time`` that reads the clock at every stage of
    every step (some 40 reads per RK4 step of the robot): where a clock read costs 0.3 µs (this
    project's VMs) that is about 14 % of a physics step. The twin never reads ``data.timer``,
    and the simulation is the same bit for bit without it (timers are not part of the state).
    The setting is MuJoCo's, process-wide: ``data.timer`` then stays zero, until
    ``mujoco.set_mjcb_time`` installs a timer again. The bindings offer no way to clear their
    default (``set_mjcb_time(None)`` restores it), so the pointer is cleared in libmujoco
    through ctypes; where that library cannot be found the timers stay on."""
    if mujoco.get_mjcb_time() is not None:      # a user's timer: theirs
        return
    pointer = _timer_pointer()
    if pointer is not None and pointer.value:
        pointer.value = None


def _timer_pointer() -> ctypes.c_void_p | None:
    """libmujoco's ``mjcb_time`` (the library this process loaded), or ``None``."""
    if "pointer" not in _timer:
        from ddwmr_twin.plants.mujoco.plugin.build import mujoco_files

        try:
            lib = ctypes.CDLL(str(mujoco_files()[1]))    # the one loaded: same handle
            _timer["pointer"] = ctypes.c_void_p.in_dll(lib, "mjcb_time")
        except (PluginUnavailable, OSError, ValueError):
            _timer["pointer"] = None
    return _timer["pointer"]


_timer: dict[str, ctypes.c_void_p | None] = {}


def clear_last_warning() -> None:
    _last.text = ""


def _dof_name(model: mujoco.MjModel, dof: int) -> str:
    if not 0 <= dof < model.nv:
        return str(dof)
    j = int(model.dof_jntid[dof])
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint {j}"
    return f"{dof} = {name}"


def raise_if_failed(model: mujoco.MjModel, data: mujoco.MjData, *, t_start: float,
                    t_end: float, tilt_adr: int) -> None:
    """SimulationError for an instability warning since the reset (naming the DOF or the
    actuator and the period [t_start, t_end] [s]) or a chassis tilted beyond
    :data:`TIP_OVER_TILT_RAD` (the quaternion x, y at ``qpos[tilt_adr]``; at ``data.time``)."""
    count = data.warning.number
    for kind in INSTABILITY:          # the first counted one names the error
        if count[int(kind)]:
            info = int(data.warning[kind].lastinfo)
            what = {mujoco.mjtWarning.mjWARN_BADCTRL: "actuator"}.get(kind, "DOF")
            name = _dof_name(model, info) if what == "DOF" else str(info)
            text = getattr(_last, "text", "")
            detail = f"; MuJoCo: {text}" if text else ""
            raise SimulationError(
                f"MuJoCo reported {kind.name} (numerical instability, {what} {name}) between "
                f"t = {t_start:.4f} s and {t_end:.4f} s{detail}", time_s=t_end,
                state=f"{kind.name} ({what} {name})")
    qx, qy = float(data.qpos[tilt_adr]), float(data.qpos[tilt_adr + 1])
    if not upright(qx, qy):   # also catches NaN
        tilt = math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))) \
            if math.isfinite(qx + qy) else math.nan
        t = float(data.time)
        raise SimulationError(
            f"the chassis tipped over at t = {t:.4f} s: tilt = {tilt:.3f} rad "
            f"(limit {TIP_OVER_TILT_RAD:g} rad)", time_s=t, state="chassis tilt")
