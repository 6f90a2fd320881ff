"""``sea-tune simulate``: the paper's experiments on the virtual test bench."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

NAME = "simulate"
HELP = "run the paper's torque-id, impedance-id or impact experiment, or a torque step, on the nonlinear bench"
#: the figure formats ``--plot`` writes, by the file's extension
PLOT_FORMATS = ("png", "svg", "pdf")


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("experiment", choices=("torque-id", "impedance-id", "impact", "step"),
                   help="the protocol (paper Section 4), or step: a 10 N m step of tau_d, output locked, and its step figures")
    a.add_argument("--controller", metavar="NAME", required=True, help="controller, e.g. pd-dob, cpid, mrac")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); [bench] sets the rig")
    a.add_argument("--gains", metavar="FILE.json",
                   help="gains as a JSON object {name: value} or a sea-tune solve --out result (default: analytic "
                        "tuning); MRAC's adaptation rate is its rho")
    a.add_argument("--linear", action="store_true",
                   help="no friction, saturation, quantisation, noise or adaptation (sampling, delay and filters stay)")
    a.add_argument("--seed", type=int, help="seed of the sensor noise (overrides bench.seed)")
    a.add_argument("--json", action="store_true", help="print the result as JSON (no progress bar)")
    a.add_argument("--log", metavar="FILE",
                   help="write the simulated signals: NumPy .npz by that extension (compact, exact, fast), else CSV "
                        "(read back by sea-tune identify)")
    a.add_argument("--log-every", metavar="N", type=int, default=1,
                   help="write every N-th sample only (default 1: all); the identification still uses all")
    a.add_argument("--settling-band", metavar="FRACTION", default=None,
                   help="step: the settling band, a fraction of the final value in (0, 1) (default 0.02: 2 %%)")
    a.add_argument("--plot", metavar="FILE", help="draw the result: FILE.png, .svg or .pdf (needs matplotlib)")
    from . import _report

    _report.add_arguments(a)


def plot_format(path: str) -> str:
    """The figure format of ``--plot path`` (its extension), or a user error naming the supported ones."""
    from ..errors import SeaTuneError

    ext = path.rsplit(".", 1)[-1].lower() if "." in path.rsplit("/", 1)[-1] else ""
    if ext not in PLOT_FORMATS:
        raise SeaTuneError(f"--plot: {path} must end in .png, .svg or .pdf (the extension chooses the format)")
    return ext


def report_saturation(prog: str, result: Any, limit: str) -> int:
    """1 with one line on stderr if most identified points are saturated, else 0."""
    if not getattr(result, "mostly_saturated", False):
        return 0
    print(f"{prog}: {result.saturated_points} of {len(result.points)} identified points are saturated (more than 1 % "
          f"of their window above the {result.torque_limit:g} N m torque limit): the response is the saturated "
          f"loop's; lower the excitation amplitude or raise {limit}", file=sys.stderr)
    return 1


def run(args: argparse.Namespace) -> int:
    """Simulate and print; exit code 0, or 1 for a run that diverged or is mostly saturated."""
    from .._io import write_atomic
    from ..bench.experiments import BenchDiverged, simulate
    from ..errors import SeaTuneError
    from ..model.controllers import get_controller
    from . import _report
    from ._format import parse_fraction
    from ._problem import load, load_gains_file
    from ._progress import progress_bar

    # the paths themselves were checked by main before any work (cli.main.PATHS)
    if args.settling_band is not None and args.experiment != "step":
        raise SeaTuneError("--settling-band sets the step experiment's settling band: use it with simulate step")
    band = parse_fraction("--settling-band", args.settling_band) if args.settling_band is not None else 0.02
    if args.plot is not None and args.experiment == "step":
        raise SeaTuneError("--plot draws identification and impact runs; for a step write the signals with --log")
    fmt = plot_format(args.plot) if args.plot is not None else None
    _report.preflight(args)
    if args.log_every < 1:
        raise SeaTuneError(f"--log-every must be a whole number >= 1, got {args.log_every}")
    prob, _ = load(args.problem)
    ctrl = get_controller(args.controller)
    gains = load_gains_file(args.gains, ctrl, prob) if args.gains else None
    progress = None if args.json else progress_bar(f"{args.experiment} {args.controller}")
    try:
        sim = simulate(args.experiment, ctrl, prob, gains=gains, linear=args.linear, seed=args.seed, progress=progress,
                       settling_band=band)
    except BenchDiverged as exc:
        if args.json:
            print(json.dumps({"status": "diverged", "message": str(exc)}))
        print(f"sea-tune simulate: {exc}", file=sys.stderr)
        return 1
    figure = _figure(sim, fmt, args.linear) if fmt is not None else None  # drawn first: a failure writes nothing
    _report.write(args, sim, prob, gains)  # before the other files: an interrupt while it is drawn leaves none
    if args.log:
        sim.log.decimated(args.log_every).write(args.log)
    if figure is not None:
        write_atomic(args.plot, figure, "--plot")
    code = report_saturation("sea-tune simulate", sim.result, "bench.torque_limit")
    if args.json:
        from .._io import json_safe

        print(json.dumps(json_safe(sim.to_dict()), indent=2))
        return code
    print(f"{sim.controller} {sim.experiment}: {sim.simulated_s:.1f} s simulated in {sim.wall_s:.2f} s "
          f"({sim.simulated_s / max(sim.wall_s, 1e-9):.0f}x real time)")
    from ._format import format_adaptation, format_bench, format_step

    print(format_step(sim.result) if sim.experiment == "step" else format_bench(sim.result))
    if sim.adaptation is not None:
        print(format_adaptation(sim.adaptation))
    return code


def _figure(sim: Any, fmt: str, linear: bool) -> bytes:
    from ..report import figures

    title = f"{sim.controller}: {sim.experiment}" + (" (linear)" if linear else "")
    if sim.experiment == "impact":
        return figures.plot_impact(sim.log, fmt=fmt, title=title)
    return figures.plot_identification(sim.result, fmt=fmt, title=title)
