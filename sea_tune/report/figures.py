"""Figures of bench results (matplotlib, imported only here and only when a figure is drawn)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError

__all__ = ["plot_identification", "plot_impact"]


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise ParameterError("--plot needs matplotlib: pip install 'sea_tune[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_identification(result: Any, path: str | Path | None = None, *, fmt: str = "png", title: str = "",
                        reference: tuple[np.ndarray, np.ndarray] | None = None) -> bytes:
    """Bode plot of identified points (an :class:`~sea_tune.bench.identify.IdentificationResult`); returns its bytes.

    Saturated points are drawn as red crosses. ``reference`` is ``(frequency_hz,
    complex response)`` drawn as a line (for example the analysis). ``fmt``:
    png, svg or pdf; ``path``, if given, is written too (plainly: the CLI
    writes the returned bytes atomically itself).
    """
    plt = _pyplot()
    f = result.frequencies_hz()
    v = result.values()
    sat = np.array([p.saturated for p in result.points], bool)
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    label = "|H|" if result.kind == "torque" else "|Z| (N m s/rad)"
    ax1.loglog(f[~sat], np.abs(v[~sat]), "o", label="identified")
    ax2.semilogx(f[~sat], np.degrees(np.angle(v[~sat])), "o")
    if sat.any():
        ax1.loglog(f[sat], np.abs(v[sat]), "x", color="red", ms=8, label="saturated (> 1 % of the window)")
        ax2.semilogx(f[sat], np.degrees(np.angle(v[sat])), "x", color="red", ms=8)
    if reference is not None:
        fr, r = reference
        ax1.loglog(fr, np.abs(r), "-", label="analysis")
        ax2.semilogx(fr, np.degrees(np.angle(r)), "-")
    if reference is not None or sat.any():
        ax1.legend()
    ax1.set_ylabel(label)
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz)")
    ax1.set_title(title)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
    return _render(plt, fig, path, fmt)


def plot_impact(log: Any, path: str | Path | None = None, *, fmt: str = "png", title: str = "") -> bytes:
    """Output velocity and torques of an impact run (a :class:`~sea_tune.bench.logs.BenchLog`); returns its bytes."""
    plt = _pyplot()
    t = log["time_s"]
    fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 6))
    ax1.plot(t, log["theta_dot"])
    ax1.set_ylabel("output velocity (rad/s)")
    ax2.plot(t, log["tau_k"], label="measured torque")
    ax2.plot(t, log["contact_torque"], label="contact torque")
    ax2.set_ylabel("N m")
    ax2.set_xlabel("time (s)")
    ax2.legend()
    ax1.set_title(title)
    return _render(plt, fig, path, fmt)


def _render(plt: Any, fig: Any, path: str | Path | None, fmt: str) -> bytes:
    """The figure's bytes in ``fmt`` (written to ``path`` too, if given); the figure is closed."""
    import io

    fig.tight_layout()
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format=fmt)
    finally:
        plt.close(fig)
    data = buf.getvalue()
    if path is not None:
        Path(path).write_bytes(data)
    return data


def plot_fronts(front: Any, path: str | Path | None = None, *, fmt: str = "png", title: str = "") -> bytes:
    """Overlay the trade-off fronts of a :class:`~sea_tune.fronts.result.Front`; returns the figure's bytes.

    Each controller's certified non-dominated points are joined by a line;
    its dominated points are hollow, and failed points are left out (the
    JSON keeps them). The paper's analytic tuning (star) and the tuner's
    reference design (diamond) of each controller are marked beside its
    front. ``path``, if given, is written too (plainly: the CLI writes the
    returned bytes atomically itself).
    """

    from ..fronts.metrics import get_metric

    plt = _pyplot()
    plt.rcParams["svg.fonttype"] = "none"  # SVG text stays text: smaller, and searchable
    fig, ax = plt.subplots(figsize=(7, 5))
    for i, curve in enumerate(front.curves):
        color = f"C{i}"
        best = curve.nondominated()
        ax.plot([p.x for p in best], [p.y for p in best], "o-", color=color, ms=4, label=f"{curve.controller} ({len(best)} points)")
        dom = [p for p in curve.points if p.certified and p.dominated]
        if dom:
            ax.plot([p.x for p in dom], [p.y for p in dom], "o", mfc="none", color=color, ms=4)
        for ref in curve.references:
            xv, yv = ref.metrics.get(front.x), ref.metrics.get(front.y)
            if xv is None or yv is None or not (np.isfinite(xv) and np.isfinite(yv)):
                continue
            marker = "*" if "analytic" in ref.label else "D"
            ax.plot([xv], [yv], marker, color=color, ms=11 if marker == "*" else 7, mec="k",
                    label=f"{curve.controller}: {ref.label}" + ("" if ref.passive else " (not passive)"))
    ax.set_xlabel(get_metric(front.x).label)
    ax.set_ylabel(get_metric(front.y).label)
    model = f"{front.model} model"  # "ideal" or "implementation"
    ax.set_title(title or f"{front.problem}: certified trade-off fronts ({model}, {front.method})")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return _render(plt, fig, path, fmt)
