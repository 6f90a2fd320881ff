"""``sea-tune pareto``: trade-off fronts of one or more controllers, every point a certified tuning."""

from __future__ import annotations

import argparse
import sys

NAME = "pareto"
HELP = "trade-off fronts (e.g. noise vs impedance) of one or more controllers, every point tuned and certified"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--controller", metavar="NAME", action="append", required=True,
                   help="controller to draw (repeat for several: --controller cpid --controller pd-dob)")
    a.add_argument("--x", metavar="METRIC", default="noise_rms",
                   help="x metric (default noise_rms): impedance_db, noise_rms, noise_asd_peak:SENSOR, bandwidth_hz, "
                        "peak_db, tracking_error, delay_margin_ms, overshoot_pct, settling_time_ms")
    a.add_argument("--y", metavar="METRIC", default="impedance_db", help="y metric (default impedance_db, the tuner's objective)")
    a.add_argument("--points", metavar="N", type=int, default=20, help="points per controller (default 20, at least 2)")
    a.add_argument("--method", choices=("epsilon", "weighted"), default="epsilon",
                   help="epsilon-constraint over the tuner's bounds (default), or weighted sums of the noise penalty")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); its [tune] table is the spec")
    a.add_argument("--ideal", action="store_true", help="the ideal continuous model (ignore the problem's [implementation] table)")
    a.add_argument("--workers", metavar="N", type=int, help="run the points on a pool of N processes")
    a.add_argument("--scheduler", metavar="ADDRESS", help="run the points on the Dask cluster at ADDRESS (needs sea_tune[cluster])")
    a.add_argument("--json", action="store_true", help="print the fronts as JSON (no progress bar)")
    a.add_argument("--out", metavar="FILE", help="also write the JSON to FILE, atomically")
    a.add_argument("--plot", metavar="FILE", help="draw the fronts (PNG or SVG by extension; needs matplotlib)")
    from . import _report

    _report.add_arguments(a)


def run(args: argparse.Namespace) -> int:
    """Sweep, print and write; exit code 0 when every point is certified, 1 otherwise (an empty front too, with its reason)."""
    from .._io import write_atomic
    from ..errors import OutputError, SeaTuneError
    from ..fronts.executors import make_executor
    from ..fronts.plan import preflight
    from ..fronts.run import run_plan
    from ..fronts.spec import FrontSpec
    from . import _report
    from ._format import format_front
    from ._problem import check_sizes, load
    from ._progress import progress_bar
    from ._signals import run_interruptibly

    # the paths themselves were checked by main before any work (cli.main.PATHS)
    check_sizes(args)
    _report.preflight(args)
    if args.plot and not args.plot.lower().endswith((".png", ".svg")):
        raise SeaTuneError(f"--plot: {args.plot} must end in .png or .svg")
    prob, spec = load(args.problem, ideal=args.ideal)
    plan = preflight(prob, args.controller, args.x, args.y, args.points, spec, FrontSpec(method=args.method))
    progress = None if args.json else progress_bar(f"sea-tune pareto {' '.join(args.controller)}", unit="points", delay_s=1.0)
    with make_executor(args.workers, args.scheduler) as ex:  # an unreachable scheduler: before any work
        fr = run_interruptibly(run_plan, plan, ex, progress)
    figure = None
    if args.plot:  # drawn in memory first: a failure leaves no file of either kind
        from ..report.figures import plot_fronts

        figure = plot_fronts(fr, fmt=args.plot.rsplit(".", 1)[-1].lower())
    _report.write(args, fr, prob)  # before the other files: an interrupt while it is drawn leaves none
    text = fr.to_json()
    if args.out:
        write_atomic(args.out, text + "\n", "--out")
    if figure is not None:
        try:
            write_atomic(args.plot, figure, "--plot")
        except OutputError as exc:
            raise OutputError(f"{exc} (--out {args.out} was written)" if args.out else str(exc)) from None
    print(text if args.json else format_front(fr))
    empty = [f"{c.controller}: {c.why_empty}" for c in fr.curves if c.why_empty]
    if empty:  # "0/0 certified" is no success: say why on stderr too
        print(f"sea-tune pareto: empty front: {' '.join(' '.join(empty).splitlines())}", file=sys.stderr)
    return 0 if fr.points and not empty and all(p.certified for p in fr.points) else 1
