"""PNG charts of a Monte Carlo study: the RRMSE per axis across samples (Fig. 16-like box
and strip plot), the sample paths, ν and ω (Fig. 13–14), the control inputs (Fig. 15), and for
an open-loop step the family of step responses (Fig. 12)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ddwmr_twin.errors import OutputError
from ddwmr_twin.sinks.plots.canvas import new_figure, save_png
from ddwmr_twin.studies.runner import StudyResult
from ddwmr_twin.studies.summary import with_series

__all__ = ["write_study_plots"]




def _save(fig: Any, path: Path) -> Path:
    return save_png(fig, path, dpi=110)


def _rrmse_chart(study: StudyResult, s: dict[str, Any], path: Path) -> Path:
    fig, ax = new_figure(1, 1, (7.0, 4.2))
    a = ax[0, 0]
    labels = ("X", "Y", "θ")
    rows = [r for r in s.get("per_sample", []) if r.get("rrmse_percent")]
    data = [np.array([r["rrmse_percent"][k] for r in rows
                      if r["rrmse_percent"][k] is not None], float) for k in ("x", "y", "theta")]
    pos = np.arange(1, 4)
    if any(d.size for d in data):
        a.boxplot([d if d.size else np.array([np.nan]) for d in data], positions=pos,
                  widths=0.5, showfliers=False)
    rng = np.random.default_rng(0)  # jitter only: not part of any statistic
    for p, d in zip(pos, data, strict=True):
        a.scatter(p + rng.uniform(-0.15, 0.15, d.size), d, s=9, alpha=0.5, color="tab:blue",
                  label="samples" if p == 1 else None, zorder=3)
    nom = s["rrmse_percent"]
    a.scatter(pos, [nom[k]["nominal"] if nom[k]["nominal"] is not None else np.nan
                    for k in ("x", "y", "theta")], marker="D", s=40, color="tab:red",
              label="nominal (ours)", zorder=4)
    pr = (s.get("paper") or {}).get("rrmse_percent")
    if pr:
        a.scatter(pos, [pr["x"], pr["y"], pr["theta"]], marker="x", s=60, color="black",
                  label="paper nominal", zorder=4)
    a.set_xticks(pos, labels)
    a.set_ylabel("RRMSE [%]")
    a.set_title(f"RRMSE across {s['samples']} samples, {s['distribution']} "
                f"±{100 * s['spread']:g} % ({s['scenario']}, {s['plant']}; cf. paper Fig. 16)")
    a.grid(True, alpha=0.3)
    a.legend(loc="best", fontsize=8)
    return _save(fig, path)

def _paths_chart(study: StudyResult, path: Path) -> Path:
    """Left: the paths, samples over the nominal (which is a thin dashed line, so the
    samples it coincides with stay visible). Right: each sample's distance from the nominal
    robot at the same instant, where samples that overlap on the left come apart."""
    fig, ax = new_figure(1, 2, (11.0, 5.0))
    a, d = ax[0, 0], ax[0, 1]
    nom = study.nominal.series
    outs = with_series(study)
    if nom is not None and np.all(np.isfinite(nom.x_ref_m)):
        a.plot(nom.x_ref_m, nom.y_ref_m, color="tab:green", lw=3.0, alpha=0.35,
               label="reference", zorder=1)
    for o in outs:
        c = "tab:blue" if o.stable else "tab:orange"
        a.plot(o.series.x_m, o.series.y_m, color=c, lw=0.8, alpha=0.45, zorder=2)  # type: ignore[union-attr]
    if nom is not None:
        a.plot(nom.x_m, nom.y_m, "--", color="black", lw=0.9, label="nominal", zorder=3)
    a.plot([], [], color="tab:blue", lw=0.8, label="samples (stable)")
    if any(not o.stable for o in outs):
        a.plot([], [], color="tab:orange", lw=0.8, label="samples (unstable)")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("X [m]")
    a.set_ylabel("Y [m]")
    a.set_title(f"Paths of {len(study.outcomes)} samples ({study.scenario.name})")
    a.grid(True, alpha=0.3)
    a.legend(loc="best", fontsize=8)
    if nom is not None and outs:
        for o in outs:
            sr = o.series
            if sr.time_s.shape != nom.time_s.shape:  # type: ignore[union-attr]
                continue
            dist = np.hypot(sr.x_m - nom.x_m, sr.y_m - nom.y_m)  # type: ignore[union-attr]
            d.plot(nom.time_s, 1e3 * dist, color="tab:blue" if o.stable else "tab:orange",
                   lw=0.8, alpha=0.5)
        d.set_xlabel("t [s]")
        d.set_ylabel("distance from the nominal robot [mm]")
        d.set_title("Each sample's position − the nominal's, at the same time")
        d.grid(True, alpha=0.3)
    else:
        d.set_axis_off()
    return _save(fig, path)

def _family_chart(study: StudyResult, path: Path, panels: Sequence[tuple[str, str, Any, Any]],
                  title: str, *, per_volt: float = 1.0, paper: dict[str, Any] | None = None
                  ) -> Path:
    fig, ax = new_figure(len(panels), 1, (7.5, 2.6 * len(panels)))
    nom = study.nominal.series
    for i, (ylabel, key, get, ref) in enumerate(panels):
        a = ax[i, 0]
        for o in with_series(study):
            a.plot(o.series.time_s, get(o.series) / per_volt, "--", color="tab:blue",  # type: ignore[union-attr]
                   lw=0.6, alpha=0.4)
        a.plot([], [], "--", color="tab:blue", lw=0.6, label="samples")
        if nom is not None:
            if ref is not None and np.all(np.isfinite(ref(nom))):
                a.plot(nom.time_s, ref(nom), ":", color="tab:green", lw=1.2,
                       label="inner-loop reference (nominal)")
            a.plot(nom.time_s, get(nom) / per_volt, color="tab:red", lw=1.4, label="nominal")
        if paper is not None and key in paper and nom is not None:
            # the paper's figures are of the *peak*: mark them at the nominal's peak time
            p = paper[key]
            tp = float(nom.time_s[int(np.nanargmax(get(nom) / per_volt))])
            a.errorbar([tp], [p["nominal"]], yerr=[[p["nominal"] - p["min"]],
                                                   [p["max"] - p["nominal"]]],
                       fmt="D", color="black", ms=5, capsize=6, lw=1.4, zorder=5,
                       label=f"paper: peak {p['nominal']:g} in [{p['min']:g}, {p['max']:g}]")
        a.set_ylabel(ylabel)
        a.grid(True, alpha=0.3)
        a.legend(loc="best", fontsize=7)
    ax[-1, 0].set_xlabel("t [s]")
    ax[0, 0].set_title(title)
    return _save(fig, path)

def write_study_plots(study: StudyResult, directory: Path, *,
                      summary: dict[str, Any] | None = None) -> list[Path]:
    """Write the study's PNG charts into ``directory`` (created if missing).

    Closed loop: ``mc_rrmse.png`` (Fig. 16-like), ``mc_paths.png``, ``mc_velocity.png``
    (Fig. 13–14), ``mc_voltage.png`` (Fig. 15). Open loop: ``mc_step.png`` (Fig. 12-like,
    per volt), ``mc_paths.png``, ``mc_voltage.png``. Returns the paths written.
    """
    s = summary if summary is not None else study.summary()
    d = Path(directory)
    try:
        d.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"plots folder {str(d)!r}: {exc}") from None
    written: list[Path] = []
    has_series = bool(with_series(study)) or study.nominal.series is not None
    volts = (("u_R [V]", "u_R", lambda x: x.voltage_v[:, 0], None),
             ("u_L [V]", "u_L", lambda x: x.voltage_v[:, 1], None))
    if study.tracking:
        written.append(_rrmse_chart(study, s, d / "mc_rrmse.png"))
        if has_series:
            written.append(_paths_chart(study, d / "mc_paths.png"))
            written.append(_family_chart(
                study, d / "mc_velocity.png",
                (("ν [m/s]", "v", lambda x: x.nu_m_s, lambda x: x.nu_ref_m_s),
                 ("ω [rad/s]", "omega", lambda x: x.omega_rad_s, lambda x: x.omega_ref_rad_s)),
                "Closed-loop ν and ω across samples (cf. paper Fig. 13–14)"))
            written.append(_family_chart(study, d / "mc_voltage.png", volts,
                                         "Control inputs across samples (cf. paper Fig. 15)"))
    elif has_series:
        volt = s.get("step_voltage_v") or 1.0
        paper = (s.get("paper") or {}).get("step_response")
        written.append(_family_chart(
            study, d / "mc_step.png",
            ((f"ν per volt of u_aR [m/s/V] ({volt:g} V step)", "v", lambda x: x.nu_m_s, None),
             ("ω per volt of u_aR [rad/s/V]", "omega", lambda x: x.omega_rad_s, None)),
            "Step responses of the uncertain open-loop plant (cf. paper Fig. 12)",
            per_volt=float(volt), paper=paper))
        written.append(_paths_chart(study, d / "mc_paths.png"))
        written.append(_family_chart(study, d / "mc_voltage.png", volts,
                                     "Applied voltages"))
    return written
