"""Your robot, not only the paper's (issue 19): the figures of docs/robots.md, measured.

    PYTHONPATH=. python benchmarks/robots.py [--skip-fit]

Prints, for the paper's robot (models/ddwmr.xml), MuJoCo's example car (tests/data/car) and
the hand-written heavy base (models/heavy_base.xml):

1. the design model derived from each file against MuJoCo's own figures on the unchanged
   file (``mj_forward``, the mass matrix): the largest difference;
2. tracking from rest (the paper's eight, the car's 0.3 m circle, the heavy base's eight):
   steady position error and the twin against the analytic model of the derived
   parameters, beside the limits of the issue;
3. the paper's robot through the general front end (``--robot models/ddwmr.xml``) against
   its own builder;
4. a copy of the car with one wheel axis written the other way against the original;
5. ``fit --robot`` on a 2 kHz excitation log of a car drawn ±20 % off nominal: the largest
   error of a parameter the log determines, and the fit's wall time.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

import ddwmr_twin as dt
from ddwmr_twin.api import compare_plants
from ddwmr_twin.plants.mujoco.robot.derive import derive
from ddwmr_twin.plants.mujoco.robot.source import RobotSource

ROOT = Path(__file__).resolve().parent.parent
CAR = ROOT / "tests" / "data" / "car" / "car.xml"
HEAVY = ROOT / "models" / "heavy_base.xml"
PAPER = ROOT / "models" / "ddwmr.xml"
ROBOTS = {"paper": (PAPER, "chassis", ("right_wheel", "left_wheel"), "caster"),
          "car": (CAR, "car", ("right", "left"), "front wheel"),
          "heavy_base": (HEAVY, "base", ("wheel_right_joint", "wheel_left_joint"),
                         "caster_left_ball")}
RUNS = {"paper": "eight", "car": str(ROOT / "tests" / "data" / "car" / "car_circle.toml"),
        "heavy_base": "heavy_base_eight"}


def _subtree(m, root):
    out = [root]
    for b in range(root + 1, m.nbody):
        if m.body_parentid[b] in out:
            out.append(b)
    return out


def mujoco_own(path, chassis_name, wheels, caster_name) -> dict[str, float]:
    """The figures from MuJoCo alone on the file (no code of the twin)."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    obj = mujoco.mjtObj
    chassis = mujoco.mj_name2id(m, obj.mjOBJ_BODY, chassis_name)
    j = [mujoco.mj_name2id(m, obj.mjOBJ_JOINT, w) for w in wheels]
    wb = [int(m.jnt_bodyid[k]) for k in j]
    group = [b for b in _subtree(m, chassis) if b not in wb]
    anchors = np.array([d.xanchor[k] for k in j])
    mid = anchors.mean(axis=0)
    left = (anchors[1] - anchors[0]) / np.linalg.norm(anchors[1] - anchors[0])
    fwd = np.cross(left, [0.0, 0.0, 1.0])
    mass = float(m.body_mass[group].sum())
    com = (m.body_mass[group, None] * d.xipos[group]).sum(axis=0) / mass
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    dof = int(m.jnt_dofadr[int(m.body_jntadr[chassis])])
    total = float(m.body_subtreemass[chassis])
    c_all, o = d.subtree_com[chassis], d.xpos[chassis]
    yaw = (full[dof + 5, dof + 5] - total * np.sum((c_all - o)[:2] ** 2)
           + total * np.sum((c_all - mid)[:2] ** 2))
    caster = mujoco.mj_name2id(m, obj.mjOBJ_GEOM, caster_name)
    out = {"chassis_mass_kg": mass, "com_offset_m": float((com - mid) @ fwd),
           "half_track_m": 0.5 * float(np.linalg.norm(anchors[1] - anchors[0])),
           "caster_distance_m": float((d.geom_xpos[caster] - mid) @ fwd),
           "total_mass_kg": total, "total_yaw_inertia_kgm2": float(yaw)}
    for side, k, b in zip(("right", "left"), j, wb, strict=True):
        w = int(m.jnt_dofadr[k])
        tyre = [g for g in range(m.ngeom) if m.geom_bodyid[g] == b and m.geom_contype[g]]
        out[f"{side}.wheel_mass_kg"] = float(m.body_mass[b])
        out[f"{side}.wheel_inertia_kgm2"] = float(full[w, w])
        out[f"{side}.wheel_radius_m"] = float(m.geom_size[tyre[0], 0])
    return out


def twin_figures(p) -> dict[str, float]:
    out = {k: getattr(p, k) for k in ("chassis_mass_kg", "com_offset_m", "half_track_m",
                                      "caster_distance_m", "total_mass_kg",
                                      "total_yaw_inertia_kgm2")}
    for side in ("right", "left"):
        s = p.side(side)
        for k in ("wheel_mass_kg", "wheel_inertia_kgm2", "wheel_radius_m"):
            out[f"{side}.{k}"] = getattr(s, k)
    return out


def derived_vs_mujoco() -> None:
    print("1. design model derived from the file vs MuJoCo's own figures (mj_forward, mass "
          "matrix), largest |difference|:")
    for name, (path, chassis, wheels, caster) in ROBOTS.items():
        robot = derive(RobotSource(path, chassis, wheels))
        a, b = twin_figures(robot.params), mujoco_own(path, chassis, wheels, caster)
        worst = max(b, key=lambda k: abs(a[k] - b[k]))
        print(f"   {name:<11} {len(b)} figures, largest difference {abs(a[worst] - b[worst]):.1e} "
              f"({worst}); mass {a['total_mass_kg']:.4g} kg, yaw inertia "
              f"{a['total_yaw_inertia_kgm2']:.4g} kg·m², r_W {a['right.wheel_radius_m']:.4g} m, "
              f"W {a['half_track_m']:.4g} m")


def tracking() -> None:
    print("2. tracking from rest; twin vs analytic model of the derived parameters "
          "(limits: steady ≤ 5 mm; twin–analytic ≤ max(5 mm, 2 % of the path's size)):")
    print(f"   {'robot':<11}{'scenario':<18}{'steady RMS':>11}{'steady max':>11}"
          f"{'twin-an. RMS':>13}{'twin-an. max':>13}{'limit':>8}{'wall':>8}")
    for name, scenario in RUNS.items():
        sc = dt.load_scenario(scenario)
        t0 = time.perf_counter()
        twin, _, agr = compare_plants(sc)
        wall = time.perf_counter() - t0
        m = dt.scenario_metrics(sc, twin)
        size = max(np.ptp(twin.x_ref_m), np.ptp(twin.y_ref_m))
        limit = max(5e-3, 0.02 * size)
        ok = m["steady_rmse"]["position_m"] <= 5e-3 and agr["position_max_m"] <= limit
        print(f"   {name:<11}{sc.name:<18}{1e3 * m['steady_rmse']['position_m']:>8.3f} mm"
              f"{1e3 * m['steady_max']['position_m']:>8.3f} mm"
              f"{1e3 * agr['position_rms_m']:>10.3f} mm{1e3 * agr['position_max_m']:>10.3f} mm"
              f"{1e3 * limit:>5.1f} mm{wall:>7.1f} s  {'ok' if ok else 'FAILS'}")


def paper_through_the_front_end() -> None:
    sc = dt.load_scenario("eight")
    general = dt.load_scenario("eight", robot={"model": str(PAPER)})
    a, b = dt.run(sc), dt.run(general)
    gap = np.hypot(a.x_m - b.x_m, a.y_m - b.y_m).max()
    dth = np.abs(a.theta_rad - b.theta_rad).max()
    print(f"3. the paper's eight, models/ddwmr.xml through the general front end vs its own "
          f"builder: position max {gap * 1e6:.3g} µm, heading max {dth:.2g} rad "
          f"(bit-identical: {bool(np.array_equal(a.x_m, b.x_m))})")


def flipped_copy() -> None:
    text = CAR.read_text()
    old = '<body name="left wheel" pos="-.07 .06 0" zaxis="0 1 0">'
    with tempfile.TemporaryDirectory() as tmp:
        flipped = Path(tmp) / "car_flipped.xml"
        flipped.write_text(text.replace(old, old.replace('zaxis="0 1 0"', 'zaxis="0 -1 0"')))
        out = []
        for model in (CAR, flipped):
            sc = dt.load_scenario(RUNS["car"], robot={"model": str(model), "chassis": "car",
                                                     "wheels": ["right", "left"]})
            r = dt.run(sc)
            out.append((r, dt.scenario_metrics(sc, r)))
    (a, ma), (b, mb) = out
    rel = abs(mb["rmse"]["position_m"] / ma["rmse"]["position_m"] - 1.0)
    gap = np.hypot(a.x_m - b.x_m, a.y_m - b.y_m).max()
    print(f"4. the car with its left wheel axis written −y vs +y, 30 s circle: position RMSE "
          f"{1e3 * ma['rmse']['position_m']:.4f} vs {1e3 * mb['rmse']['position_m']:.4f} mm "
          f"({100 * rel:.3g} %), paths {gap * 1e3:.3g} mm apart at most (limit 1 %)")


def fit_the_car() -> None:
    from ddwmr_twin.calibration.logs import log_from_result
    from ddwmr_twin.calibration.parameters import value_of
    from ddwmr_twin.calibration.refine import fit_twin
    from ddwmr_twin.calibration.trials import drawn_robot, fit_target

    path = ROOT / "tests" / "data" / "car" / "car_excitation.toml"
    sc = dt.load_scenario(path)
    truth = drawn_robot(21, spread=0.2, base=sc.params)
    log = log_from_result(dt.run(sc, params=truth))
    t0 = time.perf_counter()
    f = fit_twin(log, start=sc.params, robot=sc.robot)
    wall = time.perf_counter() - t0
    errs = {n: f.estimate[n] / fit_target(truth, n, start=sc.params) - 1.0 for n in f.free}
    determined = {n: e for n, e in errs.items() if n not in f.poorly_determined}
    worst = max(determined, key=lambda n: abs(determined[n]))
    raw = {n: f.refinement["analytic_estimate"][n] / fit_target(truth, n, start=sc.params)
           - 1.0 for n in determined}
    raw_worst = max(raw, key=lambda n: abs(raw[n]))
    print(f"5. fit --robot car.xml on a 6 s, 2 kHz log of a car drawn ±20 % off nominal: "
          f"refinement on the twin {'accepted' if f.refinement['accepted'] else 'REFUSED'}; "
          f"largest error of the {len(determined)} parameters the log determines "
          f"{100 * abs(determined[worst]):.2f} % ({worst}); the analytic fit alone "
          f"{100 * abs(raw[raw_worst]):.2f} % ({raw_worst}); poorly determined: "
          f"{', '.join(f.poorly_determined) or 'none'}; fit {wall:.1f} s; "
          f"chassis mass held at {value_of(f.params, 'chassis_mass_kg'):.4g} kg")


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--skip-fit", action="store_true", help="leave out the fit (item 5)")
    args = p.parse_args()
    print(f"mujoco {mujoco.__version__}; load {os.getloadavg()[0]:.1f} at the start")
    derived_vs_mujoco()
    tracking()
    paper_through_the_front_end()
    flipped_copy()
    if not args.skip_fit:
        fit_the_car()
    print(f"load {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
