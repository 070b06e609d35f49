"""``tune`` on the paper's set-ups and on robots off the paper: tuned against the paper's poles
on held-out plant samples, beside the MPC on the same samples and the best transient any
controller can have; the tuning's time on this machine.

Run from the repository root::

    PYTHONPATH=. python benchmarks/tune.py [--cases circle,eight,heavy,calibrated]
        [--budget MIN] [--samples N] [--workers 2] [--validate-samples 50] [--json PATH]

Per case, the user's commands (in a scratch folder):

1. ``python -m ddwmr_twin tune CASE --out tuned.toml --samples N --seed 0 --workers W
   --budget MIN --json report.json`` (±10 % on the paper's eight drive parameters per side,
   uniform; objective ``rrmse``); its wall time and the load average around it;
2. from the report: the starting (paper's) and the tuned gains on the nominal plant and on
   the M held-out samples (mean / p95 / max of RRMSE X, Y, θ and of the position RMSE, the
   objective, the stable count, the inner loop's worst margins);
3. the MPC (``controller = "mpc"``, default options) on the same nominal plant and the same M
   held-out samples (:func:`~ddwmr_twin.studies.compare.compare_controllers`);
4. the transient bound (as ``benchmarks/mpc_solve.py --bound``, for the case's own plant and
   start): the open-loop voltages minimising ∫|p − p_ref|² dt over the first 3 s (IPOPT, 150
   steps of 20 ms, the MPC's voltage, traction and acceleration bounds), simulated on the
   analytic plant: no controller within those bounds has a lower position RMSE over the run.

Cases: ``circle`` and ``eight`` (the paper's, MuJoCo twin); ``heavy`` (the built-in
``heavy_payload_mismatch``: the eight with 25 kg on the chassis, the controller designed on
Table 2; plugin motors so that its studies run batched); ``calibrated`` (a robot drawn ±20 %
off Table 2, seed 3, its 20 s excitation log through the realistic sensors, ``fit`` of that
log, then the eight tuned on ``--params fitted.toml``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

CASES = ("circle", "eight", "heavy", "calibrated")


def _cli(args: list[str], cwd: Path) -> tuple[float, tuple[float, float], float]:
    """Run ``python -m ddwmr_twin ARGS`` in ``cwd``; its wall time [s], the 1-minute load
    average before and after, and the CPU time of it and its worker processes [s]."""
    load0 = os.getloadavg()[0]
    cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
    subprocess.run([sys.executable, "-m", "ddwmr_twin", *args], cwd=cwd, check=True, env=env,
                   stdout=subprocess.PIPE)
    cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return time.perf_counter() - t0, (load0, os.getloadavg()[0]), cpu


def _scenario_file(case: str, work: Path) -> tuple[Path, list[str]]:
    """The case's scenario file in ``work`` and the extra tune options it needs."""
    from ddwmr_twin.io.resources import scenario_dir

    src = {"circle": "circle", "eight": "eight", "heavy": "heavy_payload_mismatch",
           "calibrated": "eight"}[case]
    text = (scenario_dir() / f"{src}.toml").read_text(encoding="utf-8")
    if case == "heavy":
        text = text.replace('actuator = "python"', 'actuator = "plugin"')
    path = work / f"{case}.toml"
    path.write_text(text, encoding="utf-8")
    if case != "calibrated":
        return path, []
    from ddwmr_twin.calibration.parameters import parameters_table
    from ddwmr_twin.calibration.trials import drawn_robot
    from ddwmr_twin.io.params_toml import write_parameters_toml

    truth = drawn_robot(3, spread=0.2)
    write_parameters_toml(work / "truth.toml", {k: v for k, v in parameters_table(truth).items()
                                                 if v is not None})
    _cli(["excitation", "--params", "truth.toml", "--sensors", "realistic", "--log",
          "robot.csv", "--quiet"], work)
    _cli(["fit", "robot.csv", "--toml", "fitted.toml", "--quiet"], work)
    return path, ["--params", "fitted.toml"]


def _spread(vals: list[float]) -> dict[str, float] | None:
    a = np.array([v for v in vals if v is not None], dtype=float)
    if a.size == 0:
        return None
    return {"mean": float(a.mean()), "p95": float(np.percentile(a, 95.0)), "max": float(a.max())}


def _mpc(case_file: Path, params: list[str], report: dict[str, Any], workers: int
         ) -> dict[str, Any]:
    """The MPC on the case's nominal plant and held-out samples (same spec as the report)."""
    import dataclasses

    from ddwmr_twin.io.params_toml import read_parameters_file
    from ddwmr_twin.model.uncertainty import UncertaintySpec
    from ddwmr_twin.sim.scenario import load_scenario
    from ddwmr_twin.studies.compare import compare_controllers
    from ddwmr_twin.studies.runner import process_executor

    sc = load_scenario(case_file)
    if params:
        sc = sc.with_changes(params=sc.params.with_overrides(
            read_parameters_file(case_file.parent / params[1])))
    sc = sc.with_changes(controller=dataclasses.replace(sc.controller, type="mpc",
                                                        options={}))
    u = report["uncertainty"]
    spec = UncertaintySpec(spread=u["spread"], distribution=u["distribution"],
                           sampler=u["sampler"], parameters=tuple(u["parameters"]),
                           chassis=u["chassis"], payload_kg=u["payload_kg"],
                           samples=report["held_out"]["samples"],
                           seed=report["held_out"]["seed"],
                           max_final_error_m=u["max_final_error_m"])
    t0 = time.perf_counter()
    with process_executor(workers) as pool:
        cmp = compare_controllers(sc, ["mpc"], spec=spec, executor=pool)
    nominal = cmp.nominal["mpc"]["metrics"]
    rows = cmp.samples["mpc"]
    fig = [r["metrics"] or {} for r in rows]

    def get(m: dict[str, Any], a: str, b: str) -> float | None:
        v = (m.get(a) or {}).get(b)
        return v if isinstance(v, float) and math.isfinite(v) else None

    score = [0.5 * (get(m, "rrmse_percent", "x") + get(m, "rrmse_percent", "y"))
             for m, r in zip(fig, rows, strict=True) if r["stable"]]
    return {"nominal": {"rrmse_x": get(nominal, "rrmse_percent", "x"),
                        "rrmse_y": get(nominal, "rrmse_percent", "y"),
                        "rrmse_theta": get(nominal, "rrmse_percent", "theta"),
                        "position_rmse_m": get(nominal, "rmse", "position_m")},
            "stable": sum(1 for r in rows if r["stable"]), "samples": len(rows),
            "score": _spread(score),
            "rrmse_x": _spread([get(m, "rrmse_percent", "x") for m in fig]),
            "rrmse_y": _spread([get(m, "rrmse_percent", "y") for m in fig]),
            "rrmse_theta": _spread([get(m, "rrmse_percent", "theta") for m in fig]),
            "position_rmse_m": _spread([get(m, "rmse", "position_m") for m in fig]),
            "wall_s": time.perf_counter() - t0}


def _bound(case_file: Path, params: list[str]) -> dict[str, Any]:
    """The best transient of the case's start within the MPC's bounds (module doc, 4.)."""
    from ddwmr_twin.controllers.mpc import MpcController
    from ddwmr_twin.io.params_toml import read_parameters_file
    from ddwmr_twin.plants.analytic import AnalyticPlant
    from ddwmr_twin.sim.scenario import load_scenario

    sc = load_scenario(case_file)
    if params:
        sc = sc.with_changes(params=sc.params.with_overrides(
            read_parameters_file(case_file.parent / params[1])))
    steps = 150
    opts = {"solver": "ipopt", "horizon_steps": steps, "heading_tolerance_rad": 1e6,
            "speed_tolerance_m_s": 1e6, "yaw_rate_tolerance_rad_s": 1e6,
            "voltage_tolerance_v": 1e6, "voltage_step_tolerance_v": 1e6,
            "terminal_weight": 1.0, "disturbance_time_constant_s": 0.0}
    ctrl = MpcController(params=sc.controller_params, reference=sc.reference, rate_hz=500.0,
                         options=opts)
    plant = AnalyticPlant(sc.params)
    plant.reset(sc.initial_pose)
    ctrl.update(0.0, plant.read())
    plan = ctrl._plan.reshape(-1, 2)
    ts, every = 1.0 / 500.0, round(ctrl.step_s * 500.0)
    e2 = 0.0
    for k in range(steps * every):
        r, ref = plant.read(), sc.reference.sample(k * ts)
        e2 += ((r.x_m - ref.x) ** 2 + (r.y_m - ref.y) ** 2) * ts
        plant.set_voltage(*plan[k // every])
        plant.advance(ts)
    return {"integral_e2_m2s": e2,
            "position_rmse_lower_bound_m": math.sqrt(e2 / sc.duration_s),
            "failures": ctrl.failures}


def run_case(case: str, args: argparse.Namespace, work: Path) -> dict[str, Any]:
    """Tune one case and gather its row of the table."""
    folder = work / case
    folder.mkdir(parents=True, exist_ok=True)
    path, extra = _scenario_file(case, folder)
    cmd = ["tune", path.name, "--out", "tuned.toml", "--samples", str(args.samples),
           "--seed", "0", "--workers", str(args.workers), "--budget", str(args.budget),
           "--validate-samples", str(args.validate_samples), "--json", "report.json",
           "--no-progress", *extra]
    if args.popsize:
        cmd += ["--popsize", str(args.popsize)]
    wall, load, cpu = _cli(cmd, folder)
    report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
    out = {"case": case, "command": "python -m ddwmr_twin " + " ".join(cmd),
           "tune_wall_s": wall, "tune_cpu_s": cpu, "load_before_after": load,
           "report": report}
    if not args.skip_mpc and "validation" in report:
        out["mpc"] = _mpc(path, extra, report, args.workers)
    if not args.skip_bound:
        out["bound"] = _bound(path, extra)
    return out


def _row(label: str, nominal: dict[str, Any], summ: dict[str, Any]) -> str:
    def f(v: Any, d: int = 2, s: float = 1.0) -> str:
        return "n/a" if v is None else f"{s * v:.{d}f}"

    def sp(key: str, d: int = 2, s: float = 1.0) -> str:
        v = summ.get(key)
        return "n/a" if not v else "/".join(f(v[k], d, s) for k in ("mean", "p95", "max"))

    sc = summ.get("score") or {}
    return (f"| {label} | {f(nominal.get('rrmse_x'))} / {f(nominal.get('rrmse_y'))} / "
            f"{f(nominal.get('rrmse_theta'))} | {f(nominal.get('position_rmse_m'), 1, 1e3)} | "
            f"{f(sc.get('mean'))} / {f(sc.get('p95'))} / {f(sc.get('worst', sc.get('max')))} | "
            f"{sp('rrmse_x')} | {sp('rrmse_y')} | {sp('position_rmse_m', 1, 1e3)} | "
            f"{summ.get('stable')}/{summ.get('samples')} |")


def print_case(res: dict[str, Any]) -> None:
    """The case's table rows (markdown)."""
    rep = res["report"]
    print(f"\n### {res['case']}: {rep['scenario']}, tuned in {res['tune_wall_s'] / 60:.1f} min "
          f"wall, {res['tune_cpu_s'] / 60:.1f} CPU-min (load {res['load_before_after'][0]:.1f} "
          f"-> {res['load_before_after'][1]:.1f}), "
          f"{rep['search']['generations']} generations, {rep['search']['evaluations']} "
          f"evaluations, stopped: {rep['search']['stopped']}; verdict: "
          f"{'accepted' if rep['accepted'] else 'refused: ' + '; '.join(rep['reasons'])}")
    print(f"`{res['command']}`\n")
    print("| gains | nominal RRMSE X / Y / θ [%] | nominal pos. RMSE [mm] | held-out "
          "(X+Y)/2 RRMSE mean / p95 / max [%] | held-out RRMSE X mean/p95/max | "
          "RRMSE Y mean/p95/max | pos. RMSE mean/p95/max [mm] | stable |")
    print("|---|---|---|---|---|---|---|---|")
    v = rep.get("validation")
    if v:
        for label, key in (("paper poles (start)", "start"), ("tuned", "tuned")):
            print(_row(label, v[key]["nominal"], v[key]["summary"]))
        il = rep.get("inner_loop") or {}
        for key in ("start", "tuned"):
            m = il.get(key)
            if m:
                print(f"| inner loop {key}: max spectral radius {m['spectral_radius_max']:.4f}, "
                      f"gain margin ≥ {m['gain_margin_up_min']:.2f}×, delay margin ≥ "
                      f"{1e3 * m['delay_margin_min_s']:.2f} ms (worst held-out plant) |")
    if "mpc" in res:
        m = res["mpc"]
        print(_row("MPC (default options)", m["nominal"], m))
    if "bound" in res:
        b = res["bound"]
        print(f"| best transient within the MPC's bounds | | ≥ "
              f"{1e3 * b['position_rmse_lower_bound_m']:.1f} | | | | | |")
    tun = [t for t in rep["tunables"]]
    print("\ntuned: " + ", ".join(f"{t['name']} {t['start']:g} → {t['tuned']:.5g}" for t in tun))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--budget", type=float, default=25.0, help="tune --budget [min]")
    ap.add_argument("--samples", type=int, default=8)
    ap.add_argument("--popsize", type=int, default=None)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--validate-samples", type=int, default=50)
    ap.add_argument("--skip-mpc", action="store_true")
    ap.add_argument("--skip-bound", action="store_true")
    ap.add_argument("--work", help="scratch folder (default: a temporary one)")
    ap.add_argument("--json", metavar="PATH")
    ap.add_argument("--show", nargs="+", metavar="JSON", help="print the tables of saved "
                    "results (--json of earlier runs) and exit")
    args = ap.parse_args()
    if args.show:
        for f in args.show:
            for res in json.loads(Path(f).read_text(encoding="utf-8")):
                print_case(res)
        return
    cases = [c.strip() for c in args.cases.split(",")]
    for c in cases:
        if c not in CASES:
            ap.error(f"unknown case {c!r}; accepted: {', '.join(CASES)}")
    work = Path(args.work) if args.work else Path(tempfile.mkdtemp(prefix="tune-bench-"))
    results = []
    for case in cases:
        res = run_case(case, args, work)
        results.append(res)
        print_case(res)
        sys.stdout.flush()
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=2), encoding="utf-8")


if __name__ == "__main__":
    main()
