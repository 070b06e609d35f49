"""The Rerun recording of a Monte Carlo study.

:func:`record_study` writes one small recording of a whole study: every sample's path in the
top view (one static ``LineStrips2D``, one strip per sample), the envelopes (min and max
across the samples at each instant) of ν, ω and both terminal voltages with the nominal run
and its inner-loop references (one ``send_columns`` per entity), the per-sample RRMSE (or step
figures) as bar charts, the study's figures as a markdown document, and a blueprint so the
file opens on a dashboard. It uses the decimated series of the study (``--log-rate``, 50 Hz by
default): a 100-sample, 30 s study is a few MB.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ddwmr_twin.io.format import format_number
from ddwmr_twin.sinks.rerun.record import send_to_sinks
from ddwmr_twin.sinks.rerun.style import (
    APPLICATION_ID,
    TIMELINE,
    time_axis,
)
from ddwmr_twin.studies.runner import StudyResult
from ddwmr_twin.studies.summary import envelopes, with_series

__all__ = ["STUDY_ROOT", "study_markdown", "log_study", "study_blueprint", "record_study"]


STUDY_ROOT = "/study"
"""Entity path under which a study is logged."""

_SAMPLE_RGBA = (31, 119, 180, 70)

_UNSTABLE_RGB = (214, 39, 40)

_NOMINAL_RGB = (214, 39, 40)

_WORST_RGB = (255, 127, 14)

_REF_RGB = (44, 160, 44)

_MIN_RGB = (31, 119, 180)

_MAX_RGB = (23, 190, 207)

def _stable_count(s: dict[str, Any]) -> str:
    """``"8/8"``: stable samples of all."""
    f = s.get("stable_fraction")
    return f"{round(f * s['samples']) if f is not None else 0}/{s['samples']}"

def study_markdown(summary: dict[str, Any]) -> str:
    """Markdown of a study summary (:meth:`StudyResult.summary`): tables, then the JSON
    without the per-sample rows."""
    s = summary
    lines = [f"# Monte Carlo study `{s['scenario']}`", "",
             f"{s['samples']} samples, {s['distribution']} ±{100 * s['spread']:g} %, "
             f"{s['sampler']} sampler, seed {s['seed']}, plant {s['plant']}; "
             f"wall time {format_number(s['wall_time_s'], 3)} s.", "",
             f"**{_stable_count(s)} stable** "
             f"(unstable: {s['unstable_samples'] or 'none'}"
             + (f"; failed, their workers kept dying: {s['failed_samples']}"
                if s.get("failed_samples") else "")
             + f"); **worst sample:** {s['worst_sample']} "
             f"({s.get('worst_sample_criterion', '')})", ""]
    paper = s.get("paper") or {}
    if "rrmse_percent" in s:
        pr = paper.get("rrmse_percent")
        lines += ["| RRMSE [%] | nominal | min | median | p95 | max |"
                  + (" paper |" if pr else ""),
                  "|---|---|---|---|---|---|" + ("---|" if pr else "")]
        for a, label in (("x", "X"), ("y", "Y"), ("theta", "θ")):
            r = s["rrmse_percent"][a]
            lines.append(f"| {label} | " + " | ".join(format_number(r[k]) for k in
                                                    ("nominal", "min", "median", "p95", "max"))
                         + (f" | {pr[a]:g} |" if pr else " |"))
        if pr:
            lines += ["", f"Paper: its nominal for {paper.get('setup', 'this set-up')}."]
    if "step_response" in s:
        lines += [f"Step of {format_number(s.get('step_voltage_v'))} V, per volt:", "",
                  "| | nominal | min | max |", "|---|---|---|---|"]
        for key, r in s["step_response"].items():
            lines.append(f"| {key} | {format_number(r['nominal'])} | {format_number(r['min'])} | "
                         f"{format_number(r['max'])} |")
        ps = paper.get("step_response")
        if ps:
            lines += ["", f"Paper Fig. 12: ν {ps['v']['nominal']} in [{ps['v']['min']}, "
                      f"{ps['v']['max']}] m/s, ω {ps['omega']['nominal']} in "
                      f"[{ps['omega']['min']}, {ps['omega']['max']}] rad/s per volt."]
    sens = s.get("sensitivity") or {}
    if sens:
        lines += ["", f"**Sensitivity** ({s.get('sensitivity_method', 'rank correlation')}):",
                  ""]
        for key, r in sens.items():
            rows = r.get("rows") or []
            if not r.get("ranked"):
                lines.append(f"- {key}: {r.get('note', 'held back')}")
                continue
            shown = [d for d in rows if d["significant"]] or rows[:1]
            lines.append(f"- {key}: {r.get('note', '')}: " + ", ".join(
                f"{d['parameter']} (ρ {d['rho']:+.2f}, p_adj {format_number(d['p_adjusted'])})"
                for d in shown[:5]))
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

def log_study(rec: rr.RecordingStream, study: StudyResult, *,
              summary: dict[str, Any] | None = None) -> None:
    """Log ``study`` to the open stream ``rec`` (entities under :data:`STUDY_ROOT`)."""


    s = summary if summary is not None else study.summary()
    root = STUDY_ROOT
    rec.log(f"{root}/top", rr.Transform3D(scale=[1.0, -1.0, 1.0]), static=True)  # y up
    outs = with_series(study)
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


    root = STUDY_ROOT
    cx, cy, half = _bounds(study)
    top = rrb.Spatial2DView(  # origin above the mirror transform of /study/top: y up
        name="Sample paths x–y [m] (y up)", origin=root, contents=[f"+ {root}/top/**"],
        visual_bounds=rrb.VisualBounds2D(x_range=[cx - 1.15 * half, cx + 1.15 * half],
                                         y_range=[-(cy + 1.15 * half), -(cy - 1.15 * half)]),
        background=rrb.Background(color=[250, 250, 250]))

    axis = time_axis(float(study.scenario.duration_s))

    def ts(name: str, key: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=f"{root}/series/{key}", axis_x=axis,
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
    spawned viewer, a running viewer at ``connect`` (``""``: the local default URL); see
    :func:`~ddwmr_twin.sinks.rerun.record.send_to_sinks`.

    Returns the file path if one was written.

    Raises:
        OutputError: the file cannot be written.
        ViewerConnectionError: a live viewer could not be reached (the file, if any, has been
            written).
    """
    if path is None and not spawn and connect is None:
        return None
    s = summary if summary is not None else study.summary()
    return send_to_sinks(lambda rec: log_study(rec, study, summary=s),
                         blueprint=study_blueprint(study), path=path, spawn=spawn,
                         connect=connect, application_id=f"{APPLICATION_ID}_study")
