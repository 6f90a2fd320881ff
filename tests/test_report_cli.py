"""``--report DIR`` on the command line (issue 19): every figure and file, bad input, interrupts.

Each case runs ``sea-tune`` in a subprocess, as a user would. A refused
report is exit 2 with one line on stderr, and leaves no folder at all: not
``DIR``, not its temporary sibling.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

CLI = [sys.executable, "-m", "sea_tune.cli"]
FIGURES = ("bode", "impedance", "re_z", "noise", "nyquist", "step")
REPORT_FILES = sorted(["index.html", "report.md", *(f"{n}.{e}" for n in FIGURES for e in ("svg", "png"))])
#: the missing-matplotlib case: the import fails as it does where matplotlib is not installed
NO_MATPLOTLIB = "import sys; sys.modules['matplotlib'] = None; from sea_tune.cli.main import main; sys.exit(main(sys.argv[1:]))"


def run(args, cwd, prefix=CLI, timeout=300):
    return subprocess.run([*prefix, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout)


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def check_page(folder: Path) -> None:
    assert names(folder) == REPORT_FILES
    page = (folder / "index.html").read_text()
    assert page.count("<svg") == len(FIGURES)
    assert not re.search(r"https?:|file:|//[a-z]|<script|\ssrc=", page, re.I)
    md = (folder / "report.md").read_text()
    assert all(f"({n}.svg)" in md for n in FIGURES)
    for n in FIGURES:
        assert (folder / f"{n}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert (folder / f"{n}.svg").read_text().lstrip().startswith("<?xml")


def test_analyze_report_on_the_default_problem(tmp_path):
    r = run(["analyze", "--report", "out/"], tmp_path)
    assert r.returncode == 0, r.stderr
    check_page(tmp_path / "out")
    assert names(tmp_path) == ["out"]  # no temporary sibling left
    again = run(["analyze", "--report", "out/", "--force", "--controller", "pd"], tmp_path)
    assert again.returncode == 0, again.stderr
    assert "fsfm" not in (tmp_path / "out" / "report.md").read_text()  # replaced, not merged


def test_solve_report_on_the_default_problem(tmp_path):
    r = run(["solve", "--controller", "cpid", "--json", "--report", "out2/"], tmp_path)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)  # still exactly one JSON object on stdout
    check_page(tmp_path / "out2")
    md = (tmp_path / "out2" / "report.md").read_text()
    assert "cpid (tuned, optimal)" in md and "cpid (reference)" in md
    assert f"| binding constraints | {', '.join(res['binding'])} |" in md


def _file_parent(tmp: Path) -> str:
    (tmp / "afile").write_text("x")
    return "afile/out"


@pytest.mark.parametrize("case", ["unknown-controller", "existing", "existing-json", "parent-is-a-file", "unwritable",
                                  "force-alone", "no-matplotlib"])
def test_bad_input_is_one_line_exit_2_and_no_folder(tmp_path, case):
    args, prefix, target = ["analyze", "--report", "out"], CLI, "out"
    if case == "unknown-controller":
        args += ["--controller", "nosuch"]
    elif case.startswith("existing"):
        (tmp_path / "out").mkdir()
        args += ["--json"] if case == "existing-json" else []
    elif case == "parent-is-a-file":
        target = _file_parent(tmp_path)
        args = ["analyze", "--report", target]
    elif case == "unwritable":  # /proc takes no new folder, even from root
        target = "/proc/sea_tune_report_test"
        args = ["analyze", "--controller", "pd", "--report", target]
    elif case == "force-alone":
        args = ["analyze", "--force"]
    elif case == "no-matplotlib":
        prefix = [sys.executable, "-c", NO_MATPLOTLIB]
    before = names(tmp_path)
    r = run(args, tmp_path, prefix)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert len(r.stderr.splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith("sea-tune analyze: error: ")
    if case == "no-matplotlib":
        assert "pip install 'sea_tune[plot]'" in r.stderr
    if case == "existing-json":
        assert json.loads(r.stdout)["status"] == "error"
    assert names(tmp_path) == before  # nothing new, no temporary sibling
    if case == "unwritable":
        assert not Path(target).exists()


def _default_signals() -> None:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_DFL)


def _interrupt(tmp: Path, after_s: float) -> subprocess.CompletedProcess:
    p = subprocess.Popen([*CLI, "analyze", "--report", "out"], cwd=tmp, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=_default_signals)
    time.sleep(after_s)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


def test_sigint_while_the_report_is_drawn_leaves_no_folder(tmp_path):
    """Signals from the end of the analysis to the end of the report: each run stops whole (130, nothing) or ends whole."""
    t0 = time.monotonic()
    plain = run(["analyze"], tmp_path)
    analysis_s = time.monotonic() - t0
    assert plain.returncode == 0
    outcomes = []
    for k, extra in enumerate((0.15, 0.45, 0.8, 1.2)):
        folder = tmp_path / str(k)
        folder.mkdir()
        r = _interrupt(folder, analysis_s + extra)
        outcomes.append(r.returncode)
        if r.returncode == 130:
            assert r.stderr.splitlines() == ["sea-tune analyze: interrupted by SIGINT; stopped without writing any file"]
            assert names(folder) == []
        else:
            assert r.returncode == 0, r.stderr
            check_page(folder / "out")
            assert names(folder) == ["out"]
    assert 130 in outcomes, f"no signal came while the report was drawn: {outcomes}"
