"""Command-line interface: ``sea-tune analyze`` and ``sea-tune solve``.

Each subcommand parses its arguments, calls one API function and formats the
result. User errors (:class:`~sea_tune.errors.SeaTuneError`) print one line to
stderr and exit with code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from typing import Any

from .errors import SeaTuneError

EXIT_USER_ERROR = 2


def _fmt(x: Any, spec: str = ".4g") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "inf" if isinstance(x, float) and x > 0 else "-"
    return format(x, spec)


def _gains_text(g: dict[str, float]) -> str:
    from .controllers import NON_TUNABLE

    return " ".join(f"{k}={_fmt(v, '.5g')}" for k, v in g.items() if k not in NON_TUNABLE)


def format_reports(reports: Sequence[Any]) -> str:
    """A readable table of :class:`~sea_tune.analysis.ControllerReport` objects."""
    head = ["controller", "BW Hz", "peak dB", "passive", "min ReZ", "at Hz", "|Z| dB", "noise rms N m (tau / qdot / thetaddot)"]
    rows = []
    for r in reports:
        noise = " / ".join(_fmt(r.noise_rms.get(s), ".3g") for s in ("torque", "motor_velocity", "output_acceleration"))
        rows.append([
            r.name,
            _fmt(r.bandwidth_hz, ".4f"),
            _fmt(r.resonance_peak_db, ".3f"),
            "yes" if r.passive else "NO",
            _fmt(r.min_re_z, ".3g"),
            _fmt(r.min_re_z_hz, ".3g"),
            _fmt(r.impedance_db_mean, ".2f"),
            noise,
        ])
    widths = [max(len(str(x)) for x in col) for col in zip(head, *rows)]
    line = lambda cells: "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    out = [line(head), line(["-" * w for w in widths])] + [line(r) for r in rows]
    out.append("")
    out += [f"{r.name:<10} {_gains_text(r.gains)}" for r in reports]
    return "\n".join(out)


def _cmd_analyze(args: argparse.Namespace) -> int:
    from .analysis import analyze

    res = analyze(args.problem, args.controller)
    if args.json:
        print(json.dumps(res.to_dict(), indent=2))
        return 0
    print(f"problem: {res.problem}")
    print(format_reports(res.controllers))
    for name, why in res.skipped.items():
        print(f"skipped {name}: {why}")
    print("|Z| dB: mean of 20 log10|Z| over the impedance band; min ReZ in N m s/rad")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The ``sea-tune`` argument parser."""
    p = argparse.ArgumentParser(
        prog="sea-tune",
        description="Design, tune and compare certified-passive SEA torque controllers.",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    a = sub.add_parser("analyze", help="analyse controllers with their analytic or reference gains")
    a.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA)")
    a.add_argument(
        "--controller", metavar="NAME", nargs="+", action="extend",
        help="controllers to analyse (default: the paper's nine); e.g. pd-dob fsft-af cpid",
    )
    a.add_argument("--json", action="store_true", help="print a JSON document instead of a table")
    a.set_defaults(func=_cmd_analyze)

    so = sub.add_parser("solve", help="tune a controller by optimisation, with an exact passivity certificate")
    so.add_argument("--controller", metavar="NAME", default="cpid", help="controller to tune (default: cpid)")
    so.add_argument("--problem", metavar="FILE", help="TOML problem file (default: built-in Symbitron SEA); its [tune] table is the spec")
    so.add_argument("--bandwidth-hz", metavar="F", type=float, help="target bandwidth in Hz (overrides the spec)")
    so.add_argument("--method", choices=("auto", "nlp", "convex"), help="solver path (overrides tune.method)")
    so.add_argument("--seed", type=int, help="seed of the multi-start points (overrides tune.seed)")
    so.add_argument("--json", action="store_true", help="print the result as JSON")
    so.add_argument("--out", metavar="FILE", help="also write the JSON result to FILE (atomically)")
    so.set_defaults(func=_cmd_solve)
    return p


def _cmd_solve(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .problem import load_problem
    from .spec import spec_from_problem
    from .tuner import check_writable, solve

    if args.out:  # fail before the solve, not after it
        check_writable(args.out, "--out")
    prob = load_problem(args.problem)
    spec = spec_from_problem(prob)
    if args.method is not None:
        spec = replace(spec, method=args.method)
    if args.seed is not None:
        spec = replace(spec, seed=args.seed)
    if args.bandwidth_hz is not None and not (math.isfinite(args.bandwidth_hz) and args.bandwidth_hz > 0):
        raise SeaTuneError(f"--bandwidth-hz must be a positive number of Hz, got {args.bandwidth_hz!r}")
    res = solve(prob, args.controller, spec, bandwidth_hz=args.bandwidth_hz)
    if args.json:
        print(res.to_json())
    else:
        print(format_solve(res))
    if args.out:
        res.write(args.out)
    return 0 if res.success else 1


def format_solve(res: Any) -> str:
    """Readable summary of a :class:`~sea_tune.tuner.TuneResult`, next to its reference."""
    out = [f"sea-tune solve {res.controller}: status {res.status}"]
    rows = [("", "tuned", "reference")]
    t, r = res.report, res.reference

    def val(rep: Any, key: str, spec: str = ".4g") -> str:
        return "-" if rep is None else _fmt(getattr(rep, key), spec)

    rows.append(("bandwidth Hz", val(t, "bandwidth_hz", ".4f"), val(r, "bandwidth_hz", ".4f")))
    rows.append(("resonance peak dB", val(t, "resonance_peak_db", ".4f"), val(r, "resonance_peak_db", ".4f")))
    for s in (r.noise_asd_peak if r is not None else {}):
        rows.append((
            f"{s} noise ASD peak N m",
            "-" if t is None else _fmt(t.noise_asd_peak[s]["asd"], ".4g"),
            _fmt(r.noise_asd_peak[s]["asd"], ".4g"),
        ))
    rows.append(("mean |Z| dB (impedance band)", val(t, "impedance_db_mean", ".3f"), val(r, "impedance_db_mean", ".3f")))
    rows.append(("passive (exact)", "-" if t is None else ("yes" if t.passive else "NO"), "-" if r is None else ("yes" if r.passive else "NO")))
    rows.append(("min Re Z N m s/rad", val(t, "min_re_z", ".3g"), val(r, "min_re_z", ".3g")))
    w = [max(len(row[i]) for row in rows) for i in range(3)]
    out += ["  " + "  ".join(c.ljust(w[i]) for i, c in enumerate(row)).rstrip() for row in rows]
    if t is not None and r is not None:
        out.append(f"  mean |Z| is {r.impedance_db_mean - t.impedance_db_mean:.2f} dB lower than the reference")
    if res.gains is not None:
        out.append("gains: " + _gains_text(res.gains.as_dict()))
    if res.reference is not None:
        out.append(f"reference: {res.reference_source}: " + _gains_text(res.reference.gains))
        if not res.reference.passive:
            out.append(f"  the reference is NOT passive ({res.reference.passivity})")
    out.append("binding: " + (", ".join(res.binding) or "none"))
    for c in res.checks:
        out.append(f"  [{'ok' if c['ok'] else 'VIOLATED'}] {c['requirement']}")
    out.append(f"solve time {res.solve_time_s:.3f} s; {res.message}")
    return "\n".join(out)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``sea-tune`` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except SeaTuneError as exc:
        print(f"sea-tune {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:  # e.g. piped into `head`
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
