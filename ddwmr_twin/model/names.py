"""Plain-string names of the choices a scenario makes, importable without any heavy library.

The modules that implement each choice check their own tables against these names (the
MuJoCo model against :data:`INTEGRATOR_NAMES`, the actuator layer against
:data:`ACTUATOR_NAMES`), so the scenario parser can validate a file without importing mujoco.
"""

from __future__ import annotations

__all__ = ["PLANT_NAMES", "ACTUATOR_NAMES", "INTEGRATOR_NAMES", "MODE_NAMES",
           "REFERENCE_TYPES", "CONTROLLER_TYPES", "INNER_DESIGNS", "VELOCITY_FEEDBACKS", "SIDES",
           "DEFAULT_INTEGRATOR", "DEFAULT_TIMESTEP_S"]

PLANT_NAMES = ("mujoco", "analytic")
"""``mujoco``: the MuJoCo twin; ``analytic``: the paper's model (eq. 1–4)."""
ACTUATOR_NAMES = ("native", "plugin", "python")
"""Actuator layers of the MuJoCo plant: ``plugin`` (ours, as a MuJoCo actuator plugin in C),
``python`` (ours, in Python: the reference and the fallback) and ``native`` (MuJoCo's
dcmotor)."""
INTEGRATOR_NAMES = ("euler", "implicit", "implicitfast", "rk4")
"""MuJoCo integrators."""
DEFAULT_INTEGRATOR = "rk4"
"""The MuJoCo plant's default integrator, chosen with :data:`DEFAULT_TIMESTEP_S` as the
cheapest setting inside the accuracy budget (docs/model.md §2, ``benchmarks/timestep.py``)."""
DEFAULT_TIMESTEP_S = 2e-3
"""The MuJoCo plant's default physics timestep [s] (one step per period at 500 Hz)."""
MODE_NAMES = ("tracking", "open_loop")
"""Scenario modes: closed-loop tracking or an open-loop voltage profile."""
REFERENCE_TYPES = ("circle", "eight", "lissajous", "spline")
"""Reference trajectory types of a tracking scenario."""
CONTROLLER_TYPES = ("paper", "kanayama", "mpc")
"""Built-in controllers (``[controller] type``): the paper's cascaded controller, Kanayama's
kinematic law over the same inner loop, the nonlinear MPC; a user's is ``module:Class`` or
``file.py:Class``."""
INNER_DESIGNS = ("place", "lqr")
"""Design methods of the inner loop."""
VELOCITY_FEEDBACKS = ("model", "command", "measured")
"""Speed sources of the outer loop's Ẋ, Ẏ."""
SIDES = ("right", "left")
"""Drive sides, in the order of every (right, left) pair."""
