"""Controllers: from a reading and the reference to terminal voltages. ``base``: the
interface; ``registry``: ``[controller] type`` → a controller; ``config``/``options``: the
settings, readable without python-control; ``design``: the sampled-time gains; ``limits``:
the bounds on the commanded ν̇, ω̇; ``cascaded``: the paper's dual-loop controller;
``kanayama``: Kanayama's law over the same inner loop; ``mpc``: the nonlinear MPC (casadi).

May import: ``model``, ``plants.base`` (the Reading it is given), python-control, casadi,
numpy, scipy. Never mujoco, the simulation loop or the sinks.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "config": ("ControllerConfig",),
    "cascaded": ("CascadedController", "OuterLoop", "InnerLoop"),
    "base": ("Controller",),
    "registry": ("resolve", "build", "design_params"),
    "kanayama": ("KanayamaController",),
    "mpc": ("MpcController",),
})
