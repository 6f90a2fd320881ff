#!/usr/bin/env python
"""Exact passivity certificate vs python-control's ``ispassive``.

For each apparent impedance Z of the default problem (the paper's Symbitron
SEA) this compares

* ``sea_tune.certify_controller(controller, plant, gains)``: exact closed loop
  in rational arithmetic, Routh test and Sturm sequences, timed end to end;
* ``control.ispassive(Z)``: python-control's KYP-LMI feasibility problem
  solved with cvxopt.

Cases: the nine paper controllers with their analytic gains (cpid with the
problem's reference gains) and the four add-ons at ``alpha_max -/+ 1e-3``,
17 in all. Both verdicts are recorded and compared; the script exits with
status 1 if any of them disagree. An "exactness" section then probes the
add-ons at ``alpha_max -/+ 1e-6``, ``-/+ 1e-9`` (and ``-/+ 1e-12``) and only
reports what each method says.

Timing is timeit-style and measured in the same run for both methods: a
warm-up, then ``number`` calls per repeat (chosen so a repeat lasts at least
``--min-time`` seconds) and the best of ``--repeat`` repeats, divided by
``number``. The headline baseline is ``ispassive(Z_ss)`` with the
transfer-function to state-space conversion done *outside* the timed region
(generous to ispassive: it is the conversion ``ispassive`` would do itself);
``ispassive(Z_tf)`` including the conversion is timed as well and shown in
its own column. Neither baseline timing includes building Z, while the
certificate timing does include building its exact closed loop.

Run as::

    python benchmarks/bench_certificate.py [--json FILE] [--repeat R] [--min-time S] [--profile]
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import hashlib
import importlib.metadata
import json
import math
import os
import platform
import subprocess
import sys
import time
import timeit
import warnings
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import control
import cvxopt
import cvxopt.solvers

import sea_tune

ADDONS = ("pd-dob", "fsft-dob", "pd-af", "fsft-af")
#: alpha offsets of the timed add-on cases
TIMED_DELTAS = (-1e-3, 1e-3)
#: alpha offsets of the exactness section (1e-12 goes past the brief's 1e-9
#: to find where ispassive stops resolving the flip)
EXACT_DELTAS = (-1e-6, 1e-6, -1e-9, 1e-9, -1e-12, 1e-12)
#: the 50x threshold the README has to comment on
TARGET_SPEEDUP = 50.0


# ----------------------------------------------------------------- machine


def source_fingerprint() -> dict[str, Any]:
    """Git commit and a hash of the sea_tune modules this process imported.

    The figures belong to one state of the package; the hash identifies it
    even when the working tree has uncommitted edits. Only imported modules
    (and the problem files) count, so work on unrelated modules such as the
    tuner does not change it.
    """
    pkg = Path(sea_tune.__file__).resolve().parent
    mods = {
        Path(m.__file__).resolve()
        for name, m in list(sys.modules.items())
        if (name == "sea_tune" or name.startswith("sea_tune.")) and getattr(m, "__file__", None)
    }
    h = hashlib.sha256()
    for f in sorted(mods) + sorted(pkg.rglob("*.toml")):
        h.update(f.relative_to(pkg).as_posix().encode())
        h.update(f.read_bytes())
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(pkg), *args], capture_output=True, text=True, check=True).stdout

    commit, dirty = "unknown", None
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        commit = git("rev-parse", "--short", "HEAD").strip()
        dirty = bool(git("status", "--porcelain", "--", *map(str, sorted(mods))).strip())
    return {
        "sea_tune_commit": commit,
        "sea_tune_dirty": dirty,
        "sea_tune_sha256": h.hexdigest()[:16],
        "sea_tune_modules": sorted(f.relative_to(pkg).as_posix() for f in mods),
    }


def machine_facts() -> dict[str, Any]:
    """CPU, core count and the versions of everything on the timed paths.

    Returns
    -------
    dict
        ``cpu``, ``cores`` (logical, ``os.cpu_count``), ``cores_usable``
        (affinity mask), ``platform``, ``python`` and package versions.
    """
    cpu = "unknown"
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    versions = {}
    for pkg in ("sea_tune", "numpy", "scipy", "control", "cvxopt", "gmpy2"):
        try:
            versions[pkg] = importlib.metadata.version(pkg)
        except importlib.metadata.PackageNotFoundError:
            versions[pkg] = "not installed"
    return {
        **source_fingerprint(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_usable": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        **versions,
    }


# ------------------------------------------------------------------- cases


@dataclasses.dataclass
class Case:
    """One impedance to certify.

    Attributes
    ----------
    label : str
        Name shown in the tables, e.g. ``pd-dob a*+1e-03``.
    controller : str
    delta : float or None
        Offset from the analytic alpha_max; None for the analytic gains.
    alpha_max : float or None
        The analytic (marginally passive) alpha of an add-on.
    cl : sea_tune.ClosedLoop
        Float closed loop, the source of Z for ispassive.
    """

    label: str
    controller: str
    delta: float | None
    alpha_max: float | None
    cl: Any


def addon_case(prob: Any, name: str, delta: float) -> Case:
    """An add-on at ``alpha_max + delta``, alpha_max from the analytic tuning."""
    cl0 = sea_tune.closed_loop(name, prob)
    a_max = cl0.gains.alpha
    gains = dataclasses.replace(cl0.gains, alpha=a_max + delta)
    return Case(f"{name} a*{delta:+.0e}", name, delta, a_max, sea_tune.closed_loop(name, prob, gains))


def timed_cases(prob: Any) -> list[Case]:
    """The 17 timed cases: nine analytic impedances, four add-ons at alpha_max -/+ 1e-3."""
    cases = []
    for name in sea_tune.PAPER_CONTROLLERS:
        cl = sea_tune.closed_loop(name, prob)  # cpid: tune() returns the problem's [cpid] gains
        a_max = getattr(cl.gains, "alpha", None)
        cases.append(Case(name, name, None, a_max, cl))
    for name in ADDONS:
        for d in TIMED_DELTAS:
            cases.append(addon_case(prob, name, d))
    return cases


# ----------------------------------------------------------------- verdicts


@contextlib.contextmanager
def record_sdp() -> Iterator[dict[str, Any]]:
    """Record the status of the cvxopt SDP that ``ispassive`` solves.

    ``ispassive`` returns ``sol["x"] is not None``, so a solver that stops at
    its iteration limit (status ``"unknown"``) reads as "passive". The status
    shows which True verdicts were actually proved feasible. Used only for the
    untimed diagnostic call.
    """
    seen: dict[str, Any] = {}
    orig = cvxopt.solvers.sdp

    def spy(*args: Any, **kwargs: Any) -> Any:
        sol = orig(*args, **kwargs)
        seen["status"] = sol["status"]
        seen["iterations"] = sol.get("iterations")
        return sol

    cvxopt.solvers.sdp = spy
    try:
        yield seen
    finally:
        cvxopt.solvers.sdp = orig


def ispassive_verdict(sys_: Any) -> dict[str, Any]:
    """Call ``control.ispassive`` once, recording failures and warnings rather than raising.

    Returns
    -------
    dict
        ``passive`` (bool, or None on failure), ``error`` (message or None),
        ``warnings`` (list of str), ``sdp_status`` and ``sdp_iterations``.
    """
    out: dict[str, Any] = {"passive": None, "error": None, "warnings": []}
    with warnings.catch_warnings(record=True) as caught, record_sdp() as sdp:
        warnings.simplefilter("always")
        try:
            out["passive"] = bool(control.ispassive(sys_))
        except Exception as exc:  # a failed baseline is a result, not a crash
            out["error"] = f"{type(exc).__name__}: {exc}"
    out["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    out["sdp_status"] = sdp.get("status")
    out["sdp_iterations"] = sdp.get("iterations")
    return out


def certificate_verdict(case: Case, plant: Any) -> dict[str, Any]:
    """The exact certificate of one case, as a JSON-ready dict."""
    cert = sea_tune.certify_controller(case.cl.controller, plant, case.cl.gains)
    d = dataclasses.asdict(cert)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def fmt_ispassive(v: dict[str, Any]) -> str:
    """Short text of an ispassive verdict with its solver status."""
    if v["error"] is not None:
        return "FAILED"
    return f"{v['passive']} ({v['sdp_status']}, {v['sdp_iterations']} it)"


# ------------------------------------------------------------------- timing


def best_time(fn: Callable[[], Any], repeat: int, min_time: float) -> tuple[float, int]:
    """Best per-call time of ``fn`` in seconds, timeit-style.

    After two warm-up calls, ``number`` grows through 1, 2, 5, 10, ... until
    one batch takes at least ``min_time`` (like :meth:`timeit.Timer.autorange`
    but with a settable floor); the result is the minimum over ``repeat``
    batches divided by ``number``. The minimum is the least noisy estimate of
    the intrinsic cost on a shared machine.

    Returns
    -------
    seconds_per_call : float
    number : int
        Calls per repeat.
    """
    fn()
    fn()
    timer = timeit.Timer(fn)
    number = 1
    while True:
        for k in (1, 2, 5):
            n = number * k
            if timer.timeit(n) >= min_time:
                number = n
                break
        else:
            number *= 10
            continue
        break
    return min(timer.repeat(repeat=repeat, number=number)) / number, number


def swallow(fn: Callable[[], Any]) -> Callable[[], Any]:
    """``fn`` with exceptions suppressed, so a failing baseline is timed to its failure."""

    def call() -> None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the diagnostic call already recorded them
            try:
                fn()
            except Exception:
                pass

    return call


# --------------------------------------------------------------- benchmark


def run_timed(prob: Any, repeat: int, min_time: float) -> list[dict[str, Any]]:
    """Verdicts and timings of the 17 timed cases."""
    rows = []
    plant = prob.plant
    for case in timed_cases(prob):
        z_tf = case.cl.Z.tf()
        z_ss = control.ss(z_tf)  # outside the timed region: generous to ispassive
        cert = certificate_verdict(case, plant)
        ip_ss = ispassive_verdict(z_ss)
        ip_tf = ispassive_verdict(z_tf)
        ctrl, gains = case.cl.controller, case.cl.gains
        t_cert, n_cert = best_time(lambda: sea_tune.certify_controller(ctrl, plant, gains), repeat, min_time)
        # the exact verdict alone (what ispassive answers), without locating min Re Z
        t_verd, _ = best_time(lambda: sea_tune.certify_controller(ctrl, plant, gains, margin=False), repeat, min_time)
        verdict_only = sea_tune.certify_controller(ctrl, plant, gains, margin=False).passive
        t_ss, n_ss = best_time(swallow(lambda: control.ispassive(z_ss)), repeat, min_time)
        t_tf, n_tf = best_time(swallow(lambda: control.ispassive(z_tf)), repeat, min_time)
        agree = ip_ss["error"] is None and ip_ss["passive"] == cert["passive"] == verdict_only
        rows.append(
            {
                "case": case.label,
                "controller": case.controller,
                "alpha_max": case.alpha_max,
                "delta": case.delta,
                "alpha": getattr(gains, "alpha", None),
                "z_order": len(case.cl.Z.den) - 1,
                "certificate": cert,
                "ispassive_ss": ip_ss,
                "ispassive_tf": ip_tf,
                "tf_ss_same_verdict": ip_ss["passive"] == ip_tf["passive"] and ip_ss["error"] == ip_tf["error"],
                "agree": agree,
                "t_certificate_s": t_cert,
                "t_verdict_s": t_verd,
                "ratio_verdict_ss": t_ss / t_verd,
                "n_certificate": n_cert,
                "t_ispassive_ss_s": t_ss,
                "n_ispassive_ss": n_ss,
                "t_ispassive_tf_s": t_tf,
                "n_ispassive_tf": n_tf,
                "ratio_ss": t_ss / t_cert,
                "ratio_tf": t_tf / t_cert,
            }
        )
        print(f"  timed {case.label:<18} cert {t_cert * 1e3:8.3f} ms   ispassive(ss) {t_ss * 1e3:8.3f} ms", flush=True)
    return rows


def run_exactness(prob: Any) -> list[dict[str, Any]]:
    """Verdicts of both methods for the add-ons at alpha_max -/+ 1e-6, 1e-9, 1e-12 (not asserted)."""
    rows = []
    for name in ADDONS:
        for d in EXACT_DELTAS:
            case = addon_case(prob, name, d)
            cert = certificate_verdict(case, prob.plant)
            ip = ispassive_verdict(control.ss(case.cl.Z.tf()))
            rows.append(
                {
                    "case": case.label,
                    "controller": name,
                    "alpha_max": case.alpha_max,
                    "delta": d,
                    "alpha": case.cl.gains.alpha,
                    "certificate": cert,
                    "ispassive_ss": ip,
                    "agree": ip["error"] is None and ip["passive"] == cert["passive"],
                }
            )
    return rows


# ------------------------------------------------------------------ output


def print_machine(m: dict[str, Any]) -> None:
    print("Machine")
    dirty = " + uncommitted edits" if m["sea_tune_dirty"] else ""
    print(f"  sea_tune commit {m['sea_tune_commit']}{dirty}; sha256 of imported modules {m['sea_tune_sha256']}")
    print(f"  CPU      {m['cpu']}")
    print(f"  cores    {m['cores']} logical ({m['cores_usable']} usable)")
    print(f"  platform {m['platform']}")
    print(
        f"  Python {m['python']}, sea_tune {m['sea_tune']}, numpy {m['numpy']}, scipy {m['scipy']}, "
        f"control {m['control']}, cvxopt {m['cvxopt']}, gmpy2 {m['gmpy2']}"
    )


def print_timed(rows: list[dict[str, Any]]) -> None:
    print()
    print("Timed cases (ms per call, best of repeats; ratio = ispassive(ss) / certificate; ord = order of Z)")
    head = (
        f"{'case':<18} {'ord':>3} {'certificate':<12} {'ispassive(ss)':<34} {'agree':<5} "
        f"{'cert ms':>8} {'verdict ms':>10} {'isp(ss) ms':>10} {'isp(tf) ms':>10} {'ratio':>7} {'ratio(v)':>8}"
    )
    print(head)
    print("-" * len(head))
    for r in rows:
        print(
            f"{r['case']:<18} {r['z_order']:>3} {str(r['certificate']['passive']):<12} "
            f"{fmt_ispassive(r['ispassive_ss']):<34} {'yes' if r['agree'] else 'NO':<5} "
            f"{r['t_certificate_s'] * 1e3:8.3f} {r['t_verdict_s'] * 1e3:10.3f} {r['t_ispassive_ss_s'] * 1e3:10.3f} "
            f"{r['t_ispassive_tf_s'] * 1e3:10.3f} {r['ratio_ss']:7.1f} {r['ratio_verdict_ss']:8.1f}"
        )
    for r in rows:
        for key in ("ispassive_ss", "ispassive_tf"):
            v = r[key]
            if v["error"] or v["warnings"]:
                print(f"  note {r['case']} {key}: error={v['error']} warnings={v['warnings']}")
        if not r["tf_ss_same_verdict"]:
            print(f"  note {r['case']}: ispassive(tf) and ispassive(ss) verdicts differ")


def summary(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Aggregate ratios and the per-case extremes."""
    s_cert = sum(r["t_certificate_s"] for r in rows)
    s_ss = sum(r["t_ispassive_ss_s"] for r in rows)
    s_tf = sum(r["t_ispassive_tf_s"] for r in rows)
    ratios = [r["ratio_ss"] for r in rows]
    s_verd = sum(r["t_verdict_s"] for r in rows)
    return {
        "sum_verdict_s": s_verd,
        "aggregate_ratio_verdict_ss": s_ss / s_verd,
        "min_case_ratio_verdict_ss": min(r["ratio_verdict_ss"] for r in rows),
        "sum_certificate_s": s_cert,
        "sum_ispassive_ss_s": s_ss,
        "sum_ispassive_tf_s": s_tf,
        "aggregate_ratio_ss": s_ss / s_cert,
        "aggregate_ratio_tf": s_tf / s_cert,
        "min_case_ratio_ss": min(ratios),
        "max_case_ratio_ss": max(ratios),
        "cases_below_target": [r["case"] for r in rows if r["ratio_ss"] < TARGET_SPEEDUP],
        "disagreements": [r["case"] for r in rows if not r["agree"]],
    }


def print_summary(s: dict[str, Any]) -> None:
    print()
    print(
        f"Sum over cases: certificate {s['sum_certificate_s'] * 1e3:.3f} ms, "
        f"ispassive(ss) {s['sum_ispassive_ss_s'] * 1e3:.3f} ms, ispassive(tf) {s['sum_ispassive_tf_s'] * 1e3:.3f} ms"
    )
    print(
        f"Aggregate ratio (sum ispassive / sum certificate): {s['aggregate_ratio_ss']:.1f}x with state space "
        f"given, {s['aggregate_ratio_tf']:.1f}x with the transfer function given"
    )
    print(f"Per-case ratio (ss): min {s['min_case_ratio_ss']:.1f}x, max {s['max_case_ratio_ss']:.1f}x")
    print(
        f"Verdict only (margin=False): sum {s['sum_verdict_s'] * 1e3:.3f} ms, aggregate {s['aggregate_ratio_verdict_ss']:.1f}x, "
        f"per-case min {s['min_case_ratio_verdict_ss']:.1f}x"
    )
    if s["cases_below_target"]:
        print(f"Below {TARGET_SPEEDUP:g}x: {', '.join(s['cases_below_target'])}")
    print("Verdicts: " + ("all agree" if not s["disagreements"] else "DISAGREE on " + ", ".join(s["disagreements"])))


def print_exactness(rows: list[dict[str, Any]]) -> None:
    print()
    print("Exactness: add-ons near alpha_max (reported, not asserted)")
    head = f"{'case':<20} {'alpha':<20} {'certificate':<12} {'min Re Z':>11} {'ispassive(ss)':<34} {'agree':<5}"
    print(head)
    print("-" * len(head))
    for r in rows:
        c = r["certificate"]
        print(
            f"{r['case']:<20} {r['alpha']!r:<20} {str(c['passive']):<12} {c['min_re_z']:11.3e} "
            f"{fmt_ispassive(r['ispassive_ss']):<34} {'yes' if r['agree'] else 'NO':<5}"
        )
    miss = [r["case"] for r in rows if not r["agree"]]
    print("ispassive misses: " + (", ".join(miss) if miss else "none"))


# ----------------------------------------------------------------- profile

#: (module file, function) of the certificate's stages, for the --profile split
PHASES = (
    ("closed loop", "controllers.py", "closed_loop"),  # exact RST interconnection
    ("Routh", "passivity.py", "is_hurwitz"),
    ("Re/|D|^2", "poly.py", "re_product_conj"),  # Re[N D*] and |D|^2 as polynomials in w^2
    ("margin", "passivity.py", "_min_ratio"),  # float min Re Z; not part of the verdict
    ("np.roots", "_polynomial_impl.py", "roots"),  # inside the margin
    ("Sturm", "passivity.py", "nonnegative_on_halfline"),
)


def profile_certificate(prob: Any, calls: int = 500) -> list[dict[str, Any]]:
    """cProfile ``certify_controller`` on every timed case; share of each stage.

    cProfile inflates pure-Python call overhead, so the shares are indicative;
    the absolute per-call figure is the profiled one.
    """
    import cProfile
    import pstats

    out = []
    for case in timed_cases(prob):
        ctrl, gains = case.cl.controller, case.cl.gains
        fn = lambda: sea_tune.certify_controller(ctrl, prob.plant, gains)  # noqa: E731
        fn()
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(calls):
            fn()
        prof.disable()
        stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]

        def cum(file: str, func: str) -> float:
            return sum(v[3] for k, v in stats.items() if k[0].endswith(file) and k[2] == func)

        total = cum("passivity.py", "certify_controller")
        shares = {label: cum(f, fn_) / total for label, f, fn_ in PHASES} if total else {}
        out.append({"case": case.label, "profiled_us_per_call": 1e6 * total / calls, "shares": shares})
    return out


def print_profile(rows: list[dict[str, Any]]) -> None:
    print()
    print("Profile of certify_controller (cProfile; share of its cumulative time)")
    labels = [p[0] for p in PHASES]
    print(f"{'case':<18} {'us/call':>8} " + " ".join(f"{lab:>11}" for lab in labels))
    for r in rows:
        print(
            f"{r['case']:<18} {r['profiled_us_per_call']:8.0f} "
            + " ".join(f"{100 * r['shares'].get(lab, 0.0):10.0f}%" for lab in labels)
        )


# -------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; return 1 if any timed verdict disagrees, else 0."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="FILE", help="also save every figure to FILE as JSON")
    ap.add_argument("--repeat", type=int, default=5, help="timed repeats per case and method (default 5)")
    ap.add_argument("--min-time", type=float, default=0.1, help="minimum seconds per repeat (default 0.1)")
    ap.add_argument("--profile", action="store_true", help="also cProfile certify_controller per case")
    args = ap.parse_args(argv)

    t0 = time.perf_counter()
    prob = sea_tune.default_problem()
    machine = machine_facts()
    print_machine(machine)
    print()
    rows = run_timed(prob, args.repeat, args.min_time)
    print_timed(rows)
    s = summary(rows)
    print_summary(s)
    exact = run_exactness(prob)
    print_exactness(exact)
    prof = profile_certificate(prob) if args.profile else None
    if prof:
        print_profile(prof)
    wall = time.perf_counter() - t0
    print(f"\nwall time {wall:.1f} s")
    # the figures are only attributable to one source state if it did not change mid-run
    end_sha = source_fingerprint()["sea_tune_sha256"]
    machine["sea_tune_sha256_at_end"] = end_sha
    if end_sha != machine["sea_tune_sha256"]:
        print(f"WARNING: sea_tune sources changed during the run ({machine['sea_tune_sha256']} -> {end_sha})")

    if args.json:
        doc = {
            "machine": machine,
            "settings": {
                "repeat": args.repeat,
                "min_time_s": args.min_time,
                "baseline": "control.ispassive(Z_ss), Z_ss = control.ss(Z_tf) built outside the timed region",
                "certificate": "sea_tune.certify_controller(controller, plant, gains), end to end",
            },
            "timed": rows,
            "summary": s,
            "exactness": exact,
            "profile": prof,
            "wall_time_s": wall,
        }
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(doc, fh, indent=2, default=str)
        print(f"saved {args.json}")
    return 1 if s["disagreements"] else 0


if __name__ == "__main__":
    sys.exit(main())
