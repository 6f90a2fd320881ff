"""Readable text for reports and tuning results, shared by the subcommands."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ..model.gains import NON_TUNABLE


def fmt(x: Any, spec: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "inf" if isinstance(x, float) and x > 0 else "-"
    return format(x, spec)


def gains_text(g: dict[str, float]) -> str:
    return " ".join(f"{k}={fmt(v, '.5g')}" for k, v in g.items() if k not in NON_TUNABLE)


def format_model(impl: dict[str, Any] | None) -> str:
    """One line saying which model the figures are about, and where it stops holding."""
    if impl is None:
        return "ideal continuous model (paper Section 3): no sampling, delay, derivative filter or leak"
    return (f"implementation model: {impl['sample_hz']:g} Hz, {impl['delay_samples']} sample(s) of delay after the hold, "
            f"torque derivatives through {impl['torque_derivative_filter_hz']:g} Hz, integrator leak {impl['integrator_leak']:g}; "
            f"passivity certified on 0-{impl['passivity_band_hz']:g} Hz, responses valid below {impl['sample_hz'] / 2:g} Hz")


def format_reports(reports: Sequence[Any]) -> str:
    """A readable table of :class:`~sea_tune.analysis.summary.LoopSummary` objects."""
    head = ["controller", "stable", "BW Hz", "peak dB", "passive", "min ReZ", "at Hz", "delay ms", "|Z| dB",
            "noise rms N m (tau / qdot / thetaddot)"]
    rows = []
    for r in reports:
        noise = " / ".join(fmt(r.noise_rms.get(s), ".3g") for s in ("torque", "motor_velocity", "output_acceleration"))
        rows.append([
            r.name,
            "yes" if r.stable else "NO",
            fmt(r.bandwidth_hz, ".4f"),
            fmt(r.resonance_peak_db, ".3f"),
            "yes" if r.passive else "NO",
            fmt(r.min_re_z, ".3g"),
            fmt(r.min_re_z_hz, ".3g"),
            fmt(r.margins.get("delay_ms"), ".3g"),
            fmt(r.impedance_db_mean, ".2f"),
            noise,
        ])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    out = [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]
    out.append("")
    out += [f"{r.name:<10} {gains_text(r.gains)}" for r in reports]
    return "\n".join(out)


def parse_fraction(flag: str, text: str) -> float:
    """A command-line settling band: a number in (0, 1), else a one-line user error naming ``flag``."""
    from ..analysis.step import check_settling_band
    from ..errors import SeaTuneError

    try:
        value = float(text)
    except ValueError:
        raise SeaTuneError(f"{flag} must be a number in (0, 1), e.g. 0.02 for 2 %, got {text!r}") from None
    return check_settling_band(value, flag)


def format_steps(reports: Sequence[Any]) -> str:
    """The step figures of :class:`~sea_tune.analysis.summary.LoopSummary` objects, one row each."""
    head = ["controller", "overshoot %", "rise ms", "settling ms", "peak ms", "ss error", "undershoot %"]
    keys = [("overshoot_pct", ".3g"), ("rise_time_ms", ".3g"), ("settling_time_ms", ".4g"), ("peak_time_ms", ".3g"),
            ("steady_state_error", ".3g"), ("undershoot_pct", ".3g")]
    rows = [[r.name] + [fmt(r.step.get(k), spec) for k, spec in keys] for r in reports]
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]) + "\n"


def format_step(result: Any) -> str:
    """A bench step's figures (:class:`~sea_tune.bench.step.StepResult`) as text."""
    f, p = result.figures, result.protocol
    out = [f"step of {p.amplitude_nm:g} N m for {p.duration_s:g} s, output locked; figures per N m, at the samples, "
           f"final value the mean of the last tenth"]
    out += [f"  {k:<20} {fmt(getattr(f, k))}" for k in ("overshoot_pct", "rise_time_ms", "settling_time_ms", "peak_time_ms",
                                                        "steady_state_value", "steady_state_error", "undershoot_pct")]
    if result.saturation is not None:
        out.append(f"  saturated            {100 * result.saturation:.1f} % of the samples")
    return "\n".join(out)


def format_solve(res: Any) -> str:
    """Readable summary of a :class:`~sea_tune.tuning.result.TuneResult`, next to its reference."""
    out = [f"sea-tune solve {res.controller}: status {res.status}"]
    out.append("model: " + format_model(res.implementation))
    rows = [("", "tuned", "reference")]
    t, r = res.report, res.reference

    def val(rep: Any, key: str, spec: str = ".4g") -> str:
        return "-" if rep is None else fmt(getattr(rep, key), spec)

    rows.append(("bandwidth Hz", val(t, "bandwidth_hz", ".4f"), val(r, "bandwidth_hz", ".4f")))
    rows.append(("resonance peak dB", val(t, "resonance_peak_db", ".4f"), val(r, "resonance_peak_db", ".4f")))
    for s in (r.noise_asd_peak if r is not None else {}):
        rows.append((
            f"{s} noise ASD peak N m",
            "-" if t is None else fmt(t.noise_asd_peak[s]["asd"], ".4g"),
            fmt(r.noise_asd_peak[s]["asd"], ".4g"),
        ))
    rows.append(("mean |Z| dB (impedance band)", val(t, "impedance_db_mean", ".3f"), val(r, "impedance_db_mean", ".3f")))
    rows.append(("passive (exact)" if res.implementation is None else f"passive (proved, 0-{res.implementation['passivity_band_hz']:g} Hz)", "-" if t is None else ("yes" if t.passive else "NO"), "-" if r is None else ("yes" if r.passive else "NO")))
    rows.append(("min Re Z N m s/rad", val(t, "min_re_z", ".3g"), val(r, "min_re_z", ".3g")))
    w = [max(len(row[i]) for row in rows) for i in range(3)]
    out += ["  " + "  ".join(c.ljust(w[i]) for i, c in enumerate(row)).rstrip() for row in rows]
    if t is not None and r is not None:
        out.append(f"  mean |Z| is {r.impedance_db_mean - t.impedance_db_mean:.2f} dB lower than the reference")
    ex = getattr(res, "impedance_excess", None)
    if ex:  # the mean can improve while |Z| rises above the reference's over part of the band
        band = f"{ex['band_hz'][0]:g}-{ex['band_hz'][1]:g} Hz"
        if ex["max_db"] > 0:
            out.append(f"  |Z| rises up to {ex['max_db']:.2f} dB above the reference's (at {ex['at_hz']:.3g} Hz, in {band})")
        else:
            out.append(f"  |Z| is below the reference's everywhere in {band} (closest: {-ex['max_db']:.2f} dB below, at {ex['at_hz']:.3g} Hz)")
    if res.gains is not None:
        out.append("gains: " + gains_text(res.gains.as_dict()))
    if res.reference is not None:
        out.append(f"reference: {res.reference_source}: " + gains_text(res.reference.gains))
        if not res.reference.passive:
            out.append(f"  the reference is NOT passive ({res.reference.passivity})")
    out.append("binding: " + (", ".join(res.binding) or "none"))
    for c in res.checks:
        out.append(f"  [{'ok' if c['ok'] else 'VIOLATED'}] {c['requirement']}")
    out.append(starts_text(res.solver))
    out.append(f"solve time {res.solve_time_s:.3f} s; {res.message}")
    return "\n".join(out)


def starts_text(info: dict[str, Any]) -> str:
    """How the multi-start went: starts, converged, distinct optima, certified, and the certified spread."""
    if "starts" not in info:
        return f"method: {info.get('method', '?')}"
    spread = info.get("certified_objective_spread_db")
    parts = [f"{info['starts']} starts", f"{info.get('converged', 0)} converged",
             f"{info.get('distinct_optima', 0)} distinct optima", f"{info.get('certified', 0)} certified"]
    if spread is not None:
        parts.append(f"certified objectives within {spread:.3g} dB")
    rounds = info.get("scenario_rounds")
    if rounds:  # robust: the scenarios were posed in rounds, every one checked at the end
        proved = isinstance(rounds[-1].get("full_check"), str)
        parts.append(f"then {len(rounds) - 1} scenario round(s), {info.get('scenarios_posed')} of "
                     f"{info.get('scenarios_checked')} scenarios posed in the NLP"
                     + (f", all {info.get('scenarios_checked')} proved" if proved else ""))
    return f"method: {info.get('method', '?')}: " + ", ".join(parts)


def format_bench(result: Any) -> str:
    """Identified points, or an impact's metrics, as text."""
    if hasattr(result, "points"):
        unit = "" if result.kind == "torque" else " N m s/rad"
        out = [f"{'frequency Hz':>12}  {'magnitude' + unit:>20}  {'phase deg':>9}  periods  saturation"]
        out += [f"{p.frequency_hz:12.4g}  {p.magnitude:20.5g}  {p.phase_deg:9.2f}  {p.periods:7.3g}  "
                + ("   -" if p.saturation is None else f"{100 * p.saturation:6.1f} %" + (" SATURATED" if p.saturated else ""))
                for p in result.points]
        if result.torque_limit is None:
            out.append("saturation not assessed: the log needs tau_m and a torque limit (--torque-limit)")
        else:
            out.append(f"saturated: {result.saturated_points} of {len(result.points)} points (more than 1 % of their "
                       f"window above the {result.torque_limit:g} N m torque limit)"
                       + ("; MOSTLY SATURATED: this is the saturated loop's response" if result.mostly_saturated else ""))
        if result.pause is not None:
            pz = result.pause
            out.append(f"torque in the pauses: median RMS {pz.median_rms:.3g} N m, max {pz.max_rms:.3g} N m over "
                       f"{pz.pauses} pauses; threshold {pz.threshold:.3g} N m (10 sigma); persistence "
                       f"{pz.persistence:.2f} (sustained at 0.75 or more): "
                       + ("OSCILLATING" if pz.oscillating else "settled"))
        return "\n".join(out)
    d = result.to_dict()
    return "\n".join(f"  {k:<22} {fmt(v) if isinstance(v, float) or v is None else v}" for k, v in d.items())


def format_adaptation(ad: dict[str, Any]) -> str:
    """MRAC's adaptation in a run (``Simulation.adaptation``) as text."""
    c = ad["c_hat"]
    if not (ad["adapt_c"] or ad["adapt_b"]):
        return f"MRAC adaptation frozen: c_hat = {fmt(c['start'])}, b_hat = {fmt(ad['b_hat']['start'])}"
    line = (f"MRAC adaptation (rho {ad['rho']:g}, sigma {ad['sigma']:g}"
            + (", b_hat adapting" if ad["adapt_b"] else ", b_hat frozen")
            + f"): c_hat from {fmt(c['start'])} over [{fmt(c['min'])}, {fmt(c['max'])}], ending at {fmt(c['end'])}")
    if ad["adapt_b"]:
        b = ad["b_hat"]
        line += f"; b_hat over [{fmt(b['min'])}, {fmt(b['max'])}]"
    if ad["frozen_loop_stable"] is False:
        line += ("\nDIVERGED: the loop frozen at those values is unstable; lower rho (simulate --gains) "
                 "or freeze the adaptation ([bench] adapt = false)")
    return line


def format_front(front: Any) -> str:
    """Readable summary of a :class:`~sea_tune.fronts.result.Front`: one table per controller."""
    out = [f"sea-tune pareto: {front.y} against {front.x} ({front.method}, {front.model} model, problem {front.problem})"]
    swept = front.settings.get("swept", front.x)
    for curve in front.curves:
        ok = sum(p.certified for p in curve.points)
        nd = len(curve.nondominated())
        out.append(f"{curve.controller}: {ok}/{len(curve.points)} certified, {nd} non-dominated")
        if curve.why_empty:
            out.append(f"  {curve.why_empty}")
        rows = [("#", "epsilon", front.x, front.y, "status", "")]
        for i, p in enumerate(curve.points):
            note = "dominated" if p.dominated else ""
            rows.append((str(i), fmt(p.epsilon, ".4g"), fmt(p.x, ".5g"), fmt(p.y, ".5g"), str(p.status),
                         note + (" repaired" if p.repaired else "")))
        w = [max(len(r[j]) for r in rows) for j in range(len(rows[0]))]
        out += ["  " + "  ".join(c.ljust(w[j]) for j, c in enumerate(r)).rstrip() for r in rows]
        for ref in curve.references:
            out.append(f"  {ref.label}: {front.x} {fmt(ref.metrics.get(front.x), '.5g')}, {front.y} "
                       f"{fmt(ref.metrics.get(front.y), '.5g')}" + ("" if ref.passive else " (not passive)"))
    out.append(f"swept bound: {swept}; each point is a certified tuning (status optimal) or keeps its failure status")
    return "\n".join(out)


def format_robustness(rep: Any) -> str:
    """Readable summary of a :class:`~sea_tune.fronts.robust.RobustnessReport`."""
    box = ", ".join(f"{k} +-{100 * e:g} %" for k, e in rep.errors.items())
    n = len(rep.cases)
    out = [f"sea-tune robust {rep.controller} ({rep.model} model): {n} plants ({box}; nominal, corners, samples)",
           "gains: " + gains_text(rep.gains),
           f"  stable: {100 * rep.stable_fraction:.1f} % of plants; stable and passive on the certified band: {100 * rep.passive_fraction:.1f} %",
           f"  bandwidth Hz: {fmt(rep.bandwidth_hz[0], '.4g')} to {fmt(rep.bandwidth_hz[1], '.4g')} (nominal {fmt(rep.nominal.bandwidth_hz, '.4g')})",
           f"  resonance peak dB: {fmt(rep.peak_db[0], '.4g')} to {fmt(rep.peak_db[1], '.4g')} (nominal {fmt(rep.nominal.peak_db, '.4g')})"]
    w = rep.worst_margin
    if w:
        where = ", ".join(f"{k} {100 * e:+.3g} %" for k, e in w["errors"].items())
        out.append(f"  worst passivity margin: min Re Z {fmt(w['min_re_z'], '.4g')} N m s/rad at {fmt(w['hz'], '.4g')} Hz ({where})")
    d = rep.worst_delay_margin
    if d:
        where = ", ".join(f"{k} {100 * e:+.3g} %" for k, e in d["errors"].items())
        out.append(f"  worst delay margin: {fmt(d['delay_ms'], '.4g')} ms ({where})")
    bad = [c for c in rep.cases if c.stable is None]
    if bad:
        out.append(f"  {len(bad)} plant(s) could not be analysed: {bad[0].message}")
    return "\n".join(out)
