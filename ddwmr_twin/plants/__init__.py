"""The simulated robots behind one interface (:class:`~ddwmr_twin.plants.base.Plant`):
terminal voltages in; pose, wheel speeds and currents out. ``analytic``: the paper's model,
the oracle; ``mujoco/``: the MuJoCo twin with its DC-motor layer.

May import: ``model``, ``errors``, numpy, scipy, mujoco (only under ``mujoco/``). Never the
controllers, the simulation loop or the sinks.
"""

from ddwmr_twin._lazy import exports

__all__, __getattr__, __dir__ = exports(__name__, {
    "base": ("Plant", "Pose", "Reading"),
    "analytic": ("AnalyticPlant",),
    "mujoco.plant": ("MujocoPlant",),
})
