"""``sea-tune export``: the discrete-time controller for firmware, as JSON or a C header."""

from __future__ import annotations

import argparse
import json
import sys

NAME = "export"
HELP = "export the discrete-time controller as JSON or a C header with a step function"


def add_arguments(a: argparse.ArgumentParser) -> None:
    """The subcommand's options."""
    a.add_argument("--controller", metavar="NAME", required=True, help="controller, e.g. pd-dob")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); needs [implementation]")
    a.add_argument("--gains", metavar="FILE.json",
                   help="gains as a JSON object {name: value} or a sea-tune solve --out result (default: analytic tuning)")
    a.add_argument("--format", choices=("json", "c"), required=True, help="json document or C header")
    a.add_argument("--cmsis", action="store_true", help="CMSIS-DSP DF1 biquads (a1, a2 negated), single precision")
    a.add_argument("--out", metavar="FILE", help="write to FILE (atomically) instead of printing")


def run(args: argparse.Namespace) -> int:
    """Export; exit code 0."""
    from .._io import check_writable, write_atomic
    from ..bench.plant import BenchSettings
    from ..bench.program import build_program
    from ..design.rules import analytic_gains
    from ..errors import ParameterError
    from ..export.firmware import to_c, to_json
    from ..model.controllers import get_controller
    from ._problem import load, load_gains_file

    if args.out:
        check_writable(args.out, "--out")
    prob, _ = load(args.problem)
    if prob.implementation is None:
        raise ParameterError("export needs the problem's [implementation] table (sample_hz, delay, filters, leak)")
    ctrl = get_controller(args.controller)
    gains = load_gains_file(args.gains, ctrl, prob) if args.gains else analytic_gains(ctrl, prob)
    s = BenchSettings.from_problem(prob)
    prog = build_program(ctrl, prob.plant, gains, prob.implementation, adapt=s.adapt, adapt_b=s.adapt_b)
    meta = {"problem": prob.name, "gains": gains.as_dict()}
    text = to_json(prog, cmsis=args.cmsis, meta=meta) if args.format == "json" else to_c(
        prog, cmsis=args.cmsis, meta={"problem": prob.name, "gains": json.dumps(gains.as_dict())})
    if args.out:
        write_atomic(args.out, text)
    else:
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    return 0
