"""The robot files of the tests: MuJoCo's example car (``tests/data/car``), the hand-written
heavy base and the paper's robot (``models/``), and variants of the car made by editing its
text (a flipped axis, bad files)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CAR_DIR = Path(__file__).resolve().parent / "data" / "car"
CAR = CAR_DIR / "car.xml"
CAR_CIRCLE = CAR_DIR / "car_circle.toml"
CAR_EXCITATION = CAR_DIR / "car_excitation.toml"
HEAVY = ROOT / "models" / "heavy_base.xml"
HEAVY_EIGHT = ROOT / "scenarios" / "heavy_base_eight.toml"
PAPER = ROOT / "models" / "ddwmr.xml"

CAR_TEXT = CAR.read_text()
LEFT_WHEEL = '<body name="left wheel" pos="-.07 .06 0" zaxis="0 1 0">'
RIGHT_WHEEL = '<body name="right wheel" pos="-.07 -.06 0" zaxis="0 1 0">'
WHEEL_GEOM = '<geom type="cylinder" size=".03 .01" rgba=".5 .5 1 1"/>'


def car_variant(tmp: Path, name: str, *edits: tuple[str, str]) -> Path:
    """A copy of the car in ``tmp`` with each (old, new) text replaced (old must occur)."""
    text = CAR_TEXT
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp / f"{name}.xml"
    path.write_text(text)
    return path


def car_scenario(tmp: Path, model: Path, *, wheels: tuple[str, str] | None = ("right", "left"),
                 chassis: str | None = "car", extra: str = "") -> Path:
    """The car's circle scenario on ``model`` (and ``[robot]`` names), as a file in ``tmp``."""
    text = CAR_CIRCLE.read_text()
    head = ['model = "' + str(model) + '"']
    if chassis is not None:
        head.append(f'chassis = "{chassis}"')
    if wheels is not None:
        head.append(f'wheels = ["{wheels[0]}", "{wheels[1]}"]')
    block = "[robot]\n" + "\n".join(head) + "\n"
    start = text.index("[robot]")
    end = text.index("\n\n", start)
    path = tmp / f"{model.stem}_circle.toml"
    path.write_text(text[:start] + block + text[end + 1:] + extra)
    return path
