"""A low-friction rectangle of floor (MuJoCo plant only), and the watcher that switches each
wheel's friction while its contact point is on a patch."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

from ddwmr_twin.errors import ScenarioError
from ddwmr_twin.model.names import SIDES
from ddwmr_twin.plants.base import Plant, Reading
from ddwmr_twin.sim.faults.base import MAX_TIME_S, Fault, ScheduleHooks, num, optional_duration, vec
from ddwmr_twin.sim.result import Event

__all__ = ["SlipPatch", "PatchWatcher", "patch_geom_name"]


def patch_geom_name(i: int) -> str:
    """Name of the visual geom of the patch that is fault ``i`` of the scenario."""
    return f"slip_patch_{i}"


@dataclass(frozen=True, kw_only=True)
class SlipPatch(Fault):
    """A rectangle of floor (axis-aligned) with low friction; MuJoCo plant only.

    While a wheel's contact point (the axle midpoint ± the half track, across the heading) is
    on the patch, that wheel's contact friction is the patch's: the twin switches the wheel
    geom's sliding friction (``model.geom_friction``; the wheels have contact priority 1 over
    the floor's 0, so theirs governs the contact) at every control tick, and back to
    ``wheel_friction`` off the patch. The floor stays one plane, so there is no seam or step
    at the patch's edge. The patch is drawn as a thin visual box (no collision).
    Overlapping patches: the first one listed owns the overlap.

    Attributes:
        center_m: centre (X, Y) in the world frame [m], each in [-4, 4] (the floor is ±5 m).
        size_m: side lengths along X and Y [m], each in (0, 2].
        friction: sliding friction coefficient on the patch [-], in (0, 10].
        time_s: when it becomes slippery [s] (default 0: from the start).
        duration_s: how long it stays slippery [s]; ``None``: to the end.
    """

    kind: ClassVar[str] = "slip_patch"
    keys: ClassVar[tuple[str, ...]] = ("type", "time_s", "center_m", "size_m", "friction",
                                       "duration_s")
    required: ClassVar[tuple[str, ...]] = ("center_m", "size_m")
    mujoco_only: ClassVar[bool] = True
    center_m: tuple[float, float]
    size_m: tuple[float, float]
    friction: float = 0.02
    time_s: float = 0.0
    duration_s: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center_m", vec("center_m", self.center_m, 2, -4.0, 4.0))
        object.__setattr__(self, "size_m", vec("size_m", self.size_m, 2, 0.0, 2.0,
                                               low_open=True))
        object.__setattr__(self, "friction", num("friction", self.friction, 0.0, 10.0,
                                                 low_open=True))
        object.__setattr__(self, "time_s", num("time_s", self.time_s, 0.0, MAX_TIME_S))
        object.__setattr__(self, "duration_s", optional_duration("duration_s",
                                                                 self.duration_s))

    def contains(self, x: float, y: float) -> bool:
        """Whether the floor point (x, y) [m] is on the patch."""
        (cx, cy), (sx, sy) = self.center_m, self.size_m
        return abs(x - cx) <= 0.5 * sx and abs(y - cy) <= 0.5 * sy

    def describe(self) -> str:
        (cx, cy), (sx, sy) = self.center_m, self.size_m
        return (f"low-friction patch (μ = {self.friction:g}) {sx:g} × {sy:g} m at "
                f"({cx:g}, {cy:g}) m")

    def start(self, schedule: ScheduleHooks, t: float) -> Event:
        # Slippery from now on; a wheel *entering* it is the event the metrics count.
        return Event(t, "slip_patch_on", f"{self.describe()} is slippery")


class PatchWatcher:
    """Sets each wheel's friction from the patch under it, tick by tick, and logs entries
    and exits.

    Args:
        patches: (index in the scenario's fault list, patch) pairs.
        half_track_m: W, for the wheel contact points [m].
    """

    def __init__(self, patches: list[tuple[int, SlipPatch]], *, half_track_m: float) -> None:
        self.patches = patches
        self._w = float(half_track_m)
        self._on_patch = [False] * len(patches)
        self._model: Any = None
        self._geoms: list[int] = []
        self._side: list[int] = []
        self._mu0: list[float] = []
        self._mu: list[float] = []

    def add_geoms(self, spec: Any) -> None:
        """MjSpec edit: a thin visual box per patch, just above the floor (no collision)."""
        import mujoco  # only for a MuJoCo plant, which has imported it already

        for i, f in self.patches:
            (cx, cy), (sx, sy) = f.center_m, f.size_m
            spec.worldbody.add_geom(
                name=patch_geom_name(i), type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.5 * sx, 0.5 * sy, 0.0005], pos=[cx, cy, 0.0005],
                contype=0, conaffinity=0, rgba=[0.35, 0.65, 0.95, 0.6])

    def bind(self, plant: Plant) -> None:
        """Find the wheel contact geoms of the plant's compiled model by name (the plant's
        ``names``: the paper robot's ``{side}_wheel_contact``, or a user's robot's); each must
        govern its floor contact (a priority above the floor's), or its friction would not
        be the contact's."""
        import mujoco  # only for a MuJoCo plant, which has imported it already

        model = plant.model  # type: ignore[attr-defined]
        names = getattr(plant, "names", None)
        per_side = ([geoms for _, geoms in names.contacts[:2]] if names is not None
                    else [(f"{side}_wheel_contact",) for side in SIDES])
        ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, g)
               for geoms in per_side for g in geoms]
        if not ids or min(ids) < 0:
            raise ScenarioError("the MuJoCo model has no wheel contact geoms for the slip "
                                f"patch ({', '.join(g for gs in per_side for g in gs)})")
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM,
                                  names.floor if names is not None else "floor")
        if floor >= 0 and any(model.geom_priority[g] <= model.geom_priority[floor]
                              for g in ids):
            raise ScenarioError(
                "slip_patch needs each wheel's contact geom to govern its contact with the "
                "floor (an MJCF priority above the floor's, as models/ddwmr.xml's have): "
                "otherwise MuJoCo takes the larger of the two frictions and the patch has no "
                "effect; give the wheel geoms priority=\"1\"")
        self._model = model
        self._geoms = ids
        self._side = [k for k, geoms in enumerate(per_side) for _ in geoms]
        self._mu0 = [float(model.geom_friction[g, 0]) for g in ids]
        self._mu = list(self._mu0)

    def watch(self, t: float, r: Reading, active: set[int], events: list[Event]) -> None:
        """Set the wheels' friction for the true pose ``r``; append entry/exit events."""
        w = self._w
        c, s = math.cos(r.theta_rad), math.sin(r.theta_rad)
        wheels = ((r.x_m + w * s, r.y_m - w * c), (r.x_m - w * s, r.y_m + w * c))
        under: list[SlipPatch | None] = [None, None]
        for j, (i, f) in enumerate(self.patches):
            is_active = i in active
            on = [side for side, (x, y) in zip(SIDES, wheels, strict=True)
                  if is_active and f.contains(x, y)]
            for side in on:
                k = SIDES.index(side)
                if under[k] is None:
                    under[k] = f
            if on and not self._on_patch[j]:
                events.append(Event(t, "slip_patch", f"{' and '.join(on)} wheel entered "
                                    f"the {f.describe()}"))
            elif not on and self._on_patch[j] and is_active:   # (an ending patch logs _end)
                events.append(Event(t, "slip_patch_exit",
                                    f"both wheels left the {f.describe()}"))
            self._on_patch[j] = bool(on)
        for j, k in enumerate(self._side):
            patch = under[k]
            mu = patch.friction if patch is not None else self._mu0[j]
            if mu != self._mu[j]:
                self._model.geom_friction[self._geoms[j], 0] = mu
                self._mu[j] = mu
