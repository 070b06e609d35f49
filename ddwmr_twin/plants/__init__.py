"""The simulated robots behind one interface (:class:`~ddwmr_twin.plants.base.Plant`):
terminal voltages in; pose, wheel speeds and currents out. ``analytic``: the paper's model,
the oracle; ``mujoco/``: the MuJoCo twin with its DC-motor layer.

May import: ``model``, ``errors``, numpy, scipy, mujoco (only under ``mujoco/``). Never the
controllers, the simulation loop or the sinks.
"""

from typing import TYPE_CHECKING

from ddwmr_twin._lazy import exports

if TYPE_CHECKING:  # pragma: no cover - for editors; the map below is what runs
    from ddwmr_twin.plants.analytic import AnalyticPlant as AnalyticPlant
    from ddwmr_twin.plants.base import Plant as Plant
    from ddwmr_twin.plants.base import Pose as Pose
    from ddwmr_twin.plants.base import Reading as Reading
    from ddwmr_twin.plants.mujoco.plant import MujocoPlant as MujocoPlant

__all__, __getattr__, __dir__ = exports(__name__, {
    "base": ("Plant", "Pose", "Reading"),
    "analytic": ("AnalyticPlant",),
    "mujoco.plant": ("MujocoPlant",),
})
