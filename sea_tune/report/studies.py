"""The figures of the studies: a front's points linked to their table rows, a robustness study, a bench run."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import style
from .data import ReportData, finite, on_model, varied_problem
from .tables import point_id


def _axes(new_figure: Any, rows: int, width: float = 7.5, height: float = 3.0) -> tuple[Any, np.ndarray]:
    fig, ax = new_figure(rows, 1, width, height)
    fig.set_layout_engine("constrained")  # small figures: the engine's extra draw costs little here
    return fig, ax[:, 0]


def fronts_figure(data: ReportData) -> Any:
    """Each controller's certified points, every marker an SVG link to its row of the table of points."""
    from ..fronts.metrics import get_metric

    fr = data.result
    with style.house_style() as new_figure:
        fig, (ax,) = _axes(new_figure, 1, height=4.8)
        for curve in fr.curves:
            c = style.colour(curve.controller)
            best = curve.nondominated()
            ax.plot([p.x for p in best], [p.y for p in best], "-", color=c, lw=1.4, label=f"{curve.controller} ({len(best)} points)")
            for i, p in enumerate(curve.points):
                if not p.certified:
                    continue
                (mark,) = ax.plot([p.x], [p.y], "o", ms=5, color=c, mfc="none" if p.dominated else c,
                                  gid="marker-" + point_id(curve.controller, i))
                mark.set_url("#" + point_id(curve.controller, i))  # matplotlib writes <a xlink:href> around the marker
            for ref in curve.references:
                xv, yv = ref.metrics.get(fr.x), ref.metrics.get(fr.y)
                if finite(xv) and finite(yv):
                    star = "analytic" in ref.label
                    ax.plot([xv], [yv], "*" if star else "D", color=c, ms=11 if star else 7, mec="k", ls="none",
                            label=f"{curve.controller}: {ref.label}" + ("" if ref.passive else " (not passive)"))
        ax.set_xlabel(_with_unit(get_metric(fr.x).label))
        ax.set_ylabel(_with_unit(get_metric(fr.y).label))
        ax.set_title(f"{fr.problem}: certified trade-off fronts ({fr.model} model, {fr.method})")
        ax.legend(fontsize=7.5)
        return fig


def _with_unit(label: str) -> str:
    """A metric's label with its unit in parentheses (a dimensionless one says so)."""
    return label if label.rstrip().endswith(")") else f"{label} (dimensionless)"


def spread_figure(data: ReportData) -> Any:
    """Bandwidth and resonance peak of every plant of a robustness study, the nominal one marked and the spread shaded."""
    rep = data.result
    with style.house_style() as new_figure:
        fig, axes = _axes(new_figure, 2, height=2.2)
        c = style.colour(rep.controller)
        for ax, key, spread, label in ((axes[0], "bandwidth_hz", rep.bandwidth_hz, "bandwidth (Hz)"),
                                       (axes[1], "peak_db", rep.peak_db, "resonance peak (dB)")):
            kinds = [(k, [getattr(cs, key) for cs in rep.cases if cs.kind == k]) for k in ("corner", "sample")]
            for row, (kind, vals) in enumerate(kinds):
                ax.plot(vals, np.full(len(vals), row), "o" if kind == "corner" else ".", color=c, ms=5, ls="none", label=kind)
            ax.plot([getattr(rep.nominal, key)], [0.5], "D", color=c, mec="k", ms=8, ls="none", label="nominal")
            if all(finite(x) for x in spread):
                ax.axvspan(spread[0], spread[1], color=c, alpha=0.12, lw=0)
            ax.set_yticks([0, 1], ["corners", "samples"])
            ax.set_ylim(-0.7, 1.7)
            ax.set_xlabel(label)
            ax.set_ylabel("plants (by kind)")
            ax.legend(fontsize=7.5, loc="upper right")
        errs = ", ".join(f"{k} +-{100 * v:g} %" for k, v in rep.errors.items())
        axes[0].set_title(f"{rep.controller}: {len(rep.cases)} plants, {errs}")
        return fig


def worst_impedance_figure(data: ReportData) -> Any:
    """|Z| and Re Z of the nominal plant's loop and of the worst plant's (the smallest min Re Z), rebuilt from the study's gains."""
    from ..design.rules import closed_loop
    from ..model.controllers import get_controller

    rep = data.result
    worst = rep.worst_margin.get("errors")
    if not isinstance(worst, dict):
        return None
    ctrl = get_controller(rep.controller)
    gains = ctrl.gains_from_dict(rep.gains)
    with style.house_style() as new_figure:
        fig, (mag, re) = _axes(new_figure, 2, height=2.8)
        colour = style.colour(rep.controller)
        for role, errors, label in (("reference", {}, "nominal plant"), ("tuned", worst, "worst plant: " + _errors(worst))):
            loop = closed_loop(ctrl, on_model(varied_problem(data.problem, errors), rep.model), gains)
            r = loop.response(loop.log_grid_hz(400))
            kw = {**style.line_style(rep.controller, role), "color": colour}
            mag.plot(r.frequency_hz, np.abs(r.Z), label=label, **kw)
            re.plot(r.frequency_hz, r.Z.real, label=label, **kw)
        m, at = rep.worst_margin.get("min_re_z"), rep.worst_margin.get("hz")
        if finite(m) and finite(at):
            re.plot([at], [m], "v", color=colour, mec="k", ms=7, ls="none", label=f"worst min Re Z {m:.4g} at {at:.4g} Hz")
        re.axhline(0.0, color=style.MARK_COLOUR, lw=0.8)
        for a, lab in ((mag, "|Z| (N m s/rad)"), (re, "Re Z (N m s/rad)")):
            a.set_xscale("log")
            a.set_xlabel(style.FREQUENCY)
            a.set_ylabel(lab)
            a.legend(fontsize=7.5, loc="upper left")
        mag.set_yscale("log")
        mag.set_title(f"{rep.controller}: the apparent impedance on the nominal and the worst plant")
        return fig


def _errors(errors: dict[str, float]) -> str:
    return ", ".join(f"{k} {100 * v:+.3g} %" for k, v in errors.items()) or "nominal"


def identification_figure(data: ReportData) -> Any:
    """Identified points (magnitude and phase) against the model's response at the same frequencies."""
    sim = data.result
    res = sim.result
    if not getattr(res, "points", None):
        return None
    from ..design.rules import closed_loop

    f = np.array([p.frequency_hz for p in res.points])
    sat = np.array([p.saturated for p in res.points], bool)
    loop = closed_loop(sim.controller, data.problem, data.gains)
    grid = np.logspace(math.log10(f.min()), math.log10(min(f.max(), 0.999 * loop.valid_below_hz)), 300)
    model = loop.response(grid)["H" if res.kind == "torque" else "Z"]
    c = style.colour(sim.controller)
    with style.house_style() as new_figure:
        fig, (mag, ph) = _axes(new_figure, 2, height=2.8)
        mag.plot(grid, np.abs(model), color=c, lw=1.4, label=f"model ({data.problem.name})")
        ph.plot(grid, np.degrees(np.angle(model)), color=c, lw=1.4)
        for mask, marker, label in ((~sat, "o", "identified"), (sat, "x", "saturated (> 1 % of the window)")):
            if mask.any():
                mag.plot(f[mask], [p.magnitude for p, m in zip(res.points, mask) if m], marker, color="k" if marker == "o" else "red",
                         ms=4, ls="none", mfc="none", label=label)
                ph.plot(f[mask], [p.phase_deg for p, m in zip(res.points, mask) if m], marker, color="k" if marker == "o" else "red",
                        ms=4, ls="none", mfc="none")
        unit = "|H| (dimensionless)" if res.kind == "torque" else "|Z| (N m s/rad)"
        for a, lab in ((mag, unit), (ph, style.PHASE)):
            a.set_xscale("log")
            a.set_xlabel(style.FREQUENCY)
            a.set_ylabel(lab)
        mag.set_yscale("log")
        mag.legend(fontsize=7.5, loc="lower left")
        mag.set_title(f"{sim.controller}: {sim.experiment}, identified on the bench")
        return fig


#: samples of a time trace drawn as they are; a longer run is drawn as its min/max envelope in this many buckets
TRACE_POINTS = 4000


def envelope(t: np.ndarray, y: np.ndarray, buckets: int = TRACE_POINTS // 2) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` as drawn: every sample of a short run; for a long one each bucket's minimum and maximum, in time order.

    A 35-minute identification at 1 kHz is two million samples: drawn as
    they are, the SVG is 150 MB and shows the same band of ink. The envelope
    keeps every extreme, so no peak is hidden.
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    if t.size <= 2 * buckets:
        return t, y
    edges = np.linspace(0, t.size, buckets + 1).astype(int)
    ilo = np.array([a + int(np.argmin(y[a:b])) for a, b in zip(edges[:-1], edges[1:])])
    ihi = np.array([a + int(np.argmax(y[a:b])) for a, b in zip(edges[:-1], edges[1:])])
    first = ilo <= ihi
    idx = np.column_stack([np.where(first, ilo, ihi), np.where(first, ihi, ilo)]).ravel()
    return t[idx], y[idx]


def traces_figure(data: ReportData) -> Any:
    """The run's desired and measured torque against time (an identification run; the impact has its own figure)."""
    log = data.result.log
    cols = [k for k in ("tau_d", "tau_k") if k in log.columns]
    if data.result.experiment == "impact" or "time_s" not in log.columns or not cols:
        return None
    names = {"tau_d": "desired torque", "tau_k": "measured spring torque"}
    with style.house_style() as new_figure:
        fig, (ax,) = _axes(new_figure, 1, height=3.2)
        for k in cols:
            ax.plot(*envelope(log["time_s"], log[k]), lw=0.6, label=names[k])
        ax.set_xlabel(style.TIME)
        ax.set_ylabel("torque (N m)")
        ax.set_title(f"{data.result.controller}: {data.result.experiment}, torques")
        ax.legend(fontsize=7.5, loc="upper right")
        return fig


def impact_figure(data: ReportData) -> Any:
    """Output velocity and torques of an impact run."""
    sim = data.result
    if sim.experiment != "impact":
        return None
    log = sim.log
    with style.house_style() as new_figure:
        fig, (v, tq) = _axes(new_figure, 2, height=2.6)
        v.plot(*envelope(log["time_s"], log["theta_dot"]), color=style.colour(sim.controller), lw=1.0)
        v.set_ylabel("output velocity (rad/s)")
        tq.plot(*envelope(log["time_s"], log["tau_k"]), lw=0.9, label="measured spring torque")
        tq.plot(*envelope(log["time_s"], log["contact_torque"]), lw=0.9, label="contact torque")
        tq.set_ylabel("torque (N m)")
        tq.legend(fontsize=7.5, loc="upper right")
        for a in (v, tq):
            a.set_xlabel(style.TIME)
        v.set_title(f"{sim.controller}: impact (rebound ratio {sim.result.rebound_ratio:.3g})")
        return fig
