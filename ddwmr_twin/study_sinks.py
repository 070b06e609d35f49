"""Sinks of a Monte Carlo study: a Rerun recording and matplotlib charts (paper Fig. 12–16).

:func:`record_study` writes one small recording of a whole study: every sample's path in the
top view (one static ``LineStrips2D``, one strip per sample), the envelopes (min and max
across the samples at each instant) of ν, ω and both terminal voltages with the nominal run
and its inner-loop references (one ``send_columns`` per entity), the per-sample RRMSE (or step
figures) as bar charts, the study's figures as a markdown document, and a blueprint so the
file opens on a dashboard. It uses the decimated series of the study (``--log-rate``, 50 Hz by
default): a 100-sample, 30 s study is a few MB.

:func:`write_study_plots` writes PNG charts: the RRMSE per axis across samples (Fig. 16-like
box and strip plot), the sample paths, ν and ω (Fig. 13–14), the control inputs (Fig. 15), and
for an open-loop step the family of step responses (Fig. 12).

``rerun`` and ``matplotlib`` are imported inside the functions only.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ddwmr_twin.errors import OutputError
from ddwmr_twin.recording import format_value as _fmt

if TYPE_CHECKING:  # pragma: no cover - typing only
    import rerun as rr
    import rerun.blueprint as rrb

    from ddwmr_twin.montecarlo import SampleOutcome, StudyResult

__all__ = ["record_study", "log_study", "study_blueprint", "write_study_plots", "envelopes",
           "study_markdown", "STUDY_ROOT"]

STUDY_ROOT = "/study"
"""Entity path under which a study is logged."""

_SAMPLE_RGBA = (31, 119, 180, 70)
_UNSTABLE_RGB = (214, 39, 40)
_NOMINAL_RGB = (214, 39, 40)
_WORST_RGB = (255, 127, 14)
_REF_RGB = (44, 160, 44)
_MIN_RGB = (31, 119, 180)
_MAX_RGB = (23, 190, 207)


# ------------------------------------------------------------------------------- helpers


def _with_series(study: StudyResult) -> list[SampleOutcome]:
    return [o for o in study.outcomes if o.series is not None]


def envelopes(study: StudyResult) -> dict[str, dict[str, np.ndarray]]:
    """Min and max across the (non-diverged) samples at each decimated instant.

    Returns ``{"time_s": {"t": t}, "nu": {"min", "max"}, "omega": …, "voltage_right": …,
    "voltage_left": …}`` with arrays of shape (n,) in SI units ([m/s], [rad/s], [V]).
    Empty if the study kept no series.
    """
    outs = _with_series(study)
    if not outs:
        return {}
    t = outs[0].series.time_s  # type: ignore[union-attr]
    out: dict[str, dict[str, np.ndarray]] = {"time_s": {"t": t}}
    getters = {"nu": lambda s: s.nu_m_s, "omega": lambda s: s.omega_rad_s,
               "voltage_right": lambda s: s.voltage_v[:, 0],
               "voltage_left": lambda s: s.voltage_v[:, 1]}
    for key, get in getters.items():
        stack = np.vstack([get(o.series) for o in outs])
        out[key] = {"min": stack.min(axis=0), "max": stack.max(axis=0)}
    return out


def study_markdown(summary: dict[str, Any]) -> str:
    """Markdown of a study summary (:meth:`StudyResult.summary`): tables, then the JSON
    without the per-sample rows."""
    s = summary
    lines = [f"# Monte Carlo study `{s['scenario']}`", "",
             f"{s['samples']} samples, {s['distribution']} ±{100 * s['spread']:g} %, "
             f"{s['sampler']} sampler, seed {s['seed']}, plant {s['plant']}; "
             f"wall time {_fmt(s['wall_time_s'], 3)} s.", "",
             f"**Stable fraction:** {_fmt(s['stable_fraction'])} "
             f"(unstable: {s['unstable_samples'] or 'none'}); "
             f"**worst sample:** {s['worst_sample']}", ""]
    paper = s.get("paper") or {}
    if "rrmse_percent" in s:
        pr = paper.get("rrmse_percent")
        lines += ["| RRMSE [%] | nominal | min | median | p95 | max |"
                  + (" paper |" if pr else ""),
                  "|---|---|---|---|---|---|" + ("---|" if pr else "")]
        for a, label in (("x", "X"), ("y", "Y"), ("theta", "θ")):
            r = s["rrmse_percent"][a]
            lines.append(f"| {label} | " + " | ".join(_fmt(r[k]) for k in
                                                    ("nominal", "min", "median", "p95", "max"))
                         + (f" | {pr[a]:g} |" if pr else " |"))
    if "step_response" in s:
        lines += [f"Step of {_fmt(s.get('step_voltage_v'))} V, per volt:", "",
                  "| | nominal | min | max |", "|---|---|---|---|"]
        for key, r in s["step_response"].items():
            lines.append(f"| {key} | {_fmt(r['nominal'])} | {_fmt(r['min'])} | "
                         f"{_fmt(r['max'])} |")
        ps = paper.get("step_response")
        if ps:
            lines += ["", f"Paper Fig. 12: ν {ps['v']['nominal']} in [{ps['v']['min']}, "
                      f"{ps['v']['max']}] m/s, ω {ps['omega']['nominal']} in "
                      f"[{ps['omega']['min']}, {ps['omega']['max']}] rad/s per volt."]
    sens = s.get("sensitivity") or {}
    if any(sens.values()):
        lines += ["", "**Most correlated parameters (Pearson r across samples):**", ""]
        for key, rows in sens.items():
            if rows:
                lines.append(f"- {key}: " + ", ".join(
                    f"{d['parameter']} ({d['correlation']:+.2f})" for d in rows[:5]))
    brief = {k: v for k, v in s.items() if k != "per_sample"}
    lines += ["", "## Summary (JSON)", "", "```json", json.dumps(brief, indent=2), "```"]
    return "\n".join(lines)


def _bounds(study: StudyResult) -> tuple[float, float, float]:
    xs, ys = [], []
    for o in [study.nominal, *study.outcomes]:
        if o.series is not None:
            xs += [o.series.x_m, o.series.x_ref_m]
            ys += [o.series.y_m, o.series.y_ref_m]
    if not xs:
        return 0.0, 0.0, 1.0
    x = np.concatenate(xs)
    y = np.concatenate(ys)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    cx, cy = 0.5 * (x.min() + x.max()), 0.5 * (y.min() + y.max())
    half = max(0.5 * max(np.ptp(x), np.ptp(y)), 0.2)
    return float(cx), float(cy), float(half)


# ------------------------------------------------------------------------------- Rerun


def log_study(rec: rr.RecordingStream, study: StudyResult, *,
              summary: dict[str, Any] | None = None) -> None:
    """Log ``study`` to the open stream ``rec`` (entities under :data:`STUDY_ROOT`)."""
    import rerun as rr

    from ddwmr_twin.recording import TIMELINE

    s = summary if summary is not None else study.summary()
    root = STUDY_ROOT
    rec.log(f"{root}/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)  # y up
    outs = _with_series(study)
    if outs:
        strips = [np.column_stack([o.series.x_m, o.series.y_m]).astype(np.float32)  # type: ignore[union-attr]
                  for o in outs]
        colors = np.array([_SAMPLE_RGBA if o.stable else (*_UNSTABLE_RGB, 255) for o in outs],
                          dtype=np.uint8)
        rec.log(f"{root}/top/samples", rr.LineStrips2D(
            strips, colors=colors, radii=0.002, labels=[f"sample {o.index}" for o in outs],
            show_labels=False, draw_order=1.0), static=True)
        worst = s.get("worst_sample")
        wo = next((o for o in outs if o.index == worst), None)
        if wo is not None and wo.series is not None:
            rec.log(f"{root}/top/worst", rr.LineStrips2D(
                [np.column_stack([wo.series.x_m, wo.series.y_m])], colors=[_WORST_RGB],
                radii=0.004, labels=[f"worst: sample {worst}"], show_labels=False,
                draw_order=3.0), static=True)
    nom = study.nominal.series
    if nom is not None:
        rec.log(f"{root}/top/nominal", rr.LineStrips2D(
            [np.column_stack([nom.x_m, nom.y_m])], colors=[_NOMINAL_RGB], radii=0.003,
            labels=["nominal"], show_labels=False, draw_order=4.0), static=True)
        if study.tracking and np.all(np.isfinite(nom.x_ref_m)):
            rec.log(f"{root}/top/reference", rr.LineStrips2D(
                [np.column_stack([nom.x_ref_m, nom.y_ref_m])], colors=[_REF_RGB], radii=0.008,
                labels=["reference"], show_labels=False, draw_order=2.0), static=True)
    env = envelopes(study)
    if env:
        t = env["time_s"]["t"]
        idx = [rr.TimeColumn(TIMELINE, duration=t)]
        specs = (("nu", "ν", "m/s", lambda x: x.nu_m_s, lambda x: x.nu_ref_m_s),
                 ("omega", "ω", "rad/s", lambda x: x.omega_rad_s, lambda x: x.omega_ref_rad_s),
                 ("voltage_right", "u_R", "V", lambda x: x.voltage_v[:, 0], None),
                 ("voltage_left", "u_L", "V", lambda x: x.voltage_v[:, 1], None))
        for key, sym, unit, get, ref in specs:
            cols = [env[key]["min"], env[key]["max"]]
            names = [f"{sym} min over samples [{unit}]", f"{sym} max over samples [{unit}]"]
            colors_ = [_MIN_RGB, _MAX_RGB]
            if nom is not None and nom.time_s.shape == t.shape:
                cols.append(get(nom))
                names.append(f"{sym} nominal [{unit}]")
                colors_.append(_NOMINAL_RGB)
                if ref is not None and study.tracking and np.all(np.isfinite(ref(nom))):
                    cols.append(ref(nom))
                    names.append(f"{sym}_ref nominal [{unit}]")
                    colors_.append(_REF_RGB)
            path = f"{root}/series/{key}"
            rec.log(path, rr.SeriesLines(names=names, colors=colors_, widths=1.5),
                    static=True)
            rec.send_columns(path, indexes=idx,
                             columns=rr.Scalars.columns(scalars=np.column_stack(cols)))
    rows = s.get("per_sample") or []
    if study.tracking:
        bars = (("x", "rrmse_x"), ("y", "rrmse_y"), ("theta", "rrmse_theta"))
        for axis, name in bars:
            vals = [r["rrmse_percent"][axis] if r.get("rrmse_percent") and
                    r["rrmse_percent"][axis] is not None else math.nan for r in rows]
            if vals:
                rec.log(f"{root}/per_sample/{name}", rr.BarChart(np.array(vals, float),
                                                                 color=_MIN_RGB), static=True)
    else:
        for key in ("v_peak", "omega_peak"):
            vals = [r["step_response"][key] if r.get("step_response") else math.nan
                    for r in rows]
            if vals:
                rec.log(f"{root}/per_sample/{key}", rr.BarChart(np.array(vals, float),
                                                                color=_MIN_RGB), static=True)
    rec.log(f"{root}/metrics", rr.TextDocument(study_markdown(s),
                                               media_type=rr.MediaType.MARKDOWN), static=True)


def study_blueprint(study: StudyResult) -> rrb.Blueprint:
    """The dashboard of a study: top view and figures on the left, tabs of envelopes and
    per-sample bar charts on the right."""
    import rerun.blueprint as rrb

    from ddwmr_twin.recording import TIMELINE

    root = STUDY_ROOT
    cx, cy, half = _bounds(study)
    top = rrb.Spatial2DView(  # origin above the mirror transform of /study/top: y up
        name="Sample paths x–y [m] (y up)", origin=root, contents=[f"+ {root}/top/**"],
        visual_bounds=rrb.VisualBounds2D(x_range=[cx - 1.15 * half, cx + 1.15 * half],
                                         y_range=[-(cy + 1.15 * half), -(cy - 1.15 * half)]),
        background=rrb.Background(color=[250, 250, 250]))

    def ts(name: str, key: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=f"{root}/series/{key}",
                                  plot_legend=rrb.PlotLegend(rrb.Corner2D.RightBottom))

    label = "Fig. 13–14" if study.tracking else "Fig. 12"
    speeds = rrb.Vertical(ts("ν envelope, nominal [m/s]", "nu"),
                          ts("ω envelope, nominal [rad/s]", "omega"), name=f"ν, ω ({label})")
    volts = rrb.Vertical(ts("u_R envelope, nominal [V]", "voltage_right"),
                         ts("u_L envelope, nominal [V]", "voltage_left"),
                         name="Control inputs (Fig. 15)")
    if study.tracking:
        bars = rrb.Vertical(*[rrb.BarChartView(name=f"RRMSE {lab} [%] per sample",
                                               origin=f"{root}/per_sample/rrmse_{a}")
                              for a, lab in (("x", "X"), ("y", "Y"), ("theta", "θ"))],
                            name="RRMSE per sample (Fig. 16)")
    else:
        bars = rrb.Vertical(rrb.BarChartView(name="ν peak per volt [m/s/V] per sample",
                                             origin=f"{root}/per_sample/v_peak"),
                            rrb.BarChartView(name="ω peak per volt [rad/s/V] per sample",
                                             origin=f"{root}/per_sample/omega_peak"),
                            name="Step figures per sample")
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(top, rrb.TextDocumentView(name="Study", origin=f"{root}/metrics"),
                         row_shares=[1.2, 1.0]),
            rrb.Tabs(speeds, volts, bars, active_tab=0),
            column_shares=[1.0, 1.1]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed", timeline=TIMELINE),
    )


def record_study(study: StudyResult, *, path: Path | None = None, spawn: bool = False,
                 connect: str | None = None,
                 summary: dict[str, Any] | None = None) -> Path | None:
    """Send ``study`` to every sink asked for: an ``.rrd`` file (written atomically), a
    spawned viewer, a running viewer at ``connect`` (``""``: the local default URL).

    Returns the file path if one was written.

    Raises:
        OutputError: the file cannot be written.
        ViewerConnectionError: a live viewer could not be reached (the file, if any, has been
            written).
    """
    import rerun as rr

    from ddwmr_twin.recording import APPLICATION_ID, ViewerConnectionError, viewer_urls

    if path is None and not spawn and connect is None:
        return None
    s = summary if summary is not None else study.summary()
    blueprint = study_blueprint(study)
    urls, unreachable = viewer_urls(spawn=spawn, connect=connect)

    def stream(tmp: Path | None) -> str | None:
        rec = rr.RecordingStream(f"{APPLICATION_ID}_study", recording_id=None)
        sinks: list[Any] = [rr.GrpcSink(u) for u in urls]
        if tmp is not None:
            sinks.append(rr.FileSink(str(tmp)))
        if not sinks:
            return None
        rec.set_sinks(*sinks)
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
        log_study(rec, study, summary=s)
        problem = None
        try:
            rec.flush(timeout_sec=60.0)
        except RuntimeError as exc:  # a gRPC sink that never connected
            problem = str(exc)
        rec.disconnect()
        return problem

    if path is not None:
        from ddwmr_twin.outputs import atomic_path

        try:
            with atomic_path(path) as tmp:
                problem = stream(tmp)
                if not tmp.is_file() or tmp.stat().st_size == 0:
                    raise OutputError(f"--record {str(path)!r}: Rerun wrote no data")
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            raise OutputError(f"--record {str(path)!r}: {exc}") from None
    else:
        problem = stream(None)
    problems = unreachable + ([f"could not stream to the Rerun viewer at {', '.join(urls)}: "
                               f"{problem}"] if problem is not None else [])
    if problems:
        done = f"; the recording {str(path)!r} was written" if path is not None else ""
        raise ViewerConnectionError("; ".join(problems) + done)
    return Path(path) if path is not None else None


# ---------------------------------------------------------------------------- matplotlib


def _figure(rows: int, cols: int, size: tuple[float, float]) -> Any:
    from matplotlib.figure import Figure

    fig = Figure(figsize=size, layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    return fig, axes


def _save(fig: Any, path: Path) -> Path:
    from ddwmr_twin.outputs import atomic_path

    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
    except OSError as exc:
        raise OutputError(f"--plots: cannot write {str(path)!r}: {exc}") from None
    return path


def _rrmse_chart(study: StudyResult, s: dict[str, Any], path: Path) -> Path:
    fig, ax = _figure(1, 1, (7.0, 4.2))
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
    fig, ax = _figure(1, 1, (6.0, 5.5))
    a = ax[0, 0]
    for o in _with_series(study):
        a.plot(o.series.x_m, o.series.y_m, color="tab:blue" if o.stable else "tab:orange",  # type: ignore[union-attr]
               lw=0.6, alpha=0.35)
    nom = study.nominal.series
    if nom is not None:
        if np.all(np.isfinite(nom.x_ref_m)):
            a.plot(nom.x_ref_m, nom.y_ref_m, "--", color="tab:green", lw=1.2, label="reference")
        a.plot(nom.x_m, nom.y_m, color="tab:red", lw=1.4, label="nominal")
    a.plot([], [], color="tab:blue", lw=0.6, label="samples")
    a.set_aspect("equal", adjustable="datalim")
    a.set_xlabel("X [m]")
    a.set_ylabel("Y [m]")
    a.set_title(f"Paths of {len(study.outcomes)} samples ({study.scenario.name})")
    a.grid(True, alpha=0.3)
    a.legend(loc="best", fontsize=8)
    return _save(fig, path)


def _family_chart(study: StudyResult, path: Path, panels: Sequence[tuple[str, str, Any, Any]],
                  title: str, *, per_volt: float = 1.0, paper: dict[str, Any] | None = None
                  ) -> Path:
    fig, ax = _figure(len(panels), 1, (7.5, 2.6 * len(panels)))
    nom = study.nominal.series
    for i, (ylabel, key, get, ref) in enumerate(panels):
        a = ax[i, 0]
        for o in _with_series(study):
            a.plot(o.series.time_s, get(o.series) / per_volt, "--", color="tab:blue",  # type: ignore[union-attr]
                   lw=0.6, alpha=0.4)
        a.plot([], [], "--", color="tab:blue", lw=0.6, label="samples")
        if nom is not None:
            if ref is not None and np.all(np.isfinite(ref(nom))):
                a.plot(nom.time_s, ref(nom), ":", color="tab:green", lw=1.2,
                       label="inner-loop reference (nominal)")
            a.plot(nom.time_s, get(nom) / per_volt, color="tab:red", lw=1.4, label="nominal")
        if paper is not None and key in paper:
            p = paper[key]
            a.axhspan(p["min"], p["max"], color="grey", alpha=0.15, label="paper range")
            a.axhline(p["nominal"], color="black", lw=0.8, ls="-.", label="paper nominal")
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
        raise OutputError(f"--plots {str(d)!r}: {exc}") from None
    written: list[Path] = []
    has_series = bool(_with_series(study)) or study.nominal.series is not None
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
