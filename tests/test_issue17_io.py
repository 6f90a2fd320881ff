"""Issue 17, items 9-12 and 14: hostile inputs and output paths give exit 2 and one line, before any work.

Every case runs in-process through :func:`sea_tune.cli.main.main` (each is
refused before a solve or a simulation starts), for every command that reads
the file or writes the path; a few run as real subprocesses, where the file
descriptors matter (``/dev/stdout`` on a pipe).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from sea_tune._io import check_outputs, nesting_depth, parse_json
from sea_tune._validate import LIMITS
from sea_tune.cli._problem import load_gains_file
from sea_tune.cli.main import main
from sea_tune.errors import OutputError, ParameterError
from sea_tune.model.controllers import get_controller
from sea_tune.model.problem import default_problem

ROOT = Path(__file__).resolve().parents[1]
BASE = (ROOT / "problems" / "symbitron.toml").read_text()
CPID = {"KPo": 1.0, "KIo": 0.5, "KDo": 0.015, "KPi": 6.0, "KIi": 3.0}

#: every command that reads a problem file, with the options it needs besides --problem
READERS = {
    "analyze": ["analyze"],
    "solve": ["solve", "--controller", "cpid"],
    "pareto": ["pareto", "--controller", "cpid", "--points", "2"],
    "robust": ["robust", "--controller", "cpid"],
    "simulate": ["simulate", "torque-id", "--controller", "cpid"],
    "export": ["export", "--controller", "cpid", "--format", "json"],
}


def run(args: list[str], capsys) -> tuple[int, str]:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    return code, err


def one_line_error(code: int, err: str) -> str:
    assert code == 2, err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


# ------------------------------------------------------------------ item 9: sizes and depths of inputs


def deep_toml() -> str:
    return BASE + "\n[tune]\nbounds = { KPi = " + "[" * 2000 + "1" + "]" * 2000 + " }\n"


def mildly_deep_toml() -> str:  # parses (below the recursion limit), then refused by depth
    return BASE + "\n[tune]\nbounds = { KPi = " + "[" * 40 + "1" + "]" * 40 + " }\n"


PROBLEM_CASES = {
    "deep": (deep_toml, "nest more than 32 levels deep"),
    "mildly deep": (mildly_deep_toml, "nest more than 32 levels deep"),
    "5000-digit integer": (lambda: BASE.replace("bandwidth_hz = 30.0", "bandwidth_hz = 1" + "0" * 5000),
                           "an integer has more than 4300 digits"),
    "over 1 MiB": (lambda: BASE + "#" * (1 << 20) + "\n", "larger than 1,048,576 bytes"),
}


@pytest.mark.parametrize("command", list(READERS))
@pytest.mark.parametrize("case", list(PROBLEM_CASES))
def test_hostile_problem_file_is_one_line(tmp_path, capsys, command, case):
    make, words = PROBLEM_CASES[case]
    p = tmp_path / "p.toml"
    p.write_text(make())
    line = one_line_error(*run([*READERS[command], "--problem", p], capsys))
    assert words in line and str(p) in line


def test_identify_reads_the_problem_the_same_way(tmp_path, capsys):
    p = tmp_path / "p.toml"
    p.write_text(deep_toml())
    log = tmp_path / "log.csv"
    log.write_text("t\n")
    line = one_line_error(*run(["identify", "--log", log, "--kind", "torque", "--problem", p], capsys))
    assert "nest more than 32 levels deep" in line


@pytest.mark.parametrize("command", ["analyze", "robust"])
def test_an_endless_problem_file_is_refused_at_the_limit(capsys, command):
    line = one_line_error(*run([*READERS[command], "--problem", "/dev/zero"], capsys))
    assert "problem file /dev/zero is larger than 1,048,576 bytes" in line and "input_bytes" in line


GAINS_CASES = {
    "deep": ("[" * 100000 + "]" * 100000, "nest more than 32 levels deep"),
    "mildly deep": ("[" * 40 + "]" * 40, "nest more than 32 levels deep"),
    "5000-digit integer": (json.dumps(CPID).replace("6.0", "1" + "0" * 5000), "KPi must be finite"),
    "1e300": (json.dumps({**CPID, "KPi": 1e300}), "|KPi| in gains file"),
    "over 1 MiB": (json.dumps(CPID) + " " * (1 << 20), "larger than 1,048,576 bytes"),
}
#: every command that reads --gains
GAINS_READERS = ("robust", "simulate", "export")


@pytest.mark.parametrize("command", GAINS_READERS)
@pytest.mark.parametrize("case", list(GAINS_CASES))
def test_hostile_gains_file_is_one_line(tmp_path, capsys, command, case):
    text, words = GAINS_CASES[case]
    g = tmp_path / "g.json"
    g.write_text(text)
    line = one_line_error(*run([*READERS[command], "--gains", g], capsys))
    assert words in line and str(g) in line


def test_dev_zero_as_gains_is_refused(capsys):
    line = one_line_error(*run([*READERS["robust"], "--gains", "/dev/zero"], capsys))
    assert "gains file /dev/zero is larger than 1,048,576 bytes" in line


def test_depth_is_counted_without_recursion():
    assert nesting_depth(1) == 0 and nesting_depth({"a": [1, {"b": []}]}) == 4
    deep: list = []
    for _ in range(100000):
        deep = [deep]
    assert nesting_depth(deep) == 100001
    with pytest.raises(ParameterError, match="nest more than 32"):
        parse_json("[" * 33 + "]" * 33, "x.json")
    assert parse_json("[" * 32 + "]" * 32, "x.json") is not None


def test_a_solve_result_is_within_the_depth_limit(tmp_path):

    docs = sorted((ROOT / "tests" / "golden").glob("*.json"))
    assert docs
    for d in docs:
        assert nesting_depth(json.loads(d.read_text())) <= LIMITS["nesting_depth"].high, d.name


# ------------------------------------------------------------------ item 10: sizes a user sets


SIZES = {
    "pareto --points": (["pareto", "--controller", "cpid", "--points", "1000000000"], "--points = 1000000000", "front_points"),
    "pareto --workers": (["pareto", "--controller", "cpid", "--workers", "200"], "--workers = 200", "workers"),
    "robust --workers": (["robust", "--controller", "cpid", "--workers", "200"], "--workers = 200", "workers"),
    "robust --samples": (["robust", "--controller", "cpid", "--samples", "100000000"], "--samples = 100000000", "robust_samples"),
    "analyze --response": (["analyze", "--json", "--response", "100000000"], "100000000", "response_points"),
}


@pytest.mark.parametrize("case", list(SIZES))
def test_sizes_are_bounded(capsys, case):
    args, words, limit = SIZES[case]
    line = one_line_error(*run(args, capsys))
    assert words in line and repr(limit) in line


SCENARIOS = {
    "800 x 800 values": ("{ inertia = [%s], stiffness = [%s] }" % (", ".join(["0.01"] * 800), ", ".join(["0.02"] * 800)),
                         "scenario_values"),
    "too many corners": ("{ inertia = [-0.1, 0.1, 0.2, 0.3], damping = [-0.1, 0.1, 0.2, 0.3], stiffness = [-0.1, 0.1, 0.2, 0.3] }",
                         "scenario_corners"),
}


@pytest.mark.parametrize("command", list(READERS))
@pytest.mark.parametrize("case", list(SCENARIOS))
def test_scenario_sizes_are_bounded_for_every_command(tmp_path, capsys, command, case):
    table, limit = SCENARIOS[case]
    p = tmp_path / "p.toml"
    p.write_text(BASE + f"\n[tune]\nscenarios = {table}\n")
    assert repr(limit) in one_line_error(*run([*READERS[command], "--problem", p], capsys))


# ------------------------------------------------------------------ item 11: one validation, every command

BAD_FILES = {
    "[bench] unknown key": BASE + "\n[bench]\nno_such_key = 1.0\n",
    "scenario plant out of range": BASE + "\n[tune]\nscenarios = { stiffness = [-0.9999999] }\n",
    "scenarios without [implementation]": BASE.split("[implementation]")[0] + "\n[tune]\nscenarios = { stiffness = [0.1] }\n",
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_the_same_bad_file_gets_the_same_line_from_every_command(tmp_path, capsys, case):
    p = tmp_path / "p.toml"
    p.write_text(BAD_FILES[case])
    messages = {}
    for command, args in READERS.items():
        line = one_line_error(*run([*args, "--problem", p], capsys))
        messages[command] = line.split(": error: ", 1)[1]
    assert len(set(messages.values())) == 1, messages


# ------------------------------------------------------------------ item 12: the shared gains-file check


def write(tmp_path: Path, doc: object, name: str = "g.json") -> Path:
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_a_result_of_another_controller_is_refused(tmp_path):
    p = write(tmp_path, {"name": "pd", "status": "optimal", "gains": {"KP": 1.0, "KD": 0.1}})
    with pytest.raises(ParameterError, match=r"solve result for controller 'pd', not 'cpid'"):
        load_gains_file(str(p), get_controller("cpid"), default_problem())


@pytest.mark.parametrize("command", GAINS_READERS)
def test_another_controllers_result_is_refused_by_every_command(tmp_path, capsys, command):
    p = write(tmp_path, {"name": "pd", "status": "optimal", "gains": {"KP": 1.0, "KD": 0.1}})
    assert "not 'cpid'" in one_line_error(*run([*READERS[command], "--gains", p], capsys))


def test_a_not_certified_result_warns_loudly(tmp_path, capsys):
    p = write(tmp_path, {"name": "cpid", "status": "not_certified", "gains": CPID})
    g = load_gains_file(str(p), get_controller("cpid"), default_problem())
    assert g.as_dict() == CPID
    err = capsys.readouterr().err
    assert "warning" in err and "'not_certified'" in err and "NOT certified" in err


def test_a_certified_result_and_a_plain_object_are_quiet(tmp_path, capsys):
    for doc in ({"name": "cpid", "status": "optimal", "gains": CPID}, CPID):
        assert load_gains_file(str(write(tmp_path, doc)), get_controller("cpid"), default_problem()).as_dict() == CPID
    assert capsys.readouterr().err == ""


def test_a_result_without_gains_is_refused(tmp_path):
    p = write(tmp_path, {"name": "cpid", "status": "infeasible", "gains": None})
    with pytest.raises(ParameterError, match="status 'infeasible' and no gains"):
        load_gains_file(str(p), get_controller("cpid"), default_problem())


@pytest.mark.parametrize("doc, words", [
    ({"KP": 1.0, "KD": 0.01, "alpha": 0.5, "filter_hz": 900.0}, "at or above the Nyquist frequency 500 Hz"),
    ({"KP": 1.0, "KD": 0.01, "alpha": 0.5, "filter_hz": 1e300}, "filter_hz = 1e+300 is above the supported frequency"),
    ({"KP": 1e300, "KD": 0.01, "alpha": 0.5, "filter_hz": 10.0}, "|KP| in gains file"),
    ({"KP": 1.0, "KD": 1e-300, "alpha": 0.5, "filter_hz": 10.0}, "|KD| in gains file"),
    ({"KP": 1.0, "KD": 0.01, "alpha": 0.5, "filter_hz": -10.0}, "filter_hz must be positive"),
    ({"KP": "1", "KD": 0.01, "alpha": 0.5, "filter_hz": 10.0}, "must be a number"),
])
def test_every_gain_is_range_checked(tmp_path, doc, words):
    with pytest.raises(ParameterError, match=None) as info:
        load_gains_file(str(write(tmp_path, doc)), get_controller("pd-dob"), default_problem())
    assert words in str(info.value) and "g.json" in str(info.value)


def test_nyquist_applies_only_with_an_implementation(tmp_path):
    doc = {"KP": 1.0, "KD": 0.01, "alpha": 0.5, "filter_hz": 900.0}
    g = load_gains_file(str(write(tmp_path, doc)), get_controller("pd-dob"), default_problem().ideal())
    assert g.filter_hz == 900.0


# ------------------------------------------------------------------ item 14: output paths

#: every writer: (command line without the path, the option)
WRITERS = {
    "solve --out": (["solve", "--controller", "cpid"], "--out"),
    "pareto --out": (["pareto", "--controller", "cpid", "--points", "2"], "--out"),
    "pareto --plot": (["pareto", "--controller", "cpid", "--points", "2"], "--plot"),
    "robust --out": (["robust", "--controller", "cpid"], "--out"),
    "simulate --log": (["simulate", "torque-id", "--controller", "cpid"], "--log"),
    "simulate --plot": (["simulate", "torque-id", "--controller", "cpid"], "--plot"),
    "identify --plot": (["identify", "--log", "LOG", "--kind", "torque"], "--plot"),
    "export --out": (["export", "--controller", "cpid", "--format", "json"], "--out"),
}


def writer_args(tmp_path: Path, case: str, path: object) -> list[str]:
    args, option = WRITERS[case]
    log = tmp_path / "in.csv"
    log.write_text("t\n")
    return [str(log) if a == "LOG" else a for a in args] + [option, str(path)]


@pytest.mark.parametrize("case", list(WRITERS))
@pytest.mark.parametrize("kind", ["empty", "trailing slash", "name too long", "fifo"])
def test_every_writer_refuses_a_bad_path_before_any_work(tmp_path, capsys, case, kind):
    option = WRITERS[case][1]
    ext = ".png" if option == "--plot" else ".csv" if option == "--log" else ".json"
    if kind == "fifo":
        path = tmp_path / f"fifo{ext}"
        os.mkfifo(path)
    else:
        path = {"empty": "", "trailing slash": f"{tmp_path}/sub/", "name too long": tmp_path / ("a" * 300 + ext)}[kind]
    line = one_line_error(*run(writer_args(tmp_path, case, path), capsys))
    words = {"empty": "the path is empty", "trailing slash": "is a directory path", "name too long": "ENAMETOOLONG",
             "fifo": "is a FIFO"}[kind]
    assert line.split(": error: ", 1)[1].startswith(f"{option}: ") and words in line, line
    assert not (tmp_path / "sub").exists()


@pytest.mark.parametrize("case, input_option", [
    ("solve --out", "--problem"), ("pareto --out", "--problem"), ("robust --out", "--problem"),
    ("robust --out", "--gains"), ("simulate --log", "--gains"), ("export --out", "--problem"),
    ("export --out", "--gains"), ("identify --plot", "--log"),
])
def test_an_output_may_not_overwrite_an_input(tmp_path, capsys, case, input_option):
    target = tmp_path / "in.json"
    target.write_text(json.dumps(CPID) if input_option == "--gains" else BASE)
    link = tmp_path / "link.json"
    link.symlink_to(target)  # the same file by another name
    args = writer_args(tmp_path, case, link)
    if input_option == "--log":
        args[args.index("--log") + 1] = str(target)
    else:
        args += [input_option, str(target)]
    before = target.read_bytes()
    line = one_line_error(*run(args, capsys))
    assert f"is also the {input_option} input" in line
    assert target.read_bytes() == before


def test_two_outputs_may_not_be_one_file(tmp_path):
    with pytest.raises(OutputError, match="is also the --out output"):
        check_outputs({"--out": tmp_path / "a.png", "--plot": tmp_path / "a.png"})


def test_dev_stdout_on_a_pipe_is_refused_before_the_solve():
    r = subprocess.run([sys.executable, "-m", "sea_tune.cli", "solve", "--controller", "cpid", "--out", "/dev/stdout"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.strip() == "sea-tune solve: error: --out: /dev/stdout is a FIFO (named pipe); only regular files are written, give a file path"
    assert r.stdout == ""  # nothing printed: the solve never ran


def test_dev_stdout_to_a_file_is_still_written(tmp_path):
    """A regular file behind /dev/stdout (``> file``) is a regular file: the check is about kinds, not names."""
    from sea_tune._io import check_writable

    out = tmp_path / "shell.txt"
    with open(out, "w") as fh:
        code = subprocess.run([sys.executable, "-c", "from sea_tune._io import check_writable; print(check_writable('/dev/stdout'))"],
                              stdout=fh, timeout=60).returncode
    assert code == 0 and out.read_text().strip() == str(out)
    del check_writable


def test_pareto_names_the_file_it_did_write(tmp_path, capsys, monkeypatch):
    """A failed --plot write after --out was written says so, instead of "nothing was written"."""
    import sea_tune._io as io

    real = io.write_atomic

    def fake(path, text, field="path"):
        if field == "--plot":
            raise OutputError(f"--plot: cannot write {path}: No space left on device (ENOSPC); this file was not written")
        return real(path, text, field)

    import sea_tune.fronts.run as fronts_run
    import sea_tune.report.figures as figures

    monkeypatch.setattr(io, "write_atomic", fake)
    monkeypatch.setattr(fronts_run, "run_plan", lambda plan, ex, progress=None: _Front())
    monkeypatch.setattr(figures, "plot_fronts", lambda fr, fmt: b"png")
    out, plot = tmp_path / "f.json", tmp_path / "f.png"
    line = one_line_error(*run(["pareto", "--controller", "pd", "--points", "2", "--out", out, "--plot", plot], capsys))
    assert f"(--out {out} was written)" in line and out.exists()


class _Front:
    points: list = []

    def to_json(self) -> str:
        return "{}"
