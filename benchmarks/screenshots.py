"""Screenshots of every kind of recording, with captions from the run's own JSON.

Each case is one command line of ``python -m ddwmr_twin`` that writes a Rerun recording and
its JSON; the recording is opened in the real Rerun web viewer (headless Chromium, through
``rrd-screenshot``) at its end, as a person opening the file first sees it, and saved as
``OUT/NAME.png``; ``OUT/NAME.txt`` is its caption (what ran, the verdict, the figures, the
warnings, taken from the JSON), and ``OUT/index.md`` shows them all, so a reviewer can look
at the recordings without a viewer.

A screenshot that comes back blank or half-loaded (the viewer had not received the whole
recording yet: a loaded machine) is taken again with twice the wait, up to ``--tries`` times;
one that never loads is said so in its caption.

Usage::

    python benchmarks/screenshots.py --out shots/                  # every case
    python benchmarks/screenshots.py --out shots/ --only eight fit # some
    python benchmarks/screenshots.py --list

``RRD_SCREENSHOT`` overrides the tool's path (default ``/work/shared/tools/rrd-screenshot``,
then ``../shared/tools/rrd-screenshot`` beside the repository); ``--wait`` the seconds the
page gets (90).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]

DASH = REPO / "examples" / "dash_then_rest.toml"

CASES: dict[str, tuple[str, list[str]]] = {
    "circle": ("run", ["circle"]),
    "eight": ("run", ["eight"]),
    "compare": ("run", ["circle", "--compare"]),
    # the 300 N push at 10 s, the recording cut at 10.12 s: the robot with its nose up and
    # its right wheel sliding sideways
    "push": ("run", ["fault_push", "--duration", "10.12"]),
    "analytic": ("run", ["eight", "--plant", "analytic"]),
    "step": ("run", ["step"]),
    "dash": ("run", [str(DASH)]),
    "study": ("study", ["eight", "--samples", "8", "--seed", "1", "--workers", "2",
                        "--no-progress"]),
    "controllers": ("compare-controllers", ["compare-controllers", "eight", "--controllers",
                                            "paper,kanayama,mpc", "--duration", "15",
                                            "--no-progress"]),
    "fit": ("fit", ["fit", "{log}", "--twin", "none"]),
    "replay": ("replay", ["replay", "{log}", "--params", "{toml}"]),
    # a user's robot (issue 19): MuJoCo's car from its own MJCF file, and the heavy base
    "car": ("run", [str(REPO / "tests" / "data" / "car" / "car_circle.toml")]),
    "heavy_base": ("run", [str(REPO / "scenarios" / "heavy_base_eight.toml")]),
    # a short tuning (issue 24): the starting and the tuned gains, the search's progress
    "tune": ("tune", ["tune", "eight", "--out", "{tmp}/tuned.toml", "--samples", "2",
                      "--validate-samples", "2", "--popsize", "3", "--generations", "1",
                      "--tune", "inner_poles", "--seed", "5", "--no-progress"]),
}
"""name → (kind, CLI arguments; ``{log}``/``{toml}``: the excitation log and its fit,
``{tmp}``: the script's scratch folder)."""


def _tool() -> str:
    for p in (os.environ.get("RRD_SCREENSHOT"), "/work/shared/tools/rrd-screenshot",
              str(REPO.parent / "shared" / "tools" / "rrd-screenshot")):
        if p and Path(p).is_file() and os.access(p, os.X_OK):
            return p
    sys.exit("screenshots: no rrd-screenshot found (set RRD_SCREENSHOT)")


def _f(v: Any, digits: int = 3) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return str(v)


def _warnings(m: dict[str, Any]) -> str:
    ws = m.get("warnings")
    if ws is None:
        return ""
    if not ws:
        return "warnings: none"
    return "warnings: " + "; ".join(f"{w['kind']} {_f(w['value'])} {w['unit']} at "
                                    f"{w['time_s']:.2f} s" for w in ws)


def _run_caption(m: dict[str, Any]) -> list[str]:
    motors = f" ({m['actuator']} motors)" if m.get("actuator") else ""
    step = (f", physics step {_f(m['physics_timestep_s'])} s"
            if m.get("physics_timestep_s") is not None else "")
    head = (f"{m['scenario']} on the {m['plant']} plant{motors}, {m['sim_time_s']:g} s at "
            f"{m['control_rate_hz']:g} Hz{step}")
    lines = [head]
    if "verdict" in m:
        v, r = m["verdict"], m["rrmse_percent"]
        lines.append(f"tracking: {'yes' if m['tracking'] else 'NO'}; RRMSE X/Y/θ "
                     f"{_f(r['x'])}/{_f(r['y'])}/{_f(r['theta'])} %; heading RMSE "
                     f"{_f(m['rmse']['theta_rad'])} rad; worst error after "
                     f"{v['window_start_s']:g} s {_f(v['max_tracking_error_m'])} m at "
                     f"{_f(v['max_tracking_error_time_s'])} s (limit "
                     f"{_f(v['max_tracking_error_limit_m'])} m); final "
                     f"{_f(v['final_error_m'])} m")
    if "step_response" in m:
        s = m["step_response"]
        lines.append(f"step {s['step_voltage_v']:g} V: peak ν {_f(s['v_peak'])} m/s/V, "
                     f"peak ω {_f(s['omega_peak'])} rad/s/V")
    if "agreement" in m:
        a = m["agreement"]
        lines.append(f"twin vs analytic: position RMS {_f(a['position_rms_m'])} m, max "
                     f"{_f(a['position_max_m'])} m")
    for e in (m.get("faults") or {}).get("events", []):
        lines.append(f"fault {e['kind']} at {e['time_s']:g} s: peak deviation "
                     f"{_f(e['peak_position_error_m'])} m at {e['peak_time_s']:g} s")
    lines.append(_warnings(m))
    return [ln for ln in lines if ln]


def _study_caption(s: dict[str, Any]) -> list[str]:
    r = s.get("rrmse_percent") or {}
    out = [f"Monte Carlo study of {s['scenario']} on {s['plant']}: {s['samples']} samples "
           f"±{100 * s['spread']:g} % ({s['distribution']}, seed {s['seed']}), "
           f"{round((s['stable_fraction'] or 0) * s['samples'])}/{s['samples']} stable"]
    if r:
        out.append("RRMSE median [max] X/Y/θ: " + ", ".join(
            f"{_f(r[a]['median'])} [{_f(r[a]['max'])}] %" for a in ("x", "y", "theta")))
    return out


def _controllers_caption(s: dict[str, Any]) -> list[str]:
    out = [f"controllers on {s['scenario']} ({s['plant']}): " + ", ".join(s["controllers"])]
    for name, c in s["controllers"].items():
        if c.get("diverged"):
            out.append(f"{name}: diverged ({c.get('error')})")
            continue
        out.append(f"{name}: position RMSE {_f(c['rmse']['position_m'])} m, RRMSE X/Y/θ "
                   f"{_f(c['rrmse_percent']['x'])}/{_f(c['rrmse_percent']['y'])}/"
                   f"{_f(c['rrmse_percent']['theta'])} %; {_warnings(c)}")
    return out


def _fit_caption(f: dict[str, Any]) -> list[str]:
    log = f.get("log", {})
    out = [f"fit of {Path(str(log.get('path', 'log'))).name}: {log.get('samples')} samples"]
    res = f.get("residual_rms") or {}
    if res:
        out.append("residual RMS (fitted): " + ", ".join(
            f"{k} {_f(v['fit'])}" for k, v in list(res.items())[:4]))
    return out


def _replay_caption(r: dict[str, Any]) -> list[str]:
    out = [f"replay of {Path(str(r['log']['path'])).name} on the {r['plant']} twin "
           f"(step {_f(r.get('physics_timestep_s'))} s)"]
    for label, run in r["runs"].items():
        d = run["differences"]
        ws = d.get("wheel_speed_right_rad_s", {})
        out.append(f"{label} ({run['parameters']}): wheel speed right RMS {_f(ws.get('rms'))} "
                   f"rad/s ({_f(ws.get('rms_percent_of_peak'))} % of peak)")
    return out


def _tune_caption(t: dict[str, Any]) -> list[str]:
    v, obj = t["validation"], t["objective"]
    out = [f"tuning of {t.get('scenario', '?')}: {'accepted' if t['accepted'] else 'refused'}"
           f"; objective {obj['name']} on {t['held_out']['samples']} held-out samples "
           f"{_f(v['start']['summary']['objective'])} -> "
           f"{_f(v['tuned']['summary']['objective'])} {obj['unit']}"]
    out += [f"refused: {r}" for r in t.get("reasons") or ()]
    return out


CAPTION = {"run": _run_caption, "tune": _tune_caption, "study": _study_caption,
           "compare-controllers": _controllers_caption, "fit": _fit_caption,
           "replay": _replay_caption}


def _blank(png: Path) -> bool:
    """The screenshot shows no recording, or only part of it (the viewer was still loading
    it: a loaded machine): under 1.5 % of the page is dark (measured: a loaded dashboard
    2.8–3.8 %, an empty viewer 0.8 %), or the viewer still shows its receive latency
    ("143 s latency") in the top bar beside the rasterizer note, as it does while data is
    arriving (3.5–4 % of that box dark; 0 once everything is in)."""
    import matplotlib.image as mpimg  # lazy: only when judging a shot

    img = mpimg.imread(str(png))[:, :, :3]
    grey = img.mean(axis=2)
    h, w = grey.shape
    latency = grey[int(0.008 * h):int(0.026 * h), int(0.14 * w):int(0.25 * w)]
    return float((grey < 0.5).mean()) < 0.015 or float((latency < 0.6).mean()) > 0.01


def _shoot(tool: str, rrd: Path, png: Path, wait_s: float, tries: int, size: str) -> str:
    """rrd-screenshot until a non-blank PNG (the wait doubled each try); returns a note."""
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    for k in range(tries):
        w = wait_s * 2**k
        out = subprocess.run([tool, str(rrd), str(png), f"{w:g}", size], env=env,
                             capture_output=True, text=True)
        if out.returncode == 0 and png.is_file() and not _blank(png):
            return f"after {w:g} s"
        why = "blank" if png.is_file() else (out.stderr.strip().splitlines() or ["failed"])[-1]
        print(f"    try {k + 1}: {why}", flush=True)
    return "FAILED (blank or no screenshot): judge this one in a viewer"


def _cli(args: list[str]) -> None:
    done = subprocess.run([sys.executable, "-m", "ddwmr_twin", *args], capture_output=True,
                          text=True)
    if done.returncode not in (0, 1):      # 1: a run that did not track is still recorded
        sys.exit(f"screenshots: python -m ddwmr_twin {' '.join(args)} failed "
                 f"({done.returncode}): {done.stderr.strip()}")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("shots"), help="output folder (shots/)")
    p.add_argument("--only", nargs="*", help=f"cases: {', '.join(CASES)}")
    p.add_argument("--list", action="store_true", help="list the cases and exit")
    p.add_argument("--wait", type=float, default=float(os.environ.get("WAIT_S", 90)),
                   help="seconds the page gets to render (default 90)")
    p.add_argument("--tries", type=int, default=3, help="tries per blank screenshot (3)")
    p.add_argument("--size", default="1600x1000", help="viewport WIDTHxHEIGHT")
    p.add_argument("--prefix", default="", help="prefix of the PNG names (docs: screenshot-)")
    args = p.parse_args()
    if args.list:
        for name, (kind, argv) in CASES.items():
            print(f"{name:<12} {kind:<20} python -m ddwmr_twin {' '.join(argv)}")
        return 0
    names = args.only or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        sys.exit(f"screenshots: unknown case(s) {', '.join(unknown)}; accepted: "
                 f"{', '.join(CASES)}")
    tool = _tool()
    args.out.mkdir(parents=True, exist_ok=True)
    index = ["# Recordings, as the viewer first shows them", ""]
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        log, toml = tmp / "exc.csv", tmp / "fit.toml"
        if any(CASES[n][0] in ("fit", "replay") for n in names):
            _cli(["excitation", "--duration", "10", "--log", str(log), "--quiet"])
            _cli(["fit", str(log), "--twin", "none", "--toml", str(toml), "--quiet"])
        for name in names:
            kind, argv = CASES[name]
            argv = [a.format(log=log, toml=toml, tmp=tmp) for a in argv]
            rrd, js = tmp / f"{name}.rrd", tmp / f"{name}.json"
            print(f"{name}: python -m ddwmr_twin {' '.join(argv)}", flush=True)
            _cli([*argv, "--record", str(rrd), "--json", str(js), "--quiet"])
            caption = CAPTION[kind](json.loads(js.read_text(encoding="utf-8")))
            png = args.out / f"{args.prefix}{name}.png"
            if rrd.is_file():
                note = _shoot(tool, rrd, png, args.wait, args.tries, args.size)
            else:                          # a refused tuning writes no recording
                note = "no recording was written (see the caption)"
            text = "\n".join([f"python -m ddwmr_twin {' '.join(argv)} --record {name}.rrd",
                              *caption, f"screenshot: {note}"])
            (args.out / f"{args.prefix}{name}.txt").write_text(text + "\n", encoding="utf-8")
            index += [f"## {name}", "", f"![{name}]({png.name})", "", "```text", text, "```",
                      ""]
            print(f"  {png} ({note})", flush=True)
    (args.out / "index.md").write_text("\n".join(index), encoding="utf-8")
    print(f"wrote {args.out / 'index.md'}")
    return 0


if __name__ == "__main__":
    if shutil.which("chromium") is None and not Path("/usr/bin/chromium").exists():
        print("screenshots: rrd-screenshot installs chromium on first use", file=sys.stderr)
    raise SystemExit(main())
