"""The frequency-response figures of an analysis or a tuning: torque transfer, impedance, Re Z, noise, Nyquist.

Each function draws a :class:`~.data.ReportData` and returns a matplotlib
Figure. The curves are the subjects' responses as they are (every grid
point, no smoothing); the marks are the summaries' own figures.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ..model.plant import SENSORS
from . import style
from .data import ReportData, Subject, finite

#: -3 dB: the bandwidth's threshold, |H| = |H(0)| / sqrt(2)
HALF_POWER = 1.0 / math.sqrt(2.0)


def _figure(new_figure: Any, rows: int, cols: int = 1, width: float = 9.6, height: float = 2.9) -> tuple[Any, np.ndarray]:
    """A figure of ``rows`` panels, the legends' room on the right (a fixed layout: no layout engine's extra draws)."""
    fig, axes = new_figure(rows, cols, width, height)
    fig.subplots_adjust(left=0.85 / width, right=1 - 2.5 / width, top=1 - 0.32 / (height * rows), bottom=0.5 / (height * rows), hspace=0.42)
    return fig, axes


def _freq_axes(ax: Any, ylabel: str, log_y: bool = True) -> None:
    ax.set_xscale("log")
    style.plain_log_ticks(ax.xaxis)
    if log_y:
        ax.set_yscale("log")
        style.plain_log_ticks(ax.yaxis, minor=False)  # magnitudes span many decades: majors suffice
    ax.set_xlabel(style.FREQUENCY)
    ax.set_ylabel(ylabel)
    ax.grid(True, which="both", alpha=0.3)


def _phase_deg(v: np.ndarray) -> np.ndarray:
    """Unwrapped phase in degrees, as :meth:`FrequencyResponse.to_dict` gives it."""
    return np.degrees(np.unwrap(np.angle(v)))


def _legend(ax: Any) -> None:
    """The legend beside the panel: it hides no curve, and a fixed place costs nothing to find."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=7.5)


def _magnitude_and_phase(mag: Any, ph: Any, data: ReportData, which: str, phase: Any) -> None:
    """Each subject's ``which`` ("H" or "Z") as magnitude and ``phase(values)``, and the plant's as a thin line."""
    if data.plant is not None:
        kw = style.line_style("", "plant")
        v = getattr(data.plant, which)
        mag.plot(data.plant.frequency_hz, np.abs(v), label="plant, no control", gid=f"{which}:plant", **kw)
        ph.plot(data.plant.frequency_hz, phase(v), gid=style.line_id(f"{which}-phase", "plant"), **kw)
    for s in data.subjects:
        kw = style.line_style(s.controller, s.role)
        v = getattr(s.response, which)
        mag.plot(s.frequency_hz, np.abs(v), label=s.label, gid=style.line_id(which, s.label), **kw)
        ph.plot(s.frequency_hz, phase(v), gid=style.line_id(f"{which}-phase", s.label), **kw)


def bode_figure(data: ReportData) -> Any:
    """The torque transfer |H| and its phase, with the target bandwidth and -3 dB marked."""
    with style.house_style() as new_figure:
        fig, ax = _figure(new_figure, 2)
        mag, ph = ax[0, 0], ax[1, 0]
        _magnitude_and_phase(mag, ph, data, "H", _phase_deg)
        for s in data.subjects:
            kw = style.line_style(s.controller, s.role)
            bw, h0 = s.summary.bandwidth_hz, s.summary.dc_gain
            if finite(bw) and finite(h0):  # the summary's bandwidth, on its curve's -3 dB level
                mag.plot([bw], [abs(h0) * HALF_POWER], "o", ms=4, color=kw["color"], mfc="white", gid=style.line_id("bandwidth-mark", s.label))
        mag.axhline(HALF_POWER, color=style.MARK_COLOUR, lw=0.8, ls="-.", label="-3 dB (|H(0)| = 1)")
        if data.target_bandwidth_hz:
            for a in (mag, ph):
                a.axvline(data.target_bandwidth_hz, color=style.MARK_COLOUR, lw=0.9, ls="--")
            mag.annotate(f"target {data.target_bandwidth_hz:g} Hz", (data.target_bandwidth_hz, HALF_POWER),
                         xytext=(4, -14), textcoords="offset points", fontsize=8)
        _freq_axes(mag, "|H| (N m/N m)")
        _freq_axes(ph, style.PHASE, log_y=False)
        mag.set_title("Torque transfer H = tau_k / tau_d (circles: each design's -3 dB bandwidth)")
        _legend(mag)
        return fig


def _band_top(subjects: list[Subject]) -> float:
    """The smallest top of the subjects' certified bands, Hz (inf for the ideal model's whole axis)."""
    tops = [float(s.summary.passivity_band_hz[1]) for s in subjects]
    return min(tops) if tops else math.inf


def impedance_figure(data: ReportData) -> Any:
    """|Z| and its phase, the non-passive phases beyond +-90 degrees shaded and the certified band marked."""
    with style.house_style() as new_figure:
        fig, ax = _figure(new_figure, 2)
        mag, ph = ax[0, 0], ax[1, 0]
        # the phase wrapped to (-180, 180]: the passivity bound is on the phase itself, not on a multiple of 360
        _magnitude_and_phase(mag, ph, data, "Z", lambda v: np.degrees(np.angle(v)))
        ph.axhspan(90, 180, color=style.NONPASSIVE_SHADE, alpha=0.6, lw=0, label="non-passive: |phase| > 90 deg")
        ph.axhspan(-180, -90, color=style.NONPASSIVE_SHADE, alpha=0.6, lw=0)
        ph.set_ylim(-180, 180)
        ph.set_yticks([-180, -90, 0, 90, 180])
        top = _band_top(data.subjects)
        for a in (mag, ph):
            lo = data.subjects[0].frequency_hz[0] if data.subjects else 0.01
            a.axvspan(lo, top if math.isfinite(top) else a.get_xlim()[1], color=style.CERTIFIED_SHADE, alpha=0.35, lw=0)
        band = f"[0, {top:g}] Hz" if math.isfinite(top) else "all frequencies"
        ph.plot([], [], color=style.CERTIFIED_SHADE, lw=6, label=f"certified band {band}")
        if math.isfinite(top):
            for a in (mag, ph):
                a.axvline(top, color=style.MARK_COLOUR, lw=0.9, ls="--")
        _freq_axes(mag, "|Z| (N m s/rad)")
        _freq_axes(ph, style.PHASE, log_y=False)
        mag.set_title(f"Apparent impedance Z = -tau_k / theta_dot (certified passive on {band})")
        _legend(mag)
        _legend(ph)
        return fig


def re_z_figure(data: ReportData) -> Any:
    """Re Z on a linear frequency axis over the certified band, with each proved minimum and ``first_nonpassive_hz``."""
    with style.house_style() as new_figure:
        fig, ax = _figure(new_figure, 1, height=3.6)
        a = ax[0, 0]
        top = _band_top(data.subjects)
        grid_top = max((float(s.frequency_hz[-1]) for s in data.subjects), default=1.0)
        firsts = [float(s.summary.first_nonpassive_hz) for s in data.subjects if finite(s.summary.first_nonpassive_hz)]
        # the ideal model's band is every frequency: a linear axis to five times the target shows its features
        shown = top if math.isfinite(top) else min(grid_top, 5.0 * (data.target_bandwidth_hz or grid_top))
        right = min(grid_top, max([shown] + [1.1 * f for f in firsts]))
        for s in data.subjects:
            kw = style.line_style(s.controller, s.role)
            keep = s.frequency_hz <= right
            f1 = s.summary.first_nonpassive_hz
            label = s.label + (f"; Re Z < 0 from {f1:.4g} Hz" if finite(f1) else "")
            a.plot(s.frequency_hz[keep], s.response.Z.real[keep], label=label, gid=style.line_id("ReZ", s.label), **kw)
            m, at = s.summary.min_re_z, s.summary.min_re_z_hz
            if finite(m) and finite(at) and at <= right:
                a.plot([at], [m], "v", ms=7, color=kw["color"], mec="k", mew=0.5, gid=style.line_id("min-re-z-mark", s.label))
            if finite(f1):
                a.plot([f1], [0.0], "X", ms=7, color=kw["color"], mec="k", mew=0.5, gid=style.line_id("first-nonpassive-mark", s.label))
        a.axhline(0.0, color=style.MARK_COLOUR, lw=0.8)
        a.axhspan(a.get_ylim()[0], 0.0, color=style.NONPASSIVE_SHADE, alpha=0.5, lw=0, label="Re Z < 0: not passive")
        band = f"certified band [0, {top:g}] Hz" if math.isfinite(top) else "certified at every frequency"
        a.axvspan(0.0, min(top, right), color=style.CERTIFIED_SHADE, alpha=0.35, lw=0, label=band)
        if math.isfinite(top):
            a.axvline(top, color=style.MARK_COLOUR, lw=0.9, ls="--")
        a.set_xlim(0.0, right)
        a.set_xlabel(style.FREQUENCY + ", linear")
        a.set_ylabel("Re Z (N m s/rad)")
        a.set_title("Re Z over the certified band (triangles: proved minima; crosses: first Re Z < 0)")
        _legend(a)
        return fig


def _at_most_decades(ax: Any, decades: float) -> None:
    """Show at most ``decades`` below the panel's largest value (a sampled loop's zero near Nyquist dives to 1e-22)."""
    tops = [float(np.nanmax(ln.get_ydata())) for ln in ax.get_lines() if len(ln.get_ydata())]
    if tops and np.isfinite(max(tops)) and max(tops) > 0:
        low, high = ax.get_ylim()
        ax.set_ylim(max(low, max(tops) * 10.0 ** -decades), high)


def _sensors(subjects: list[Subject]) -> list[str]:
    used = {k for s in subjects for k in s.response.T}
    return [k for k in SENSORS if k in used]


def noise_figure(data: ReportData) -> Any:
    """Each sensor's noise torque spectrum ``|T_s| sigma_s``, one panel per sensor, with each summary's peak."""
    sensors = _sensors(data.subjects) or ["torque"]
    with style.house_style() as new_figure:
        fig, ax = _figure(new_figure, len(sensors), height=2.7)
        for a, sensor in zip(ax[:, 0], sensors):
            for s in data.subjects:
                if sensor not in s.response.T:
                    continue
                kw = style.line_style(s.controller, s.role)
                asd = np.abs(s.response.T[sensor]) * s.sigmas[sensor]
                pk = s.summary.noise_asd_peak.get(sensor, {})
                at_dc = pk.get("hz") == 0 and finite(pk.get("asd"))  # no place on a log axis: said in the legend
                label = s.label + (f" (peak {pk['asd']:.3g} N m at 0 Hz)" if at_dc else "")
                a.plot(s.frequency_hz, asd, label=label, gid=style.line_id(f"T_{sensor}", s.label), **kw)
                if finite(pk.get("asd")) and finite(pk.get("hz")) and pk["hz"] > 0:
                    a.plot([pk["hz"]], [pk["asd"]], "^", ms=5, color=kw["color"], mec="k", mew=0.4, gid=style.line_id(f"asd-peak-mark-{sensor}", s.label))
            _freq_axes(a, "|T| sigma (N m)")
            _at_most_decades(a, 6)
            a.set_title(f"Noise torque from the {sensor.replace('_', ' ')} sensor "
                        f"(sigma in {SENSORS[sensor]}; triangles: the summary's peak)")
            _legend(a)
        return fig


def nyquist_figure(data: ReportData) -> Any:
    """The loop gain broken at the motor torque, with the unit circle, -1, and each design's gain and delay margins."""
    with style.house_style() as new_figure:
        fig, ax = _figure(new_figure, 1, width=8.6, height=6.0)
        a = ax[0, 0]
        th = np.linspace(0.0, 2 * math.pi, 361)
        a.plot(np.cos(th), np.sin(th), color=style.MARK_COLOUR, lw=0.7, ls=":", label="|L| = 1")
        a.plot([-1.0], [0.0], "+", color="k", ms=12, mew=1.5)
        for s in data.subjects:
            kw = style.line_style(s.controller, s.role)
            a.plot(s.loop_gain.real, s.loop_gain.imag, label=_margin_label(s), gid=style.line_id("L", s.label), **kw)
            _margin_marks(a, s, kw["color"])
        a.set_xlim(-2.5, 1.5)
        a.set_ylim(-2.0, 2.0)
        a.set_aspect("equal", adjustable="box")
        a.set_xlabel("Re L (dimensionless)")
        a.set_ylabel("Im L (dimensionless)")
        a.set_title("Loop gain L at the motor torque (squares: -1/GM; arcs: phase margin)")
        _legend(a)
        return fig


def _margin_label(s: Subject) -> str:
    m = s.summary.margins
    parts = [f"{m['delay_ms']:.3g} ms" if finite(m.get("delay_ms")) else "", f"{m['gain_db']:.3g} dB" if finite(m.get("gain_db")) else ""]
    text = ", ".join(p for p in parts if p)
    return f"{s.label}: {text}" if text else s.label


def _margin_marks(a: Any, s: Subject, colour: str) -> None:
    """The summary's margins drawn: the point -1/GM, and the arc from the crossover to -1 (the phase margin)."""
    m = s.summary.margins
    gm = m.get("gain_db")
    if finite(gm):
        a.plot([-(10.0 ** (-gm / 20.0))], [0.0], "s", ms=5, color=colour, mec="k", mew=0.4, gid=style.line_id("gain-margin-mark", s.label))
    pm, fc = m.get("phase_deg"), m.get("crossover_hz")
    if finite(pm) and finite(fc):
        ang = np.radians(np.linspace(180.0 - pm, 180.0, 40))  # the crossover sits pm degrees from -1 on |L| = 1
        a.plot(np.cos(ang), np.sin(ang) * -1.0, color=colour, lw=2.6, alpha=0.6, solid_capstyle="butt", gid=style.line_id("delay-margin-arc", s.label))


def step_figure(data: ReportData) -> Any:
    """Torque's response to a unit step of tau_d, with each design's overshoot, rise (10-90 %) and settling marked."""
    with style.house_style() as new_figure:
        fig, ax = _figure(new_figure, 1, height=3.6)
        a = ax[0, 0]
        for s in data.subjects:
            if s.step is None:
                continue
            kw = style.line_style(s.controller, s.role)
            info = s.summary.step
            y_ss = info.get("steady_state_value", 1.0)
            label = (f"{s.label}: overshoot {info['overshoot_pct']:.3g} %, rise {info['rise_time_ms']:.3g} ms, "
                     f"settling {info['settling_time_ms']:.3g} ms")
            a.plot(1e3 * s.step.time_s, s.step.torque, label=label, gid=style.line_id("step", s.label), **kw)
            pk = info.get("peak_time_ms")
            if pk is not None and finite(pk):
                a.plot([pk], [info["peak"]], "^", ms=7, color=kw["color"], mec="k", mew=0.5, gid=style.line_id("peak-mark", s.label))
            st_ms = info.get("settling_time_ms")
            if st_ms is not None and finite(st_ms):
                a.axvline(st_ms, color=kw["color"], lw=0.8, ls=":", gid=style.line_id("settling-mark", s.label))
            band = info.get("settling_band", 0.02)
            a.axhspan(y_ss * (1 - band), y_ss * (1 + band), color=kw["color"], alpha=0.08, lw=0)
        a.axhline(1.0, color=style.MARK_COLOUR, lw=0.8, ls="--")
        a.set_xlabel("time (ms)")
        a.set_ylabel("spring torque per unit step (N m / N m)")
        a.set_title("Step response of tau_d (triangles: peaks; dotted: settling times; bands: the settling band)")
        _legend(a)
        return fig
