"""``sea-tune simulate``: the paper's experiments on the virtual test bench."""

from __future__ import annotations

import argparse
import json

NAME = "simulate"
HELP = "run the paper's torque-id, impedance-id or impact experiment on the nonlinear bench"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("experiment", choices=("torque-id", "impedance-id", "impact"), help="the protocol (paper Section 4)")
    a.add_argument("--controller", metavar="NAME", required=True, help="controller, e.g. pd-dob, cpid, mrac")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); [bench] sets the rig")
    a.add_argument("--gains", metavar="FILE.json",
                   help="gains as a JSON object {name: value} or a sea-tune solve --out result (default: analytic "
                        "tuning); MRAC's adaptation rate is its rho")
    a.add_argument("--linear", action="store_true",
                   help="no friction, saturation, quantisation, noise or adaptation (sampling, delay and filters stay)")
    a.add_argument("--seed", type=int, help="seed of the sensor noise (overrides bench.seed)")
    a.add_argument("--json", action="store_true", help="print the result as JSON (no progress bar)")
    a.add_argument("--log", metavar="FILE.csv", help="write the simulated signals as CSV (read back by sea-tune identify)")
    a.add_argument("--plot", metavar="FILE", help="draw the result (PNG, PDF, SVG by extension; needs matplotlib)")


def run(args: argparse.Namespace) -> int:
    """Simulate and print; exit code 0."""
    from .._io import check_writable
    from ..bench.experiments import simulate
    from ..model.controllers import get_controller
    from ._problem import load, load_gains_file
    from ._progress import progress_bar

    for path, field in ((args.log, "--log"), (args.plot, "--plot")):
        if path:  # fail before the run, not after it
            check_writable(path, field)
    prob, _ = load(args.problem)
    ctrl = get_controller(args.controller)
    gains = load_gains_file(args.gains, ctrl, prob) if args.gains else None
    progress = None if args.json else progress_bar(f"{args.experiment} {args.controller}")
    sim = simulate(args.experiment, ctrl, prob, gains=gains, linear=args.linear, seed=args.seed, progress=progress)
    if args.log:
        sim.log.to_csv(args.log)
    if args.plot:
        from ..report import figures

        title = f"{sim.controller}: {sim.experiment}" + (" (linear)" if args.linear else "")
        if sim.experiment == "impact":
            figures.plot_impact(sim.log, args.plot, title=title)
        else:
            figures.plot_identification(sim.result, args.plot, title=title)
    if args.json:
        from .._io import json_safe

        print(json.dumps(json_safe(sim.to_dict()), indent=2))
        return 0
    print(f"{sim.controller} {sim.experiment}: {sim.simulated_s:.1f} s simulated in {sim.wall_s:.2f} s "
          f"({sim.simulated_s / max(sim.wall_s, 1e-9):.0f}x real time)")
    from ._format import format_adaptation, format_bench

    print(format_bench(sim.result))
    if sim.adaptation is not None:
        print(format_adaptation(sim.adaptation))
    return 0
