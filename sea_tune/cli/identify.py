"""``sea-tune identify``: H or Z from a bench log (simulated or from a rig), by the FFT ratio."""

from __future__ import annotations

import argparse
import json
import math

NAME = "identify"
HELP = "identify H or Z from a CSV or .npz log of stepped sines, at the excitation frequencies"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--log", metavar="FILE", required=True,
                   help="the log: CSV, or NumPy .npz by extension (format: sea_tune.bench.logs); stepped sines only")
    a.add_argument("--kind", choices=("torque", "impedance"), required=True, help="torque: H = tau_k/tau_d; impedance: Z = -tau_k/theta_dot")
    a.add_argument("--problem", metavar="FILE", help="problem whose torque-sensor sigma sets the pause-oscillation threshold")
    a.add_argument("--torque-limit", metavar="NM", type=float,
                   help="motor torque limit, N m, for the saturation of each point from the log's tau_m column "
                        "(default: the log's '# torque_limit:' comment, which simulate writes)")
    a.add_argument("--json", action="store_true", help="print the result as JSON")
    a.add_argument("--plot", metavar="FILE", help="Bode plot of the points: FILE.png, .svg or .pdf (needs matplotlib)")


def run(args: argparse.Namespace) -> int:
    """Identify and print; exit code 0, or 1 when most points are saturated."""
    from .._io import json_safe, write_atomic
    from ..bench.identify import identify_file
    from ..errors import SeaTuneError
    from ._problem import load
    from .simulate import plot_format, report_saturation

    # the paths themselves were checked by main before any work (cli.main.PATHS)
    fmt = plot_format(args.plot) if args.plot is not None else None
    lim = args.torque_limit
    if lim is not None and not (lim > 0 and not math.isnan(lim)):
        raise SeaTuneError(f"--torque-limit must be a positive number of N m (inf for none), got {lim!r}")
    if lim is not None and math.isfinite(lim):
        from .._validate import within

        within("--torque-limit", lim, "bench_torque")
    sigma = load(args.problem)[0].sensors.torque
    res = identify_file(args.log, args.kind, torque_sigma=sigma, torque_limit=lim)
    if fmt is not None:
        from ..report.figures import plot_identification

        write_atomic(args.plot, plot_identification(res, fmt=fmt, title=f"{args.log}: {args.kind}"), "--plot")
    code = report_saturation("sea-tune identify", res, "the rig's torque limit")
    if args.json:
        print(json.dumps(json_safe(res.to_dict()), indent=2))
        return code
    from ._format import format_bench

    print(format_bench(res))
    return code
