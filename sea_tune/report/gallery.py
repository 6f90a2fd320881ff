"""The README's gallery: the main figures of the default problem, drawn by the report's own builders.

Regenerate with ``python -m sea_tune.report.gallery docs/gallery`` (about
15 s: it tunes the cascaded PID once). It writes, as SVG:

* ``analysis_*.svg``: the paper's nine controllers on the ideal model of its
  Section 3, with their analytic gains (``sea-tune analyze --ideal``);
* ``solve_*.svg``: the tuned cascaded PID against its reference on the
  implementation model (``sea-tune solve --controller cpid``).

The figures use 200 points per curve (a report uses 400), which keeps each
file near 100 kB.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: which figures of which report the gallery shows
ANALYSIS = ("bode", "impedance", "re_z", "noise", "nyquist", "step")
SOLVE = ("impedance", "re_z")
POINTS = 200


def build(folder: str | Path) -> list[Path]:
    """Draw the gallery into ``folder`` (made if missing); returns the files written."""
    from .._io import write_atomic
    from ..design.analyze import analyze
    from ..model.problem import default_problem
    from ..tuning.solve import solve
    from .assemble import build_report

    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    prob = default_problem()
    written = []
    for prefix, result, names in (("analysis", analyze(prob, ideal=True), ANALYSIS), ("solve", solve(prob, "cpid"), SOLVE)):
        rep = build_report(result, prob, points=POINTS)
        for name in names:
            written.append(write_atomic(out / f"{prefix}_{name}.svg", rep.svg(name), "gallery"))
    return written


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m sea_tune.report.gallery FOLDER", file=sys.stderr)
        return 2
    for p in build(args[0]):
        print(f"{p} ({p.stat().st_size / 1000:.0f} kB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
