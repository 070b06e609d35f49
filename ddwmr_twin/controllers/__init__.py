"""Controllers: from a reading and the reference to terminal voltages. ``base``: the
interface; ``registry``: ``[controller] type`` → a controller; ``config``/``options``: the
settings, readable without python-control; ``design``: the sampled-time gains; ``limits``:
the bounds on the commanded ν̇, ω̇; ``cascaded``: the paper's dual-loop controller;
``kanayama``: Kanayama's law over the same inner loop; ``mpc``: the nonlinear MPC (casadi).

May import: ``model`` (the Reading it is given: ``model.reading``), python-control, casadi,
numpy, scipy. Never mujoco, the simulation loop or the sinks.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.controllers.base import Controller as Controller
    from ddwmr_twin.controllers.cascaded import CascadedController as CascadedController
    from ddwmr_twin.controllers.cascaded import InnerLoop as InnerLoop
    from ddwmr_twin.controllers.cascaded import OuterLoop as OuterLoop
    from ddwmr_twin.controllers.config import ControllerConfig as ControllerConfig
    from ddwmr_twin.controllers.kanayama import KanayamaController as KanayamaController
    from ddwmr_twin.controllers.mpc import MpcController as MpcController
    from ddwmr_twin.controllers.registry import build as build
    from ddwmr_twin.controllers.registry import design_params as design_params
    from ddwmr_twin.controllers.registry import resolve as resolve

__all__, __getattr__, __dir__ = exports(__name__, {
    "config": ("ControllerConfig",),
    "cascaded": ("CascadedController", "OuterLoop", "InnerLoop"),
    "base": ("Controller",),
    "registry": ("resolve", "build", "design_params"),
    "kanayama": ("KanayamaController",),
    "mpc": ("MpcController",),
})
