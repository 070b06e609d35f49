"""What ``tune`` prints: the tunables before and after, the held-out comparison and the
verdict (:func:`print_report` of :func:`~ddwmr_twin.tuning.report.tune_report`)."""

from __future__ import annotations

from typing import Any

from ddwmr_twin.io.format import format_number

__all__ = ["print_report"]


def _n(v: Any, digits: int = 2, scale: float = 1.0) -> str:
    return format_number(v, digits, fixed=True, scale=scale)


def _minutes(seconds: float) -> str:
    s = round(seconds)
    return f"{s // 60} min {s % 60:02d} s" if s >= 60 else f"{s} s"


def _spread(summary: dict[str, Any], key: str, digits: int, scale: float = 1.0) -> str:
    v = summary.get(key)
    if v is None:
        return "n/a"
    return " / ".join(_n(v[k], digits, scale) for k in ("mean", "p95", "max"))


def print_report(r: dict[str, Any]) -> None:
    """Print the report ``r`` of a tuning."""
    obj, s = r["objective"], r["search"]
    u = r["uncertainty"]
    unit = obj["unit"]
    print(f"Tuning: scenario {r['scenario']}, controller {r['controller']}, plant "
          f"{r['plant']}: {_minutes(r['wall_time_s'])}"
          + (f" on {r['workers']} workers" if r.get("workers") else ""))
    print(f"  objective {obj['name']}: {obj['description']}")
    print(f"  tuning samples: {r['tuning_samples']['samples']} ({u['distribution']} "
          f"±{100 * u['spread']:g} %, seed {r['tuning_samples']['seed']}); held out: "
          f"{r['held_out']['samples']} (seed {r['held_out']['seed']})")
    print(f"  search: CMA-ES ({s['optimiser']}), {len(r['tunables'])} tunables, popsize "
          f"{s['popsize']}, {s['generations']} generations, {s['evaluations']} evaluations; "
          f"stopped: {s['stopped']}")
    width = max(14, *(len(t["name"]) + 2 for t in r["tunables"]))
    print(f"  {'tunable':<{width}}{'start':>12}{'tuned':>12}")
    for t in r["tunables"]:
        print(f"  {t['name']:<{width}}{t['start']:>12.5g}{t['tuned']:>12.5g}  {t['unit']}")
    tu = r["tuning"]
    print(f"  on the tuning samples: objective {_n(tu['start']['summary']['objective'], 3)} "
          f"-> {_n(tu['tuned']['summary']['objective'], 3)} {unit}")
    v = r.get("validation")
    if v:
        st, tn = v["start"], v["tuned"]
        head = f"held-out samples ({r['held_out']['samples']})"
        print(f"  {head:<30}{'start':>26}{'tuned':>26}")
        rows = [
            (f"objective [{unit}]", _n(st["summary"]["objective"], 3),
             _n(tn["summary"]["objective"], 3)),
            ("score mean / p95 / worst", *(" / ".join(_n(x["summary"]["score"][k], 3)
                                                      for k in ("mean", "p95", "worst"))
                                           for x in (st, tn))),
            ("stable", *(f"{x['summary']['stable']}/{x['summary']['samples']}"
                         for x in (st, tn))),
            ("RRMSE X mean/p95/max [%]", *(_spread(x["summary"], "rrmse_x", 2)
                                           for x in (st, tn))),
            ("RRMSE Y mean/p95/max [%]", *(_spread(x["summary"], "rrmse_y", 2)
                                           for x in (st, tn))),
            ("RRMSE th mean/p95/max [%]", *(_spread(x["summary"], "rrmse_theta", 2)
                                            for x in (st, tn))),
            ("position RMSE [mm]", *(_spread(x["summary"], "position_rmse_m", 1, 1e3)
                                     for x in (st, tn))),
            ("energy [J]", *(_spread(x["summary"], "energy_j", 1) for x in (st, tn))),
            ("nominal RRMSE X/Y/th [%]", *(" / ".join(_n(x["nominal"][k]) for k in
                                                     ("rrmse_x", "rrmse_y", "rrmse_theta"))
                                           for x in (st, tn)))]
        il = r.get("inner_loop") or {}
        if il.get("tuned"):
            rows += [("inner loop: max |z|", *(_n(il[k]["spectral_radius_max"], 4)
                                               for k in ("start", "tuned"))),
                     ("  gain margin (min) [x]", *(_n(il[k]["gain_margin_up_min"], 2)
                                                   for k in ("start", "tuned"))),
                     ("  delay margin (min) [ms]", *(_n(il[k]["delay_margin_min_s"], 2, 1e3)
                                                     for k in ("start", "tuned")))]
        for label, a, b in rows:
            print(f"    {label:<28}{a:>26}{b:>26}")
    verdict = "ACCEPTED" if r["accepted"] else "REFUSED: " + "; ".join(r["reasons"])
    print(f"  verdict: {verdict}")
