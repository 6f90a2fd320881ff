"""Malformed problem files: every command gives exit 2 and one line naming the key, never a traceback.

Each case edits the shipped problem file (a key set, removed or added, a
table dropped, raw text or bytes) and runs it through both ``sea-tune
analyze`` and ``sea-tune solve``, in-process (the file is rejected before any
solve starts), with and without ``--json``; a handful run in real
subprocesses too. Values inside the documented limits run without a
traceback through both commands (``test_values_at_the_limits_run``).
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as hs

from sea_tune._validate import LIMITS
from sea_tune.cli.main import main
from sea_tune.errors import ParameterError
from sea_tune.model.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
BASE = (ROOT / "problems" / "symbitron.toml").read_text()
DROP = object()


def edit(text: str, table: str | None, key: str, value: object) -> str:
    """Set ``key = value`` (TOML source) in ``[table]`` (None: top level), or drop it with DROP."""
    lines, out, section, done = text.splitlines(), [], None, False
    for line in lines:
        m = re.match(r"\[(\w+)\]", line)
        if m:
            if section == table and not done and value is not DROP:
                out.append(f"{key} = {value}")
                done = True
            section = m.group(1)
        if section == table and re.match(rf"{re.escape(key)}\s*=", line):
            if value is not DROP:
                out.append(f"{key} = {value}")
            done = True
            continue
        if table is None and section is None and not done and value is not DROP and line.startswith("["):
            out.append(f"{key} = {value}")
            done = True
        out.append(line)
    if not done and value is not DROP:
        out += [f"[{table}]"] if table is not None and section != table else []
        out.append(f"{key} = {value}")
    return "\n".join(out) + "\n"


def drop_table(text: str, table: str) -> str:
    """The text without ``[table]`` and its keys."""
    return re.sub(rf"(?ms)^\[{table}\].*?(?=^\[|\Z)", "", text)


def tune(**kv: str) -> str:
    return BASE + "\n[tune]\n" + "".join(f"{k} = {v}\n" for k, v in kv.items())


CASES: dict[str, tuple[str | bytes, str]] = {
    # case: (file text or bytes, what the one-line message must contain)
    # unknown and missing keys and tables
    "unknown top-level key": (edit(BASE, None, "colour", '"red"'), "colour"),
    "unknown table": (BASE + "\n[controller]\nname = 1\n", "controller"),
    "unknown plant key": (edit(BASE, "plant", "intertia", "1.0"), "plant.intertia"),
    "unknown dob key": (edit(BASE, "dob", "gain", "1.0"), "dob.gain"),
    "unknown analysis key": (edit(BASE, "analysis", "band", "[1, 2]"), "analysis.band"),
    "unknown tune key": (tune(colour='"red"'), "tune.colour"),
    "missing plant key": (edit(BASE, "plant", "stiffness", DROP), "plant.stiffness"),
    "missing sensor key": (edit(BASE, "sensors", "torque", DROP), "sensors.torque"),
    "missing target key": (edit(BASE, "target", "bandwidth_hz", DROP), "target.bandwidth_hz"),
    "missing dob filter": (edit(BASE, "dob", "filter_hz", DROP), "dob.filter_hz"),
    "missing cpid gain": (edit(BASE, "cpid", "KIi", DROP), "cpid.KIi"),
    "missing table sensors": (drop_table(BASE, "sensors"), "[sensors]"),
    "missing table target": (drop_table(BASE, "target"), "[target]"),
    "empty file": ("", "[plant]"),
    # wrong types
    "string inertia": (edit(BASE, "plant", "inertia", '"heavy"'), "plant.inertia must be a number, got str"),
    "bool inertia": (edit(BASE, "plant", "inertia", "true"), "plant.inertia must be a number, got bool"),
    "date inertia": (edit(BASE, "plant", "inertia", "1979-05-27"), "plant.inertia must be a number, got date"),
    "plant not a table": (drop_table(BASE, "plant").replace("[sensors]", "plant = 3\n[sensors]"), "[plant] must be a table"),
    "list damping ratio": (edit(BASE, "target", "damping_ratio", "[0.7]"), "target.damping_ratio must be a number"),
    "table sensor": (edit(BASE, "sensors", "torque", "{ a = 1 }"), "sensors.torque must be a number"),
    "string cpid gain": (edit(BASE, "cpid", "KPo", '"1"'), "cpid.KPo must be a number"),
    "string alpha": (edit(BASE, "dob", "alpha", '"max"'), "dob.alpha must be a number"),
    "band not a list": (edit(BASE, "analysis", "impedance_band_hz", "10"), "analysis.impedance_band_hz must be a list"),
    "band of three": (edit(BASE, "analysis", "noise_band_hz", "[1, 2, 3]"), "analysis.noise_band_hz must be a list"),
    "tune not a table": (BASE.replace("[plant]", "tune = 5\n[plant]"), "[tune] must be a table"),
    "name a number": (BASE.replace('name = "symbitron"', "name = 5"), "name must be a string"),
    "description a number": (re.sub(r"(?m)^description = .*$", "description = 5", BASE), "description must be a string"),
    "description a list": (re.sub(r'(?m)^description = .*$', 'description = ["a"]', BASE), "description must be a string"),
    # non-finite and non-positive values
    "inf stiffness": (edit(BASE, "plant", "stiffness", "inf"), "plant.stiffness must be finite"),
    "nan stiffness": (edit(BASE, "plant", "stiffness", "nan"), "plant.stiffness must be finite"),
    "overflowing float": (edit(BASE, "plant", "stiffness", "1e400"), "plant.stiffness must be finite"),
    "zero damping": (edit(BASE, "plant", "damping", "0"), "plant.damping must be positive"),
    "negative inertia": (edit(BASE, "plant", "inertia", "-1"), "plant.inertia must be positive"),
    "negative sensor": (edit(BASE, "sensors", "motor_velocity", "-0.1"), "sensors.motor_velocity must be positive"),
    "zero bandwidth": (edit(BASE, "target", "bandwidth_hz", "0"), "target.bandwidth_hz must be positive"),
    "-inf damping ratio": (edit(BASE, "target", "damping_ratio_pd", "-inf"), "target.damping_ratio_pd must be finite"),
    "zero filter": (edit(BASE, "dob", "filter_hz", "0"), "dob.filter_hz must be positive"),
    "negative alpha": (edit(BASE, "af", "alpha", "-0.1"), "af.alpha must be non-negative"),
    "alpha above 1": (edit(BASE, "dob", "alpha", "1.5"), "dob.alpha must be at most 1"),
    "zero cpid gain": (edit(BASE, "cpid", "KIi", "0"), "cpid.KIi must be positive"),
    "negative KDo": (edit(BASE, "cpid", "KDo", "-1"), "cpid.KDo must be non-negative"),
    "reversed band": (edit(BASE, "analysis", "impedance_band_hz", "[10, 1]"), "analysis.impedance_band_hz must have low < high"),
    # absurd magnitudes: the limit is named
    "huge inertia": (edit(BASE, "plant", "inertia", "1e300"), "plant.inertia = 1e+300 is above the supported inertia range"),
    "tiny inertia": (edit(BASE, "plant", "inertia", "1e-300"), "plant.inertia = 1e-300 is below the supported inertia range"),
    "tiny stiffness": (edit(BASE, "plant", "stiffness", "1e-300"), "plant.stiffness = 1e-300 is below"),
    "huge stiffness": (edit(BASE, "plant", "stiffness", "1e300"), "plant.stiffness = 1e+300 is above"),
    "huge damping": (edit(BASE, "plant", "damping", "1e300"), "plant.damping = 1e+300 is above"),
    "huge filter": (edit(BASE, "dob", "filter_hz", "1e300"), "dob.filter_hz = 1e+300 is above the supported frequency range"),
    "tiny filter": (edit(BASE, "af", "filter_hz", "1e-9"), "af.filter_hz = 1e-09 is below"),
    "damping ratio 1e4": (edit(BASE, "target", "damping_ratio", "1e4"), "target.damping_ratio = 10000 is above the supported damping ratio range"),
    "PD damping ratio 1e4": (edit(BASE, "target", "damping_ratio_pd", "1e4"), "target.damping_ratio_pd = 10000 is above"),
    "huge bandwidth": (edit(BASE, "target", "bandwidth_hz", "1e300"), "target.bandwidth_hz = 1e+300 is above"),
    "huge sensor sigma": (edit(BASE, "sensors", "torque", "1e300"), "sensors.torque = 1e+300 is above"),
    "huge cpid gain": (edit(BASE, "cpid", "KPo", "1e300"), "cpid.KPo = 1e+300 is above the supported controller gain range"),
    "huge integer": (edit(BASE, "plant", "inertia", "1" + "0" * 400), "plant.inertia must be finite"),
    "huge analysis band": (edit(BASE, "analysis", "noise_band_hz", "[0, 1e9]"), "analysis.noise_band_hz[1] = 1e+09 is above"),
    "bandwidth far below resonance": (
        edit(edit(BASE, "plant", "stiffness", "1e9"), "plant", "inertia", "1e-9"),
        "target.bandwidth_hz / f_n (30 Hz / 1.592e+08 Hz",
    ),
    # bad [tune] tables: analyze rejects them as solve does
    "multistart 0": (tune(multistart="0"), "tune.multistart must be an integer"),
    "multistart float": (tune(multistart="1.5"), "tune.multistart must be an integer"),
    "multistart huge": (tune(multistart="1000000"), "tune.multistart must be an integer >= 1 and <= 1000"),
    "grid bool": (tune(grid_per_decade="true"), "tune.grid_per_decade must be an integer"),
    "grid of 1": (tune(grid_per_decade="1"), "tune.grid_per_decade must be an integer >= 2"),
    "negative max_cuts": (tune(max_cuts="-1"), "tune.max_cuts must be an integer"),
    "negative seed": (tune(seed="-1"), "tune.seed must be a non-negative integer"),
    "free a string": (tune(free='"KPo"'), "tune.free must be a list"),
    "free empty": (tune(free="[]"), "tune.free is empty"),
    "free of numbers": (tune(free="[1, 2]"), "tune.free must be a list of gain names"),
    "bounds reversed": (tune(bounds="{ KPi = [20.0, 1.0] }"), "tune.bounds.KPi must have low < high"),
    "bounds from 0": (tune(bounds="{ KPi = [0, 1] }"), "tune.bounds.KPi[0] must be positive"),
    "bounds huge": (tune(bounds="{ KPi = [1, 1e300] }"), "tune.bounds.KPi[1] = 1e+300 is above"),
    "bounds not a table": (tune(bounds="3"), "tune.bounds must be a table"),
    "tune bandwidth negative": (tune(bandwidth_hz="-30"), "tune.bandwidth_hz must be positive"),
    "tune band reversed": (tune(bandwidth_hz="[31, 29]"), "tune.bandwidth_hz must have low < high"),
    "tune bandwidth huge": (tune(bandwidth_hz="1e300"), "tune.bandwidth_hz = 1e+300 is above"),
    "tune bandwidth string": (tune(bandwidth_hz='"fast"'), "tune.bandwidth_hz must be a number"),
    "negative peak": (tune(resonance_peak_db="-1"), "tune.resonance_peak_db must be non-negative"),
    "huge peak": (tune(resonance_peak_db="1e6"), "tune.resonance_peak_db = 1e+06 is above"),
    "peak and damping ratio": (tune(resonance_peak_db="1.0", damping_ratio="0.7"), "tune.resonance_peak_db or tune.damping_ratio, not both"),
    "tune damping ratio 1e4": (tune(damping_ratio="1e4"), "tune.damping_ratio = 10000 is above"),
    "passive a string": (tune(passive='"yes"'), "tune.passive must be true or false"),
    "negative margin": (tune(passivity_margin="-1"), "tune.passivity_margin must be non-negative"),
    "huge margin": (tune(passivity_margin="1e300"), "tune.passivity_margin = 1e+300 is above"),
    "margin band reversed": (tune(margin_band_hz="[10, 1]"), "tune.margin_band_hz must have low < high"),
    "unknown noise sensor": (tune(noise_asd_max="{ wind = 1 }"), "tune.noise_asd_max: unknown sensor"),
    "noise budget a number": (tune(noise_asd_max="0.001"), "tune.noise_asd_max must be a table"),
    "negative noise budget": (tune(noise_asd_max="{ torque = -1 }"), "tune.noise_asd_max.torque must be positive"),
    "negative noise weight": (tune(noise_weight="-1"), "tune.noise_weight must be non-negative"),
    "tracking a word": (tune(tracking_error_max='"none"'), "tune.tracking_error_max must be a number"),
    "zero tracking band": (tune(tracking_band_hz="0"), "tune.tracking_band_hz must be positive"),
    "impedance band from 0": (tune(impedance_band_hz="[0, 10]"), "tune.impedance_band_hz[0] must be positive"),
    "unknown method": (tune(method='"magic"'), "tune.method must be one of auto, nlp, convex"),
    "unknown objective": (tune(objective='"median_db"'), "tune.objective must be one of mean_db, max_db"),
    "excess nan": (tune(impedance_excess_db="nan"), "tune.impedance_excess_db must be finite"),
    "excess a word": (tune(impedance_excess_db='"none"'), "tune.impedance_excess_db must be a number"),
    "excess true": (tune(impedance_excess_db="true"), "tune.impedance_excess_db must be a number"),
    "excess huge": (tune(impedance_excess_db="1e3"), "tune.impedance_excess_db = 1000 is above"),
    "unknown convex passivity": (tune(convex_passivity='"socp"'), 'tune.convex_passivity must be "sos" or "lp"'),
    "zero rtol": (tune(bandwidth_rtol="0"), "tune.bandwidth_rtol must be positive"),
    "rtol of 2": (tune(bandwidth_rtol="2"), "tune.bandwidth_rtol = 2 is above"),
    # encodings and TOML syntax: the message quotes the line
    "Latin-1 byte": (BASE.replace("Symbitron exoskeleton", "B\u00fchler exoskeleton").encode("latin-1"), "is not UTF-8 text (byte 0xfc"),
    "UTF-16 file": (BASE.encode("utf-16"), "is not UTF-8 text (byte 0xff at offset 0)"),
    "duplicate key": (BASE.replace("stiffness = 1535.0", "stiffness = 1535.0\nstiffness = 1600.0"), "`stiffness = 1600.0`"),
    "duplicate table": (BASE + "\n[plant]\ninertia = 1.0\n", "`[plant]`"),
    "unclosed table header": (BASE.replace("[plant]", "[plant"), "is not valid TOML"),
    "key without value": (BASE.replace("inertia = 0.9581", "inertia ="), "`inertia =`"),
    "NUL byte": (BASE.replace("[plant]", "[plant]\0"), "is not valid TOML"),
}
SUBPROCESS = ["description a number", "huge inertia", "multistart 0", "UTF-16 file"]


def problem_file(folder: Path, case: str) -> Path:
    text, _ = CASES[case]
    p = folder / "bad.toml"
    (p.write_bytes if isinstance(text, bytes) else p.write_text)(text)
    return p


def check_one_line(code: int, out: str, err: str, cmd: str, needle: str) -> None:
    assert code == 2, (code, err)
    assert "Traceback" not in err and "Traceback" not in out
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"sea-tune {cmd}: error: "), err
    assert needle in lines[0], (needle, lines[0])


def test_at_least_60_cases():
    assert len(CASES) >= 60


@pytest.mark.parametrize("cmd", ["analyze", "solve"])
@pytest.mark.parametrize("case", list(CASES))
def test_malformed_problem_file(tmp_path, capsys, monkeypatch, case, cmd):
    import sea_tune.tuning.solve as tuning_solve

    def no_solve(*a, **k):
        raise AssertionError("the solve started although the file is malformed")
    monkeypatch.setattr(tuning_solve, "solve", no_solve)
    path, needle = problem_file(tmp_path, case), CASES[case][1]
    check_one_line(main([cmd, "--problem", str(path)]), *capsys.readouterr(), cmd, needle)
    code = main([cmd, "--problem", str(path), "--json"])
    out, err = capsys.readouterr()
    check_one_line(code, "", err, cmd, needle)
    assert json.loads(out) == {"status": "error", "message": err.strip().split(": error: ", 1)[1]}


@pytest.mark.parametrize("case", SUBPROCESS)
def test_malformed_problem_file_in_a_subprocess(tmp_path, case):
    path, needle = problem_file(tmp_path, case), CASES[case][1]
    for cmd in ("analyze", "solve"):
        r = subprocess.run([sys.executable, "-m", "sea_tune.cli", cmd, "--problem", str(path)],
                           cwd=tmp_path, capture_output=True, text=True, timeout=60)
        check_one_line(r.returncode, r.stdout, r.stderr, cmd, needle)
        assert r.stdout == ""


def test_byte_order_mark_is_accepted(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert load_problem(p) == load_problem(ROOT / "problems" / "symbitron.toml")


# ------------------------------------------------------------------ the limits themselves

#: every problem-file value with a limit: (table, key, limit)
LIMITED = [
    ("plant", "inertia", "inertia"), ("plant", "damping", "damping"), ("plant", "stiffness", "stiffness"),
    ("sensors", "torque", "sigma"), ("sensors", "output_acceleration", "sigma"),
    ("target", "bandwidth_hz", "frequency"), ("target", "damping_ratio", "damping_ratio"),
    ("target", "damping_ratio_pd", "damping_ratio"), ("dob", "filter_hz", "frequency"), ("af", "filter_hz", "frequency"),
    ("cpid", "KPo", "gain"), ("cpid", "KIi", "gain"),
]


def doc_with(table: str, key: str, value: float) -> dict:
    """The shipped problem with one value set, and the bandwidth-to-resonance ratio kept inside its own limit."""
    import tomllib

    doc = tomllib.loads(BASE)
    doc[table][key] = value
    plant, target = doc["plant"], doc["target"]
    if table == "plant":  # the target at the new natural frequency
        fn = math.sqrt(plant["stiffness"] / plant["inertia"]) / (2 * math.pi)
        target["bandwidth_hz"] = min(max(fn, LIMITS["frequency"].low), LIMITS["frequency"].high)
    elif (table, key) == ("target", "bandwidth_hz") and value > 0:  # a spring resonating at sqrt(bandwidth) Hz
        plant["stiffness"] = plant["inertia"] * (2 * math.pi * math.sqrt(value)) ** 2
    return doc


@pytest.mark.parametrize(("table", "key", "limit"), LIMITED, ids=[f"{t}.{k}" for t, k, _ in LIMITED])
def test_limit_boundaries(table, key, limit):
    """At each end of the range the value passes; 1e-6 beyond it, the message names the limit."""
    from sea_tune.model.problem import problem_from_dict

    lim = LIMITS[limit]
    for inside in (lim.low, lim.high):
        problem_from_dict(doc_with(table, key, inside), "t.toml")
    for outside, side in ((lim.low * (1 - 1e-6), "below"), (lim.high * (1 + 1e-6), "above")):
        with pytest.raises(ParameterError, match=rf"{table}\.{key} = .* is {side} the supported .* range.*limit '{limit}'"):
            problem_from_dict(doc_with(table, key, outside), "t.toml")


def near_limits(limit: str) -> hs.SearchStrategy[float]:
    """Values at, next to and log-uniformly between the ends of a limit."""
    lim = LIMITS[limit]
    lo, hi = math.log10(lim.low), math.log10(lim.high)
    return hs.one_of(hs.sampled_from([lim.low, lim.high, lim.low * 1.01, lim.high / 1.01]),
                     hs.floats(lo, hi).map(lambda e: 10.0**e))


@hs.composite
def limit_problems(draw: hs.DrawFn) -> str:
    """Problem-file text with every limited value drawn near its limits (the bandwidth ratio kept valid)."""
    text = BASE
    j, k = draw(near_limits("inertia")), draw(near_limits("stiffness"))
    fn = math.sqrt(k / j) / (2 * math.pi)
    ratio = draw(hs.sampled_from([1e-4, 1e-2, 1.0, 1e2, 1e4]))
    bw = min(max(fn * ratio, LIMITS["frequency"].low), LIMITS["frequency"].high)
    values = {
        ("plant", "inertia"): j, ("plant", "stiffness"): k, ("plant", "damping"): draw(near_limits("damping")),
        ("target", "bandwidth_hz"): bw,
        ("target", "damping_ratio"): draw(near_limits("damping_ratio")),
        ("target", "damping_ratio_pd"): draw(near_limits("damping_ratio")),
        ("dob", "filter_hz"): draw(near_limits("frequency")), ("af", "filter_hz"): draw(near_limits("frequency")),
        ("sensors", "torque"): draw(near_limits("sigma")),
        ("sensors", "motor_velocity"): draw(near_limits("sigma")),
        ("cpid", "KPo"): draw(near_limits("gain")), ("cpid", "KIi"): draw(near_limits("gain")),
    }
    for (table, key), x in values.items():
        text = edit(text, table, key, repr(float(x)))
    return text


def _runs_without_traceback(tmp_path, capsys, text, controller, model):
    p = tmp_path / "p.toml"
    p.write_text(text)
    for argv in (["analyze", "--problem", str(p), *model], ["solve", "--problem", str(p), "--controller", controller, *model]):
        code = main(argv)
        out, err = capsys.readouterr()
        assert code in (0, 1, 2), (argv, code)
        assert "Traceback" not in err
        if code == 2:
            assert len(err.splitlines()) == 1, err


@settings(max_examples=15, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=limit_problems(), controller=hs.sampled_from(["pd", "pd-dob"]))  # the fast ones: about 0.4 s an example
def test_values_at_the_limits_run(tmp_path, capsys, text, controller):
    """Whatever passes validation runs through analyze and solve (ideal model) to a result or a one-line user error."""
    _runs_without_traceback(tmp_path, capsys, text, controller, ["--ideal"])


@settings(max_examples=4, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=limit_problems(), controller=hs.sampled_from(["pd", "pd-dob"]))
def test_values_at_the_limits_run_on_the_implementation(tmp_path, capsys, text, controller):
    """The same on the implementation model (the default problem's [implementation] table), fewer examples: slower."""
    _runs_without_traceback(tmp_path, capsys, text, controller, [])


#: every [tune] value with a limit: (key, limit, how the value goes in the table)
TUNE_LIMITED = [
    ("bandwidth_hz", "frequency", lambda x: x), ("bandwidth_hz", "frequency", lambda x: [x / 2, x] if x > 1 else [x, 2 * x]),
    ("bandwidth_rtol", "rtol", lambda x: x), ("resonance_peak_db", "peak_db", lambda x: x),
    ("damping_ratio", "damping_ratio", lambda x: x), ("passivity_margin", "impedance", lambda x: x),
    ("margin_band_hz", "frequency", lambda x: [x / 2, x] if x > 1 else [x, 2 * x]),
    ("noise_asd_max", "torque_asd", lambda x: {"torque": x}), ("noise_weight", "weight", lambda x: x),
    ("tracking_error_max", "tracking_error", lambda x: x), ("tracking_band_hz", "frequency", lambda x: x),
    ("bounds", "gain", lambda x: {"KP": [x / 2, x] if x > 1 else [x, 2 * x]}),
]


@pytest.mark.parametrize(("key", "limit", "value"), TUNE_LIMITED, ids=[f"tune.{k}-{i}" for i, (k, _, _) in enumerate(TUNE_LIMITED)])
def test_tune_limit_boundaries(key, limit, value):
    from sea_tune.tuning.spec import TuneSpec

    lim = LIMITS[limit]
    for inside in (lim.low, lim.high):
        if inside > 0:
            TuneSpec.from_table({key: value(inside)})
    for outside in (lim.low * (1 - 1e-6), lim.high * (1 + 1e-6)):
        if outside > 0:
            with pytest.raises(ParameterError, match=rf"tune\.{key}.* = .* the supported .* range.*limit '{limit}'"):
                TuneSpec.from_table({key: value(outside)})


@pytest.mark.parametrize("key", ["grid_per_decade", "multistart", "max_cuts"])
def test_tune_size_limits(key):
    from sea_tune.tuning.spec import TuneSpec

    lim = LIMITS[key]
    for inside in (int(lim.low), int(lim.high)):
        TuneSpec.from_table({key: inside})
    for outside in (int(lim.low) - 1, int(lim.high) + 1):
        with pytest.raises(ParameterError, match=rf"tune\.{key} must be an integer >= {lim.low:g} and <= {lim.high:g}"):
            TuneSpec.from_table({key: outside})


def test_readme_quotes_every_limit():
    text = (ROOT / "README.md").read_text()
    for name, lim in LIMITS.items():
        assert f"`{name}`" in text, name
        if name not in ("grid_per_decade", "multistart", "max_cuts"):
            assert f"| {lim.text()}" in text, (name, lim.text())
