"""The layering the package promises (docs/architecture.md), read from its own imports: the
controllers see a ``model.reading.Reading`` and never reach into the plants; the sensor
``Reading`` is one class wherever it is imported from."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "ddwmr_twin"


def _imports(path: Path) -> set[str]:
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
    return out


def test_controllers_import_nothing_of_the_plants_or_the_simulation():
    bad = {}
    for path in sorted((PACKAGE / "controllers").rglob("*.py")):
        hits = sorted(m for m in _imports(path)
                      if m.startswith(("ddwmr_twin.plants", "ddwmr_twin.sim", "mujoco")))
        if hits:
            bad[path.name] = hits
    assert bad == {}


def test_the_model_layer_imports_nothing_above_it():
    above = ("ddwmr_twin.plants", "ddwmr_twin.controllers", "ddwmr_twin.sim",
             "ddwmr_twin.studies", "ddwmr_twin.sinks", "ddwmr_twin.cli")
    bad = {p.name: sorted(m for m in _imports(p) if m.startswith(above))
           for p in sorted((PACKAGE / "model").rglob("*.py"))}
    assert {k: v for k, v in bad.items() if v} == {}


def test_reading_is_one_class_under_both_import_paths():
    from ddwmr_twin.controllers.base import Reading as seen_by_controllers
    from ddwmr_twin.model.reading import Reading
    from ddwmr_twin.plants.base import Reading as made_by_plants

    assert Reading is seen_by_controllers is made_by_plants
    assert Reading._fields == ("x_m", "y_m", "theta_rad", "wheel_speed_right_rad_s",
                               "wheel_speed_left_rad_s", "current_right_a", "current_left_a")


def test_the_plants_import_nothing_of_the_layers_above_them():
    """The plants (the batch of MuJoCo plants a study steps together included) know nothing
    of the controllers, the simulation loop, the studies or the sinks: the loops drive them."""
    above = ("ddwmr_twin.controllers", "ddwmr_twin.sim", "ddwmr_twin.studies",
             "ddwmr_twin.sinks", "ddwmr_twin.cli", "ddwmr_twin.calibration",
             "ddwmr_twin.tuning")
    bad = {str(p.relative_to(PACKAGE)): sorted(m for m in _imports(p) if m.startswith(above))
           for p in sorted((PACKAGE / "plants").rglob("*.py"))}
    assert {k: v for k, v in bad.items() if v} == {}
