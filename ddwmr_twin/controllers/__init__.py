"""Controllers: from a reading and the reference to terminal voltages. ``config``: the
settings, readable without python-control; ``design``: the sampled-time gains; ``limits``:
the bounds on the commanded ν̇, ω̇; ``cascaded``: the paper's dual-loop controller.

May import: ``model``, ``plants.base`` (the Reading it is given), python-control, numpy.
Never mujoco, the simulation loop or the sinks.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "config": ("ControllerConfig",),
    "cascaded": ("CascadedController", "OuterLoop", "InnerLoop"),
})
