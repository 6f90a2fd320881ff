"""Benchmark: what ``--report DIR`` adds to ``sea-tune analyze`` (issue 19's target: at most 1.5 s), in one run.

Named baseline: ``sea-tune analyze`` itself (default problem, the paper's
nine controllers, implementation model). The two commands run as fresh
processes, interleaved (baseline, report, baseline, report, ...) so that a
change in the machine's load falls on both alike; each figure is the median
of ``--runs`` runs (default 7), in wall time and in CPU time (user + system, which a busy
machine inflates less). ``--ideal`` also times the ideal model.
Inside one process, the report's own phases are timed too: importing
matplotlib, drawing the figures (:func:`~sea_tune.report.assemble.build_report`),
rendering each as SVG and PNG, and writing the folder.

``--before REV`` also times the package as it was at the git revision REV
(``git archive`` into a temporary folder, put first on ``PYTHONPATH``), in
the same interleaved loop: before and after, in one run, under one load.

Run: ``python benchmarks/bench_report.py [--runs 7] [--before REV] [--json benchmarks/bench_report.json]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

CLI = [sys.executable, "-m", "sea_tune.cli"]
TARGET_S = 1.5


def timed(args: list[str], cwd: Path, tree: Path | None = None) -> tuple[float, float]:
    """Wall time and CPU time (user + system, a forked child's included) of one fresh process, s.

    ``tree``: a source tree of sea_tune to run instead of the installed one.
    """
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([*CLI, *args], cwd=cwd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise RuntimeError(f"{args} failed ({out.returncode}): {out.stderr[-500:]}")
    return wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def interleaved(extra: list[str], runs: int, cwd: Path, trees: dict[str, Path | None]) -> list[dict[str, Any]]:
    """One case per tree (label to source tree; None: the installed package), their runs interleaved."""
    got: dict[str, tuple[list, list]] = {label: ([], []) for label in trees}
    for i in range(runs):
        for label, tree in trees.items():
            base, rep = got[label]
            base.append(timed(["analyze", *extra], cwd, tree))
            out = cwd / f"r{i}"
            rep.append(timed(["analyze", *extra, "--report", str(out)], cwd, tree))
            shutil.rmtree(out)
    return [{"tree": label, **_case(extra, *got[label])} for label in trees]


def _case(extra: list[str], base: list, rep: list) -> dict[str, Any]:
    mb, mr = (statistics.median(w for w, _ in x) for x in (base, rep))
    cb, cr = (statistics.median(c for _, c in x) for x in (base, rep))
    return {"command": " ".join(["sea-tune analyze", *extra]), "baseline_s": mb, "with_report_s": mr, "added_s": mr - mb,
            "baseline_cpu_s": cb, "with_report_cpu_s": cr, "added_cpu_s": cr - cb,
            "baseline_runs_s": [w for w, _ in base], "report_runs_s": [w for w, _ in rep],
            "target_s": TARGET_S, "met": mr - mb <= TARGET_S}


def phases(cwd: Path) -> dict[str, float]:
    """The report's phases inside one process (after the analysis)."""
    import sea_tune as st

    prob = st.default_problem()
    res = st.analyze(prob)
    t = {"start": time.perf_counter()}
    import matplotlib.figure  # noqa: F401

    t["import matplotlib"] = time.perf_counter()
    from sea_tune.report.assemble import build_report
    from sea_tune.report.folder import write_files

    rep = build_report(res, prob)
    t["draw the figures"] = time.perf_counter()
    for f in rep.figures:
        rep.svg(f.name)
    t["render SVG"] = time.perf_counter()
    for f in rep.figures:
        rep.png(f.name)
    t["render PNG"] = time.perf_counter()
    files = rep.files()
    t["HTML and Markdown"] = time.perf_counter()
    write_files(files, cwd / "phases")
    t["write the folder"] = time.perf_counter()
    keys = list(t)
    return {k: t[k] - t[p] for p, k in zip(keys, keys[1:])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7)
    ap.add_argument("--ideal", action="store_true", help="also time sea-tune analyze --ideal")
    ap.add_argument("--before", metavar="REV", help="also time the package as it was at git revision REV, same run")
    ap.add_argument("--json", metavar="FILE")
    a = ap.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        cwd = Path(tmp)
        trees: dict[str, Path | None] = {}
        if a.before:
            old = Path(tmp) / "before"
            old.mkdir()
            archive = subprocess.run(["git", "archive", a.before, "sea_tune"], cwd=Path(__file__).resolve().parent.parent,
                                     capture_output=True, check=True).stdout
            subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
            trees[a.before] = old
        trees["this tree"] = None
        timed(["analyze"], cwd)  # warm the file cache once
        cases = interleaved([], a.runs, cwd, trees) + (interleaved(["--ideal"], a.runs, cwd, trees) if a.ideal else [])
        ph = phases(cwd)
    out = {"machine": {"python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
                       "load_average_1min_before": load_before, "load_average_1min_after": os.getloadavg()[0]},
           "runs": a.runs, "cases": cases, "phases_s": ph}
    for c in cases:
        print(f"[{c['tree']}] {c['command']}: {c['baseline_s']:.2f} s; with --report {c['with_report_s']:.2f} s; "
              f"added {c['added_s']:.2f} s wall (target <= {TARGET_S} s: {'met' if c['met'] else 'NOT met'}), "
              f"{c['added_cpu_s']:.2f} s CPU")
    print("phases: " + ", ".join(f"{k} {v:.3f} s" for k, v in ph.items()))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
