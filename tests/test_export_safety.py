"""Issue 17, items 1-5 and 12: the firmware header is safe, usable twice, documented, certified as flashed, quick."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as hs

import sea_tune as st
from sea_tune.analysis.sampled import SampledLoop
from sea_tune.bench.logs import BenchLog, read_csv
from sea_tune.bench.program import build_program
from sea_tune.export.certify import certify_program
from sea_tune.export.firmware import HeaderInfo, to_c
from sea_tune.model.controllers import get_controller

PROB = st.default_problem()
CC = shutil.which("cc") or shutil.which("gcc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
EXE = str(Path(sys.executable).with_name("sea-tune"))

HOSTILE = [
    "x */\nint injected(void) { return 42; }\n/* y",
    '#include "/etc/hostname"',
    "\n#include \"/etc/hostname\"\n",
    "#endif",
    "\n#endif\n#define SEA_H\n",
    "??/",
    "a\\\nint injected2;",
    "nul\x00byte",
    "non-ascii: \u00e9\u2028\u202e\U0001F600 \ud800",
    "x" * 10_000,
    "*/ */ /* // \r\n\f\v\t",
]


def _program(name="pd-dob"):
    return build_program(name, PROB.plant, st.analytic_gains(name, PROB), PROB.implementation)


def _compile_symbols(header: str, tmp: Path) -> tuple[set[str], str]:
    """Compile the header alone (C99, pedantic, warnings as errors): its symbols (nm) and the included files (-H)."""
    h = tmp / "h.h"
    h.write_bytes(header.encode("utf-8"))
    flags = ["-std=c99", "-Wall", "-Werror", "-pedantic", "-x", "c"]
    subprocess.run([CC, *flags, "-c", str(h), "-o", str(tmp / "h.o")], check=True, capture_output=True)
    pre = subprocess.run([CC, *flags, "-E", "-H", str(h)], check=True, capture_output=True, text=True)
    nm = subprocess.run(["nm", str(tmp / "h.o")], check=True, capture_output=True, text=True).stdout
    syms = {line.split()[-1] for line in nm.splitlines() if line.strip()}
    return syms, pre.stderr + pre.stdout


def _hostile_header(name: str, prog) -> str:
    info = HeaderInfo(filename=name, version=name, gains={name: 1.0, "KP": 2.0}, warnings=(name,))
    return to_c(replace(prog, controller=name), meta={name: name, "problem": name}, info=info)


def _assert_clean(text: str, header: str, syms: set[str], pre: str) -> None:
    assert syms == {"SEA_P0_COEFFS", "SEA_P1_COEFFS"}
    assert "injected" not in pre and "hostname" not in pre
    included = [ln for ln in pre.splitlines() if re.match(r"^\.+ ", ln)]  # -H lists every included file
    assert included == []
    assert header.isascii() and "\x00" not in header and "??" not in header
    for line in header.splitlines():  # no input-made directive: every '#' line is one the exporter writes
        assert not line.startswith("#") or re.match(r"#(ifndef|define|endif|ifdef|include \"arm_math.h\"|else)\b", line)


@needs_cc
@pytest.mark.parametrize("name", HOSTILE)
def test_hostile_names_do_not_reach_c(name, tmp_path):
    """Item 1: input text goes into comments only through the allow-list escape; the header compiles with
    -std=c99 -Wall -Werror -pedantic, defines exactly its coefficient arrays (nm) and includes nothing (-H)."""
    header = _hostile_header(name, _program())
    syms, pre = _compile_symbols(header, tmp_path)
    _assert_clean(name, header, syms, pre)
    assert len(header) < 20_000  # the 10,000-character name is cut


@needs_cc
@settings(max_examples=25, deadline=None, derandomize=True)
@given(hs.text(min_size=0, max_size=300))
def test_any_text_is_inert(tmp_path_factory, name):
    tmp = tmp_path_factory.mktemp("fuzz")
    header = _hostile_header(name, _program())
    syms, pre = _compile_symbols(header, tmp)
    _assert_clean(name, header, syms, pre)


@needs_cc
def test_cli_with_a_hostile_problem_name(tmp_path):
    """Item 1 through the command: a problem file whose name injects code exports an inert header."""
    src = (Path(st.__file__).parent / "problems").glob("*.toml")
    toml = next(iter(src)).read_text()
    evil = 'name = "x */\\nint injected(void) { return 42; }\\n/* y"'
    toml = re.sub(r"(?m)^name\s*=.*$", lambda _: evil, toml, count=1)
    (tmp_path / "p.toml").write_text(toml)
    out = tmp_path / "evil.h"
    p = subprocess.run([EXE, "export", "--controller", "pd", "--problem", str(tmp_path / "p.toml"), "--format", "c",
                        "--out", str(out)], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    text = out.read_text()
    assert "\nint injected" not in text and text.startswith("/* evil.h: ")
    syms, _ = _compile_symbols(text, tmp_path)
    assert "injected" not in syms and all(s.startswith("EVIL_") for s in syms)


def test_log_comments_cannot_fake_a_header(tmp_path):
    """Item 1, the CSV log: a name with a newline and a fake header line leaves the log readable."""
    name = "x\ntime_s,excitation_hz,tau_k\n1,2,3\n# y"
    log = BenchLog({"time_s": np.arange(5) / 1000.0, "excitation_hz": np.zeros(5), "tau_k": np.ones(5)},
                   {"problem": name, "co\nntroller": "pd"})
    log.to_csv(tmp_path / "l.csv")
    back = read_csv(tmp_path / "l.csv")
    assert sorted(back.columns) == ["excitation_hz", "tau_k", "time_s"] and len(back) == 5
    assert "\n" not in back.meta["problem"] and back.meta["problem"].startswith("x~0Atime_s")


TWO = r"""
#include <stdio.h>
#include "pd_dob.h"
#include "cpid.h"
int main(void) {
    pd_dob_state a; cpid_state b; int k;
    pd_dob_init(&a); cpid_init(&b);
    for (k = 0; k < 3000; ++k) {
        double x = (k % 500) * 0.01, y = 0.3 * x, q = 0.01 * x;
        double ua = pd_dob_step(&a, x, y, q, 0.0), ub = cpid_step(&b, x, y, q, 0.0);
        printf("%.17g %.17g\n", ua, ub);
    }
    return PD_DOB_SAMPLE_HZ == CPID_SAMPLE_HZ ? 0 : 1;
}
"""

ONE = r"""
#include <stdio.h>
#include "ctrl.h"
int main(void) {
    sea_state s; int k;
    sea_init(&s);
    for (k = 0; k < 3000; ++k) {
        double x = (k % 500) * 0.01, y = 0.3 * x, q = 0.01 * x;
        printf("%.17g\n", sea_step(&s, x, y, q, 0.0));
    }
    return 0;
}
"""


def _build_run(tmp: Path, src: str, files: dict[str, str]) -> list[str]:
    for n, t in files.items():
        (tmp / n).write_text(t)
    (tmp / "m.c").write_text(src)
    subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-pedantic", "-O1", "-o", str(tmp / "m"), str(tmp / "m.c")],
                   check=True, capture_output=True, text=True, cwd=tmp)
    return subprocess.run([str(tmp / "m")], check=True, capture_output=True, text=True).stdout.split("\n")


@needs_cc
def test_two_headers_in_one_translation_unit(tmp_path):
    """Item 2: pd-dob and cpid, each with its prefix from its file name, compile, link and run together, and
    each gives what it gives alone."""
    for name, fn in (("pd-dob", "pd_dob.h"), ("cpid", "cpid.h")):
        p = subprocess.run([EXE, "export", "--controller", name, "--format", "c", "--out", str(tmp_path / fn)],
                           capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
    both = [ln.split() for ln in _build_run(tmp_path, TWO, {}) if ln]
    for col, name in enumerate(("pd-dob", "cpid")):
        alone = _build_run(tmp_path, ONE, {"ctrl.h": to_c(_program(name))})
        assert [r[col] for r in both] == [x for x in alone if x]


def test_prefix_is_a_checked_c_identifier(tmp_path):
    for bad in ("1abc", "a-b", "int", "a__b", "x" * 40, "a\nb"):
        p = subprocess.run([EXE, "export", "--controller", "pd", "--format", "c", "--prefix", bad],
                           capture_output=True, text=True)
        assert p.returncode == 2 and "--prefix" in p.stderr and len(p.stderr.strip().splitlines()) == 1
    p = subprocess.run([EXE, "export", "--controller", "pd", "--format", "c", "--prefix", "motor2"],
                       capture_output=True, text=True)
    assert p.returncode == 0 and "#ifndef MOTOR2_H" in p.stdout and "motor2_step(" in p.stdout


def test_header_documents_what_an_engineer_needs():
    """Item 3: standard, rate, units of every argument and of the return value, gains, version, certificate,
    reset, output limit, unused arguments."""
    g = st.analytic_gains("pd-dob", PROB)
    cert = certify_program(_program(), get_controller("pd-dob"), PROB, g, single=False).to_dict()
    h = to_c(_program(), prefix="pd_dob", info=HeaderInfo("pd_dob.h", "9.9", g.as_dict(), cert))
    assert h.startswith("/* pd_dob.h: pd-dob")
    for s in ("C99", "PD_DOB_SAMPLE_HZ = 1000.0 Hz", "tau_d: desired torque, N m", "tau_k: measured spring",
              "q_dot: measured motor velocity, rad/s; not used by pd-dob", "rad/s^2", "returns the motor torque",
              "N m", "sea_tune 9.9", f"KP = {g.inner.KP!r}", "stable (exact Schur) = True", "spectral radius",
              "passive on 0 to 50 Hz (proved) = True", "min Re Z", "pd_dob_reset(", "pd_dob_set_output_limit(",
              "anti-windup"):
        assert s in h, s


SAT = r"""
#include <stdio.h>
#include <math.h>
#include "ctrl.h"
int main(int argc, char **argv) {
    sea_state s; int k, j; double umax = 0, wmax = 0, u = 0;
    double lim = argc > 1 ? 5.0 : 0.0;
    sea_init(&s); sea_set_output_limit(&s, lim);
    for (k = 0; k < 20000; ++k) {   /* 20 s of a 40 N m step against a locked, unmoving output */
        u = sea_step(&s, 40.0, 0.0, 0.0, 0.0);
        if (fabs(u) > umax) umax = fabs(u);
    }
    for (j = 2; j < 6; ++j) if (fabs(s.p0[j]) > wmax) wmax = fabs(s.p0[j]);  /* path d's two leaky integrators */
    for (k = 0; k < 50 && fabs(sea_step(&s, 0.0, 0.0, 0.0, 0.0)) >= 5.0 - 1e-12; ++k) {}
    printf("%.17g %.17g %d\n", umax, wmax, k);
    return 0;
}
"""


@needs_cc
def test_output_limit_and_anti_windup(tmp_path):
    """Item 3: with the limit on the command never exceeds it and cpid's leaky integrators do not wind up (their
    states stay near their start, and the command leaves the limit at once when the step ends); off by default."""
    files = {"ctrl.h": to_c(_program("cpid"))}
    for n, t in files.items():
        (tmp_path / n).write_text(t)
    (tmp_path / "m.c").write_text(SAT)
    subprocess.run([CC, "-std=c99", "-Wall", "-Werror", "-pedantic", "-o", str(tmp_path / "m"), str(tmp_path / "m.c"),
                    "-lm"], check=True, capture_output=True, text=True)
    run = lambda *a: [float(x) for x in subprocess.run([str(tmp_path / "m"), *a], check=True, capture_output=True,  # noqa: E731
                                                       text=True).stdout.split()]
    umax_on, w_on, k_on = run("limit")
    umax_off, w_off, _ = run()
    assert umax_on <= 5.0 and umax_off > 50.0  # the default is no limit
    assert w_on < 1e-2 * w_off  # the integrators held while clamped
    assert k_on <= 20  # out of the limit within 20 ms (the Butterworth's own decay), not after unwinding


def _export(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([EXE, "export", *args], capture_output=True, text=True)


def test_mrac_divergent_adaptation_is_refused(tmp_path):
    """Item 3: Table 3's rho at 1 kHz diverges: exit 1 with the reason and nothing written; --force writes it,
    warning on stderr and in the header."""
    out = tmp_path / "m.h"
    p = _export("--controller", "mrac", "--format", "c", "--out", str(out))
    assert p.returncode == 1 and "diverges" in p.stderr and "--force" in p.stderr and not out.exists()
    p = _export("--controller", "mrac", "--format", "c", "--out", str(out), "--force")
    assert p.returncode == 0 and "WARNING" in p.stderr and "WARNING: exported with --force" in out.read_text()
    (tmp_path / "g.json").write_text(json.dumps({**st.analytic_gains("mrac", PROB).as_dict(), "rho": 1e-4}))
    assert _export("--controller", "mrac", "--format", "c", "--gains", str(tmp_path / "g.json")).returncode == 0


def test_float32_rounding_that_breaks_passivity_is_refused():
    """Item 4: pd-dob's analytic alpha is marginally passive (min Re Z 1.2e-7 N m s/rad, proved in double);
    in float32 the flashed coefficients are proved NOT passive (Re Z < 0 near 2.9 Hz), so --cmsis refuses."""
    g = st.analytic_gains("pd-dob", PROB)
    ctrl = get_controller("pd-dob")
    assert certify_program(_program(), ctrl, PROB, g, single=False).ok
    c32 = certify_program(_program(), ctrl, PROB, g, single=True)
    assert c32.stable and not c32.passive and c32.decided
    p = _export("--controller", "pd-dob", "--format", "c", "--cmsis")
    assert p.returncode == 1 and "float32" in p.stderr and p.stdout == ""


def test_float32_rounding_that_breaks_stability_is_refused(tmp_path):
    """Item 4 at the stability edge: fsfm with K_D scaled until its exact loop is within 1e-13 (relative) of
    losing stability (found by bisection on the exact Schur test). The flashed double coefficients stay stable;
    the float32 ones are proved unstable, and --cmsis refuses with exit 1."""
    ctrl = get_controller("fsfm")
    g0 = st.analytic_gains("fsfm", PROB)
    stable = lambda s: SampledLoop(ctrl, PROB, replace(g0, KD=g0.KD * s)).stable  # noqa: E731
    lo, hi = 1.0, 2.0
    while stable(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > 1e-14 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    g = replace(g0, KD=g0.KD * lo * (1 - 1e-13))
    prog = build_program(ctrl, PROB.plant, g, PROB.implementation)
    c64, c32 = (certify_program(prog, ctrl, PROB, g, single=s) for s in (False, True))
    assert c64.stable and c64.spectral_radius > 1 - 1e-9
    assert not c32.stable and not c32.ok and c32.spectral_radius > 1
    (tmp_path / "g.json").write_text(json.dumps(g.as_dict()))
    p = _export("--controller", "fsfm", "--format", "c", "--cmsis", "--gains", str(tmp_path / "g.json"))
    assert p.returncode == 1 and "float32" in p.stderr and "unstable" in p.stderr


def test_gains_file_checks(tmp_path):
    """Item 12: another controller's solve result (exit 2 naming both), a not_certified one (exit 1 unless
    --force), out-of-range values (exit 2 naming the key)."""
    def run(doc, *extra, controller="pd-dob"):
        (tmp_path / "g.json").write_text(doc if isinstance(doc, str) else json.dumps(doc))
        return _export("--controller", controller, "--format", "json", "--gains", str(tmp_path / "g.json"), *extra)

    good = st.analytic_gains("pd-dob", PROB).as_dict()
    p = run({"name": "cpid", "status": "optimal", "gains": good})
    assert p.returncode == 2 and "cpid" in p.stderr and "pd-dob" in p.stderr
    p = run({"name": "pd-dob", "status": "not_certified", "gains": good})
    assert p.returncode == 1 and "not_certified" in p.stderr
    p = run({"name": "pd-dob", "status": "not_certified", "gains": good}, "--force")
    assert p.returncode == 0 and "WARNING" in p.stderr and "not_certified" in "".join(json.loads(p.stdout)["warnings"])
    for key, val in (("filter_hz", 600.0), ("KP", 1e300), ("KD", "NaN"), ("KP", "1" * 5000)):
        doc = json.dumps({**good, key: 0}).replace('"' + key + '": 0', f'"{key}": {val}')
        p = run(doc)
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1, (key, p.stderr)
        assert (key in p.stderr) or (len(str(val)) == 5000 and "JSON" in p.stderr), (key, p.stderr)
