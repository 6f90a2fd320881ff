"""The tables of a report, by kind of result: the summaries, a tuning's constraints and certificate, a front's points."""

from __future__ import annotations

import math
from dataclasses import asdict
from typing import Any

from .data import ReportData, finite
from .document import Table


def num(x: Any, fmt: str = ".4g") -> str:
    """A number as a table shows it: ``inf`` and ``nan`` in words, None as a dash."""
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        if math.isnan(x):
            return "nan"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return format(x, fmt)
    return str(x)


def gains_text(gains: dict[str, Any] | None) -> str:
    return "-" if not gains else ", ".join(f"{k} = {num(v, '.6g')}" for k, v in gains.items())


SUMMARY_COLUMNS = ("design", "stable", "bandwidth (Hz)", "peak (dB)", "passive", "certified band (Hz)", "min Re Z (N m s/rad)",
                   "at (Hz)", "first Re Z < 0 (Hz)", "delay margin (ms)", "gain margin (dB)", "mean |Z| (dB)",
                   "noise RMS (N m)", "gains")


def summary_table(data: ReportData) -> Table:
    """One row per design drawn: the figures its JSON holds."""
    rows = []
    for s in data.subjects:
        r = s.summary
        band = "[{}, {}]".format(*(num(x, "g") for x in r.passivity_band_hz))
        rows.append((s.label, num(r.stable), num(r.bandwidth_hz), num(r.resonance_peak_db), num(r.passive), band,
                     num(r.min_re_z), num(r.min_re_z_hz), num(r.first_nonpassive_hz), num(r.margins.get("delay_ms")),
                     num(r.margins.get("gain_db")), num(r.impedance_db_mean),
                     ", ".join(f"{k}: {num(v)}" for k, v in r.noise_rms.items()), gains_text(r.gains)))
    return Table("summary", "Summary of each design", SUMMARY_COLUMNS, tuple(rows),
                 note="The figures of the JSON result, as drawn in the figures above.")


def skipped_table(data: ReportData) -> list[Table]:
    skipped = getattr(data.result, "skipped", {}) or {}
    if not skipped:
        return []
    return [Table("skipped", "Controllers not analysed", ("controller", "why"), tuple((k, v) for k, v in skipped.items()))]


def analysis_tables(data: ReportData) -> list[Table]:
    return [summary_table(data), *skipped_table(data)]


def tuning_tables(data: ReportData) -> list[Table]:
    """The summary, then for each tuning its binding constraints, its checks and its certificate."""
    out = [summary_table(data)]
    results = data.result if isinstance(data.result, list) else [data.result]
    for res in results:
        c = res.controller
        out.append(Table(f"outcome-{c}", f"{c}: outcome", ("field", "value"), (
            ("status", str(res.status)), ("objective (dB)", num(res.objective)),
            ("binding constraints", ", ".join(res.binding) or "none"), ("reference", res.reference_source or "-"),
            ("message", res.message))))
        out.append(Table(f"checks-{c}", f"{c}: every constraint, checked exactly", ("constraint", "check", "ok", "slack"),
                         tuple((str(k.get("name", "")), str(k.get("words", "")), num(k.get("ok")), num(k.get("slack")))
                               for k in res.checks)))
        if res.certificate is not None:
            cert = asdict(res.certificate)
            out.append(Table(f"certificate-{c}", f"{c}: passivity certificate", ("field", "value"),
                             tuple((k, _cell(v)) for k, v in cert.items())))
    return out


def _cell(v: Any) -> str:
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_cell(x) for x in v) + "]"
    return num(v) if isinstance(v, (int, float)) or v is None else str(v)


def point_id(controller: str, i: int) -> str:
    """The anchor of a front's point ``i`` of ``controller``: the figure's marker links to its table row."""
    return f"point-{controller}-{i}"


def front_tables(data: ReportData) -> list[Table]:
    """Every point of every curve, with its gains and certificate, each row an anchor the front's figure links to."""
    fr = data.result
    rows, ids = [], []
    for curve in fr.curves:
        for i, p in enumerate(curve.points):
            rep = None if p.result is None else p.result.report
            cert = "-" if rep is None else f"{'passive' if rep.passive else 'not passive'}; min Re Z {num(rep.min_re_z)} " \
                                           f"at {num(rep.min_re_z_hz)} Hz; {rep.passivity}"
            rows.append((f"{curve.controller} #{i}", num(p.x), num(p.y), str(p.status), num(p.certified),
                         num(p.dominated), cert, gains_text(p.gains)))
            ids.append(point_id(curve.controller, i))
    cols = ("point", fr.x, fr.y, "status", "certified", "dominated", "certificate", "gains")
    return [Table("points", "Every point of the fronts", cols, tuple(rows), tuple(ids),
                  note="Each marker of the figure links to its row here.")]


def robust_tables(data: ReportData) -> list[Table]:
    rep = data.result
    head = (("controller", rep.controller), ("gains", gains_text(rep.gains)), ("model", rep.model),
            ("errors", ", ".join(f"{k} +-{100 * v:g} %" for k, v in rep.errors.items())),
            ("bandwidth spread (Hz)", " to ".join(num(x) for x in rep.bandwidth_hz)),
            ("peak spread (dB)", " to ".join(num(x) for x in rep.peak_db)),
            ("stable fraction", num(rep.stable_fraction)), ("passive fraction", num(rep.passive_fraction)),
            ("worst min Re Z (N m s/rad)", f"{num(rep.worst_margin.get('min_re_z'))} at {num(rep.worst_margin.get('hz'))} Hz"),
            ("worst delay margin (ms)", num(rep.worst_delay_margin.get("delay_ms"))))
    cases = tuple((c.kind, ", ".join(f"{k} {100 * v:+.3g} %" for k, v in c.errors.items()), num(c.stable), num(c.passive),
                   num(c.bandwidth_hz), num(c.peak_db), num(c.min_re_z), num(c.delay_margin_ms), c.message) for c in rep.cases)
    cols = ("plant", "errors", "stable", "passive", "bandwidth (Hz)", "peak (dB)", "min Re Z (N m s/rad)", "delay margin (ms)",
            "message")
    return [Table("robustness", "Robustness", ("field", "value"), head), Table("cases", "Every plant", cols, cases)]


def simulation_tables(data: ReportData) -> list[Table]:
    sim = data.result
    d = sim.result.to_dict()
    rows = tuple((k, _cell(v)) for k, v in d.items() if not isinstance(v, (list, dict)))
    out = [Table("simulation", f"{sim.controller}: {sim.experiment}", ("field", "value"),
                 (("simulated (s)", num(sim.simulated_s)), ("wall time (s)", num(sim.wall_s)), *rows))]
    points = getattr(sim.result, "points", None)
    if points:
        cols = ("frequency (Hz)", "|value|", "phase (deg)", "saturated")
        out.append(Table("points", "Identified points", cols, tuple(
            (num(p.frequency_hz), num(p.magnitude), num(p.phase_deg), num(p.saturated))
            for p in points)))
    return out


def worst_errors_text(errors: dict[str, float]) -> str:
    return ", ".join(f"{k} {100 * v:+.3g} %" for k, v in errors.items() if finite(v)) or "nominal"
