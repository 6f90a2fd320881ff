"""Record (or check) the JSON outputs of the README's examples, for the behaviour-unchanged test.

``python tests/golden/record.py`` rewrites ``tests/golden/*.json`` from the installed
``sea-tune``; the test ``tests/test_golden.py`` runs the same commands and compares. Wall
times, the package version and other run-dependent fields are removed first (:func:`normalise`).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent

#: name -> the command's arguments after ``sea-tune`` (all print one JSON object).
#: ``fast`` runs in the fast tier; the rest in the acceptance tier.
CASES: dict[str, tuple[list[str], bool]] = {
    "analyze": (["analyze", "--json", "--response", "40"], True),
    "analyze_ideal": (["analyze", "--ideal", "--json", "--response", "40"], True),
    "export_pd_dob": (["export", "--controller", "pd-dob", "--format", "json"], True),
    "simulate_impact_fsfm": (["simulate", "impact", "--controller", "fsfm", "--json"], True),
    "solve_cpid": (["solve", "--controller", "cpid", "--json"], False),
    # the nominal design (robustness 0): recorded before the robust default became the default (issue 16)
    "solve_cpid_nominal": (["solve", "--controller", "cpid", "--robustness", "0", "--json"], False),
    "solve_cpid_ideal": (["solve", "--controller", "cpid", "--ideal", "--json"], False),
    "solve_pd_dob": (["solve", "--controller", "pd-dob", "--json"], False),
    "solve_vallery": (["solve", "--problem", str(ROOT / "problems" / "vallery_counterexample.toml"), "--json"], False),
    "robust_fsft": (["robust", "--controller", "fsft", "--json"], False),
    "pareto_pd_dob_ideal": (["pareto", "--controller", "pd-dob", "--ideal", "--points", "4", "--json"], False),
}

#: Keys whose values depend on the run, not on the answer.
VOLATILE = {"solve_time_s", "build_s", "solve_s", "wall_s", "speed_x_real_time", "wall_time_s", "version"}


def normalise(obj):
    """``obj`` with every volatile key removed, recursively."""
    if isinstance(obj, dict):
        return {k: normalise(v) for k, v in obj.items() if k not in VOLATILE}
    if isinstance(obj, list):
        return [normalise(v) for v in obj]
    return obj


def run(name: str) -> tuple[int, object]:
    """Exit code and normalised JSON output of case ``name``."""
    args, _ = CASES[name]
    exe = Path(sys.executable).with_name("sea-tune")
    p = subprocess.run([str(exe), *args], capture_output=True, text=True, cwd=ROOT, timeout=900)
    return p.returncode, normalise(json.loads(p.stdout))


def main() -> None:
    names = sys.argv[1:] or list(CASES)
    for name in names:
        code, out = run(name)
        (HERE / f"{name}.json").write_text(json.dumps({"exit_code": code, "output": out}, indent=1, sort_keys=True) + "\n")
        print(name, code)


if __name__ == "__main__":
    main()
