"""The house style of every figure: one colour per controller, one line style per role, labels with units.

The colour of a controller is the same in every figure and every report
(:func:`colour`): the paper's nine have fixed colours, and any other name
gets one from the same palette by a stable hash of the name, never by the
order in which a figure happens to draw it.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

#: the paper's controllers' colours (matplotlib's tab10 without its grey, which the plant's line uses)
COLOURS: dict[str, str] = {
    "fsft": "#1f77b4",
    "fsfm": "#ff7f0e",
    "cpid": "#2ca02c",
    "pd": "#d62728",
    "mrac": "#9467bd",
    "pd-dob": "#8c564b",
    "fsft-dob": "#e377c2",
    "pd-af": "#bcbd22",
    "fsft-af": "#17becf",
}
#: the uncontrolled plant's thin reference line, and the marks (targets, bounds) drawn on every figure
PLANT_COLOUR = "#555555"
MARK_COLOUR = "#333333"
#: the shade of a region the passivity bound excludes (phase beyond +-90 degrees, Re Z < 0)
NONPASSIVE_SHADE = "#f4c7c3"
#: the shade of the certified band [0, f_p]
CERTIFIED_SHADE = "#d9ead3"

#: line style by role: what a line is, apart from whose it is
ROLES: dict[str, dict[str, Any]] = {
    "analytic": {"linestyle": "-", "linewidth": 1.6},
    "tuned": {"linestyle": "-", "linewidth": 2.0},
    "reference": {"linestyle": "--", "linewidth": 1.4},
    "plant": {"linestyle": ":", "linewidth": 0.9, "color": PLANT_COLOUR},
}

#: axis labels, each with its unit
FREQUENCY = "frequency (Hz)"
PHASE = "phase (deg)"
TIME = "time (s)"


def colour(controller: str) -> str:
    """The one colour of ``controller`` (a hex string), in every figure."""
    if controller in COLOURS:
        return COLOURS[controller]
    palette = list(COLOURS.values())
    return palette[zlib.crc32(controller.encode("utf-8")) % len(palette)]


def line_style(controller: str, role: str) -> dict[str, Any]:
    """Keyword arguments of ``Axes.plot`` for ``controller``'s line in ``role`` (see :data:`ROLES`)."""
    kw = {"color": colour(controller), **ROLES.get(role, ROLES["analytic"])}
    return kw


#: matplotlib settings of every report figure: readable at 100 % in a browser and in print
RC: dict[str, Any] = {
    "svg.fonttype": "none",  # SVG text stays text: smaller, searchable, and sharp at any zoom
    "svg.hashsalt": "sea_tune",  # element ids that do not change between two runs of the same report
    "font.size": 9.5,
    "axes.titlesize": 10.5,
    "axes.titley": 1.0,  # the title's place, fixed: no tick labels on top to avoid, and auto-placing cost 15 % of a draw
    "axes.labelsize": 9.5,
    "legend.fontsize": 8,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "figure.dpi": 100,
    "savefig.dpi": 100,
    "path.simplify": False,  # draw every computed point: the figures are read back against the data
}


def _matplotlib() -> Any:
    """matplotlib, or a user error saying what to install."""
    from ..errors import ParameterError

    try:
        import matplotlib
    except ImportError:
        raise ParameterError("reports and figures need matplotlib: pip install 'sea_tune[plot]'") from None
    return matplotlib


@contextmanager
def house_style() -> Iterator[Any]:
    """Within the block, matplotlib draws and saves in the house style (:data:`RC`); yields :func:`new_figure`."""
    with _matplotlib().rc_context(RC):
        yield new_figure


def new_figure(rows: int, cols: int = 1, width: float = 9.6, height: float = 2.9) -> tuple[Any, Any]:
    """A Figure of ``rows`` x ``cols`` panels, ``height`` inches each, and its axes (a 2-D array).

    Made with :class:`matplotlib.figure.Figure` itself, not pyplot: nothing
    keeps it alive once the report is done with it (a service draws many), and a
    notebook still shows it inline.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height * rows))
    return fig, fig.subplots(rows, cols, squeeze=False)


def plain_log_ticks(axis: Any, minor: bool = True) -> None:
    """Plain-number labels (``0.1``, ``10``) on a log axis; minor ticks (unlabelled) at 2 and 5 only, or none.

    Readable, and about three times faster to draw than the default
    ``10^k`` labels (typeset as mathtext) and eight minor ticks a decade.
    """
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter, NullLocator

    axis.set_major_locator(LogLocator(base=10.0, numticks=12))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0), numticks=12) if minor else NullLocator())
    axis.set_minor_formatter(NullFormatter())


def line_id(quantity: str, label: str) -> str:
    """The id of a data line (``"Z:cpid_tuned_optimal"``): an SVG element id, so no spaces, for tests and styling."""
    import re

    return f"{quantity}:{re.sub(r'[^A-Za-z0-9_.-]+', '_', label).strip('_')}"
