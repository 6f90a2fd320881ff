#!/usr/bin/env python3
"""Audit harness: hostile and careless invocations of every ``sea-tune`` command, each run classified.

Every case is a command line plus the input files it needs, created in a fresh
folder under one temporary directory (removed at the end unless ``--keep``);
the command runs with that folder as its working directory, so every output it
writes lands there. Nothing touches the network (the one scheduler address is
an unused loopback port). At most ``--jobs`` (default 2) cases run at once; the
signal-latency cases and the ones that start process pools run alone
afterwards.

A run is ``clean`` when

* its exit code is 0, 1, 2, 130 or 143 (a death by a signal is not);
* stderr has no ``Traceback``; exit 2 prints exactly one line on stderr and an
  interrupt at most one;
* under ``--json``, stdout is exactly one JSON object;
* no temporary file is left in its folder, and an exit 2, 130 or 143 leaves no
  new file at all ("writes no file");
* it ends within its timeout (60 s; a few cases whose command takes about a
  second have 20 s) and starts no more than a handful of processes;
* the case's own check passes where it has one (the README's refusals:
  devices, folders, trailing slashes and empty paths as outputs, an output that
  is its own input, a firmware header that stays a header, a log whose comments
  stay comments, the latency of SIGINT and SIGTERM);

and a ``defect`` otherwise, with every reason. A run is also ``suspect
nonsense`` when it exits 0 with a non-finite or absurd figure in its JSON
(NaN or Infinity, |Z| or |H| above 1e6, a velocity above 1e3 rad/s, a dB figure
above 400, any number above 1e15).

Usage::

    . /work/venv/bin/activate
    python benchmarks/audit.py --json benchmarks/audit.json     # about 10 minutes on 2 cores
    python benchmarks/audit.py --list                           # the cases, without running them
    python benchmarks/audit.py --only 'signal|hostile'          # a subset (regular expression on the case id)

The exit code is 0 when no run is a defect, 1 otherwise.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
DEFAULT_TIMEOUT_S = 60.0
SHORT_TIMEOUT_S = 20.0  # cases whose command takes about a second when it behaves (FIFO outputs, pools that must refuse)
MAX_PROCS = 24  # processes in one run's session (a 2-core machine: a pool of 200 is a defect)
MAX_RSS_BYTES = 6 * 2**30
BUDGET_S = 19 * 60  # no new case starts after this (the whole audit must stay under 20 minutes)
SLACK_S = 1.5  # latency allowance for a loaded, shared machine
OK_CODES = {0, 1, 2, 130, 143}


# --------------------------------------------------------------------------- inputs

@dataclass(frozen=True)
class Special:
    """A non-regular input: ``fifo``, ``dir``, ``rodir`` (read-only folder), ``symlink`` (to ``arg``),
    ``chardev`` (a character device like /dev/null, made inside the case folder), ``copy`` (of a setup artifact)."""

    kind: str
    arg: str = ""


FIFO, DIR, RODIR, NULLDEV = Special("fifo"), Special("dir"), Special("rodir"), Special("chardev")


def copy(artifact: str) -> Special:
    return Special("copy", artifact)


def link(target: str) -> Special:
    return Special("symlink", target)


@dataclass
class Case:
    id: str
    group: str
    argv: list[str]  # after "sea-tune"
    files: dict[str, bytes | str | Special] = field(default_factory=dict)
    note: str = ""  # what the input is, in words
    timeout: float = DEFAULT_TIMEOUT_S
    expect_rc: set[int] | None = None  # the README's promised outcome, where it states one
    expect_why: str = ""
    check: Callable[[Path, dict], str | None] | None = None  # a case-specific check of the run
    env: dict[str, str] | None = None
    stdout_closed: bool = False  # stdout is a pipe whose reader has gone
    sig: tuple[int, float] | None = None  # (signal, seconds after start)
    promise_s: float = 0.5
    alone: bool = False  # run with no other case beside it (signals, process pools)
    then: list[Case] = field(default_factory=list)  # follow-up runs in the same folder


# --------------------------------------------------------------------------- problem files

BASE: list[tuple[str | None, str, str]] = [
    (None, "name", '"audit"'),
    ("plant", "inertia", "0.9581"), ("plant", "damping", "1.9162"), ("plant", "stiffness", "1535.0"),
    ("sensors", "torque", "0.0262"), ("sensors", "motor_velocity", "0.0018"), ("sensors", "output_acceleration", "0.2107"),
    ("target", "bandwidth_hz", "30.0"), ("target", "damping_ratio", "0.7"), ("target", "damping_ratio_pd", "1.0"),
    ("dob", "filter_hz", "10.0"), ("af", "filter_hz", "20.0"),
    ("implementation", "sample_hz", "1000.0"), ("implementation", "delay_samples", "1"),
    ("implementation", "torque_derivative_filter_hz", "160.0"), ("implementation", "integrator_leak", "0.999"),
    ("cpid", "KPo", "1.0"), ("cpid", "KIo", "0.5"), ("cpid", "KDo", "0.015"), ("cpid", "KPi", "6.0"), ("cpid", "KIi", "3.0"),
]
DROP = object()


def toml(over: dict[tuple[str | None, str], Any] | None = None, extra: str = "") -> str:
    """The default problem as TOML, with ``over[(table, key)] = raw TOML value`` (DROP removes the key;
    a key not in the base is added to its table, a new table made for it)."""
    over = dict(over or {})
    tables: dict[str | None, list[tuple[str, str]]] = {}
    for t, k, v in BASE:
        tables.setdefault(t, [])
        v2 = over.pop((t, k), v)
        if v2 is not DROP:
            tables[t].append((k, v2))
    for (t, k), v in over.items():
        if v is not DROP:
            tables.setdefault(t, []).append((k, v))
    out = [f"{k} = {v}" for k, v in tables.pop(None, [])]
    for t, kv in tables.items():
        out.append(f"\n[{t}]")
        out += [f"{k} = {v}" for k, v in kv]
    return "\n".join(out) + "\n" + extra


def synthetic_log(kind: str = "torque", freqs=(5.0, 10.0, 20.0), seconds: float = 2.0, pause: float = 0.3,
                  fs: float = 1000.0, tau_k_scale: float = 0.9, override: dict[str, str] | None = None,
                  header_comment: str = "# format: sea_tune bench log 1\n# torque_limit: 100.0\n",
                  columns: tuple[str, ...] = ("time_s", "excitation_hz", "tau_d", "tau_k", "theta_dot", "tau_m")) -> str:
    """A small stepped-sine CSV log (3 sines of ``seconds`` with pauses), as a rig would write it.
    ``override[column] = text`` puts that text in every data row of the column."""
    rows, t, n = [], 0.0, 0
    for f in freqs:
        for phase in ("pause", "sine", "pause2"):
            dur = pause if phase != "sine" else seconds
            for _ in range(int(round(dur * fs))):
                t = n / fs
                on = phase == "sine"
                s = math.sin(2 * math.pi * f * t) if on else 0.0
                c = math.cos(2 * math.pi * f * t) if on else 0.0
                vals = {"time_s": repr(t), "excitation_hz": repr(f if on else 0.0), "tau_d": repr(s),
                        "tau_k": repr(tau_k_scale * s), "theta_dot": repr(-0.2 * c), "tau_m": repr(2 * s)}
                if override:
                    vals.update(override)
                rows.append(",".join(vals.get(col, "0") for col in columns))
                n += 1
    return header_comment + ",".join(columns) + "\n" + "\n".join(rows) + "\n"


def deep_toml(n: int = 10_000) -> str:
    return toml() + "\n[extra]\ndeep = " + "[" * n + "1" + "]" * n + "\n"


def deep_json(n: int = 10_000) -> str:
    return "[" * n + "]" * n


BIG_INT = "9" * 5000


# --------------------------------------------------------------------------- running

def _session_procs(sid: int) -> list[tuple[int, int]]:
    """(pid, rss bytes) of every process in session ``sid``."""
    out = []
    page = os.sysconf("SC_PAGE_SIZE")
    for name in os.listdir("/proc"):
        if not name.isdigit():
            continue
        try:
            with open(f"/proc/{name}/stat", "rb") as fh:
                rest = fh.read().rsplit(b")", 1)[1].split()
        except OSError:
            continue
        if int(rest[3]) == sid and rest[0] != b"Z":  # zombies have ended
            out.append((int(name), int(rest[21]) * page))
    return out


def _kill_session(sid: int) -> int:
    procs = _session_procs(sid)
    for pid, _ in procs:
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return len(procs)


def _child_setup() -> None:  # pragma: no cover - runs in the child
    for s in (signal.SIGINT, signal.SIGTERM, signal.SIGPIPE):
        signal.signal(s, signal.SIG_DFL)


def _snapshot(folder: Path) -> dict[str, tuple[int, float]]:
    snap = {}
    for root, dirs, files in os.walk(folder):
        for f in files + [d for d in dirs if os.path.islink(os.path.join(root, d))]:
            p = os.path.join(root, f)
            try:
                st = os.lstat(p)
            except OSError:
                continue
            snap[os.path.relpath(p, folder)] = (st.st_size, st.st_mtime_ns)
    return snap


TEMP_RE = re.compile(r"(^\..*\.tmp$)|(\.tmp$)|(^tmp)|(\.part$)|(~$)")


def make_inputs(folder: Path, files: dict[str, bytes | str | Special], artifacts: Path) -> None:
    for name, content in files.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, Special):
            if content.kind in ("fifo", "fifo-feed"):
                os.mkfifo(p)
            elif content.kind == "dir":
                p.mkdir(exist_ok=True)
            elif content.kind == "rodir":
                p.mkdir(exist_ok=True)
                if os.geteuid() == 0 and shutil.which("chattr") and subprocess.run(
                        ["chattr", "+i", str(p)], capture_output=True).returncode == 0:
                    pass  # immutable: read-only even for root
                else:
                    p.chmod(0o555)
            elif content.kind == "symlink":
                os.symlink(content.arg, p)
            elif content.kind == "chardev":
                os.mknod(p, stat.S_IFCHR | 0o666, os.makedev(1, 3))  # /dev/null's numbers, inside the case folder
            elif content.kind == "copy":
                shutil.copyfile(artifacts / content.arg, p)
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content, encoding="utf-8", errors="surrogatepass")


def unlock(folder: Path) -> None:
    """Undo the read-only folders so that the tree can be removed."""
    for root, dirs, _ in os.walk(folder):
        for d in dirs:
            p = os.path.join(root, d)
            if not os.path.islink(p):
                subprocess.run(["chattr", "-i", p], capture_output=True) if shutil.which("chattr") else None
                try:
                    os.chmod(p, 0o755)
                except OSError:
                    pass


def _reader(stream, sink: list[bytes], cap: int = 32 * 2**20) -> None:
    total = 0
    for chunk in iter(lambda: stream.read(65536), b""):
        if total < cap:
            sink.append(chunk[: cap - total])
        total += len(chunk)
    stream.close()


def _feed(path: Path, data: bytes, proc: subprocess.Popen) -> None:
    """Write ``data`` into the FIFO ``path`` once the command opens it for reading."""
    while proc.poll() is None:
        try:
            fd = os.open(path, os.O_WRONLY | os.O_NONBLOCK)
        except OSError:  # ENXIO: no reader yet
            time.sleep(0.02)
            continue
        try:
            os.set_blocking(fd, True)
            os.write(fd, data)
        except OSError:
            pass
        finally:
            os.close(fd)
        return


def execute(exe: str, case: Case, folder: Path, env: dict[str, str]) -> dict:
    """Run one command line in ``folder``; return the raw facts of the run."""
    argv = [exe] + case.argv
    before = _snapshot(folder)
    guarded = {name: (folder / name).read_bytes() for name, c in case.files.items()
               if not isinstance(c, Special) and (folder / name).is_file()}
    e = dict(env)
    e.update(case.env or {})
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, cwd=folder, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=e, start_new_session=True, preexec_fn=_child_setup)
    out: list[bytes] = []
    err: list[bytes] = []
    if case.stdout_closed:
        proc.stdout.close()
        threads = []
    else:
        threads = [threading.Thread(target=_reader, args=(proc.stdout, out), daemon=True)]
    threads.append(threading.Thread(target=_reader, args=(proc.stderr, err), daemon=True))
    for name, c in case.files.items():
        if isinstance(c, Special) and c.kind == "fifo-feed":  # a writer, as a shell's <(cmd) would be
            threads.append(threading.Thread(target=_feed, args=(folder / name, c.arg.encode(), proc), daemon=True))
    for th in threads:
        th.start()
    timed_out = watchdog = None
    t_sig = None
    peak_procs = 1
    last_scan = 0.0
    while proc.poll() is None:
        now = time.monotonic() - t0
        if case.sig and t_sig is None and now >= case.sig[1]:
            try:
                proc.send_signal(case.sig[0])
                t_sig = time.monotonic() - t0
            except OSError:
                pass
        if now - last_scan > 0.2:
            last_scan = now
            procs = _session_procs(proc.pid)
            peak_procs = max(peak_procs, len(procs))
            rss = sum(r for _, r in procs)
            if len(procs) > MAX_PROCS or rss > MAX_RSS_BYTES:
                watchdog = (f"resource guard: {len(procs)} processes, {rss / 2**30:.1f} GB resident after {now:.1f} s "
                            f"(limits {MAX_PROCS} processes, {MAX_RSS_BYTES / 2**30:.0f} GB); killed")
                _kill_session(proc.pid)
                break
        if now > case.timeout:
            timed_out = f"timeout: still running after {case.timeout:.0f} s; killed"
            _kill_session(proc.pid)
            break
        time.sleep(0.01 if case.sig else 0.05)
    rc = proc.wait()
    t_end = time.monotonic() - t0
    for th in threads:
        th.join(timeout=5)
    leftover = []
    deadline = time.monotonic() + 1.0
    while True:
        left = [p for p, _ in _session_procs(proc.pid) if p != proc.pid]
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    if left:
        leftover = [] if (timed_out or watchdog) else left  # after our own kill, stragglers are no finding
        _kill_session(proc.pid)
    after = _snapshot(folder)
    changed_inputs = [n for n, data in guarded.items()
                      if not (folder / n).is_file() or (folder / n).read_bytes() != data]
    return {
        "rc": rc, "wall_s": round(t_end, 3), "stdout": b"".join(out), "stderr": b"".join(err),
        "timed_out": timed_out, "watchdog": watchdog, "peak_procs": peak_procs,
        "signal_at_s": None if t_sig is None else round(t_sig, 3),
        "exit_after_signal_s": None if t_sig is None else round(t_end - t_sig, 3),
        "new_files": sorted(set(after) - set(before)),
        "changed_files": sorted(n for n in set(after) & set(before) if after[n] != before[n]),
        "changed_inputs": changed_inputs, "leftover_procs": leftover,
    }


# --------------------------------------------------------------------------- classification

def _json_object(text: str) -> tuple[Any, str | None, list[str]]:
    """(object, problem, non-finite tokens) of a --json stdout."""
    bad: list[str] = []
    dec = json.JSONDecoder(parse_constant=lambda c: bad.append(c) or float(c.replace("Infinity", "inf")))
    s = text.strip()
    if not s:
        return None, "stdout is empty, not one JSON object", bad
    try:
        obj, end = dec.raw_decode(s)
    except (json.JSONDecodeError, RecursionError) as exc:
        return None, f"stdout is not JSON ({exc}): {s[:120]!r}", bad
    if not isinstance(obj, dict):
        return obj, f"stdout is a JSON {type(obj).__name__}, not an object", bad
    if s[end:].strip():
        return obj, f"stdout has more after the first JSON object: {s[end:end + 80].strip()!r}", bad
    return obj, None, bad


def _absurd(obj: Any, path: str = "") -> list[str]:
    found: list[str] = []

    def walk(o: Any, p: str) -> None:
        if len(found) >= 5:
            return
        if isinstance(o, dict):
            for k, v in o.items():
                walk(v, f"{p}.{k}")
        elif isinstance(o, list):
            for i, v in enumerate(o[:100000]):
                walk(v, f"{p}[{i}]")
        elif isinstance(o, float | int) and not isinstance(o, bool):
            x = float(o)
            key = p.rsplit(".", 1)[-1].split("[")[0].lower()
            if not math.isfinite(x):
                found.append(f"{p} = {o}")
            elif "magnitude" in key and abs(x) > 1e6:
                found.append(f"{p} = {o:g} (|H| or |Z| > 1e6)")
            elif "velocity" in key and abs(x) > 1e3:
                found.append(f"{p} = {o:g} (velocity > 1e3 rad/s)")
            elif key.endswith("_db") and abs(x) > 400:
                found.append(f"{p} = {o:g} (dB figure beyond 400)")
            elif abs(x) > 1e15 and not any(w in p.lower() for w in ("count", "seed", "time", "iter")):
                found.append(f"{p} = {o:g} (> 1e15)")

    walk(obj, path)
    return found


def classify(case: Case, r: dict) -> dict:
    reasons: list[str] = []
    suspects: list[str] = []
    rc = r["rc"]
    stderr = r["stderr"].decode("utf-8", "replace")
    stdout = r["stdout"].decode("utf-8", "replace")
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    if r["timed_out"]:
        reasons.append(r["timed_out"])
    if r["watchdog"]:
        reasons.append(r["watchdog"])
    if not (r["timed_out"] or r["watchdog"]):
        if rc < 0:
            reasons.append(f"died by {signal.Signals(-rc).name} (no exit code of its own, returncode {rc})")
        elif rc not in OK_CODES:
            reasons.append(f"exit code {rc}")
    if "Traceback" in stderr:
        tail = [ln for ln in lines if ln and not ln.startswith(" ")]
        reasons.append(f"traceback on stderr: {tail[-1][:200] if tail else '?'}")
    if rc == 2 and len(lines) != 1 and "Traceback" not in stderr:
        why = " (argparse's usage block before the error line)" if lines and lines[0].startswith("usage:") else ""
        reasons.append(f"exit 2 with {len(lines)} lines on stderr{why}")
    if rc in (130, 143) and len(lines) > 1:
        reasons.append(f"interrupt with {len(lines)} lines on stderr: {' | '.join(lines)[:300]}")
    obj = None
    if "--json" in case.argv and not case.stdout_closed and not (r["timed_out"] or r["watchdog"]) and rc >= 0:
        obj, problem, bad = _json_object(stdout)
        if problem:
            reasons.append(f"--json: {problem}")
        if bad and rc == 0:
            suspects.append(f"non-standard JSON token(s) {sorted(set(bad))}")
        if rc == 0 and obj is not None:
            suspects += _absurd(obj)
    temps = [f for f in r["new_files"] if TEMP_RE.search(os.path.basename(f))]
    if temps:
        reasons.append(f"temporary file(s) left behind: {temps[:5]}")
    if rc in (2, 130, 143):
        written = [f for f in r["new_files"] if f not in temps]
        if written:
            reasons.append(f"exit {rc} but wrote {written[:5]}")
    if r["changed_inputs"]:
        reasons.append(f"an input file was modified: {r['changed_inputs']}")
    if r["leftover_procs"]:
        reasons.append(f"{len(r['leftover_procs'])} process(es) still running 1 s after exit; killed")
    if (case.expect_rc is not None and rc not in case.expect_rc and not (r["timed_out"] or r["watchdog"])
            and "Traceback" not in stderr and rc in OK_CODES):
        reasons.append(f"exit {rc}, expected {'/'.join(map(str, sorted(case.expect_rc)))}"
                       + (f" ({case.expect_why})" if case.expect_why else ""))
    if case.sig:
        signame = signal.Signals(case.sig[0]).name
        if r["signal_at_s"] is None:
            pass  # ended before the signal: nothing to measure
        else:
            lat = r["exit_after_signal_s"]
            limit = case.promise_s + SLACK_S
            if lat is not None and lat > limit and not r["timed_out"]:
                reasons.append(f"exit {lat:.2f} s after {signame}, beyond the promised {case.promise_s} s + {SLACK_S} s slack")
            want = 128 + case.sig[0]
            if rc != want and not r["timed_out"] and rc in OK_CODES:
                reasons.append(f"exit {rc} after {signame} at {r['signal_at_s']:.2f} s, expected {want}")
    if case.check is not None and not (r["timed_out"] or r["watchdog"]):
        try:
            msg = case.check(r["folder"], {**r, "stdout_text": stdout, "stderr_text": stderr, "obj": obj})
        except Exception as exc:  # a check must not stop the audit
            msg = f"check failed to run: {exc!r}"
        if msg:
            reasons.append(msg)
    verdict = "defect" if reasons else "clean"
    return {"verdict": verdict, "reasons": reasons, "suspect": suspects}


# --------------------------------------------------------------------------- the cases

def short(arg: str, n: int = 80) -> str:
    return arg if len(arg) <= n else f"{arg[:30]}...<{len(arg)} chars>...{arg[-12:]}"


def cmdline(argv: list[str]) -> str:
    return "sea-tune " + " ".join(shlex.quote(short(a)) for a in argv)


def describe_files(files: dict) -> dict[str, str]:
    out = {}
    for name, c in files.items():
        if isinstance(c, Special):
            out[short(name)] = f"<{c.kind}{(' ' + c.arg) if c.arg else ''}>"
        else:
            b = c if isinstance(c, bytes) else c.encode("utf-8", "surrogatepass")
            out[short(name)] = (f"{len(b)} bytes: " + repr(b[:160])[2:-1]) if len(b) > 160 else repr(b)[2:-1]
    return out


CHEAP = {  # a cheap run of each command on a problem file p.toml (about 1 s each when the file is accepted)
    "analyze": ["analyze", "--controller", "pd", "pd-dob", "--json", "--problem", "p.toml"],
    "solve": ["solve", "--controller", "pd", "--ideal", "--json", "--problem", "p.toml"],
    "pareto": ["pareto", "--controller", "pd-dob", "--ideal", "--points", "2", "--json", "--problem", "p.toml"],
    "robust": ["robust", "--controller", "pd", "--samples", "1", "--json", "--problem", "p.toml"],
    "simulate": ["simulate", "impact", "--controller", "pd", "--json", "--problem", "p.toml"],
    "identify": ["identify", "--log", "log.csv", "--kind", "torque", "--json", "--problem", "p.toml"],
    "export": ["export", "--controller", "pd", "--format", "json", "--problem", "p.toml"],
}
COMMANDS = list(CHEAP)
LOG = synthetic_log()


def with_problem(cmd: str, text: str | bytes | Special, note: str, cid: str, group: str, **kw) -> Case:
    files: dict[str, Any] = {"p.toml": text}
    if cmd == "identify":
        files["log.csv"] = LOG
    return Case(cid, group, list(CHEAP[cmd]), files, note, **kw)


def c_header_check(name: str) -> Callable[[Path, dict], str | None]:
    """The exported header: no injected code outside comments, compiles as C99, includes nothing."""

    def check(folder: Path, r: dict) -> str | None:
        p = folder / name
        if r["rc"] != 0 or not p.is_file():
            return None
        text = p.read_text("utf-8", "replace")
        code = re.sub(r"/\*.*?\*/", " ", text, flags=re.S)
        code = re.sub(r"//[^\n]*", " ", code)
        if re.search(r"\bf\s*\(\s*void\s*\)|return 1;|injected|/etc/hostname", code):
            return "header: input text outside a comment (injected code)"
        if "\x00" in text:
            return "header: contains a NUL byte"
        includes = re.findall(r"^\s*#\s*include\s*(\S+)", code, flags=re.M)
        cmsis = any("arm_math.h" in i for i in includes)
        others = [i for i in includes if "arm_math.h" not in i and not re.fullmatch(r"<[a-z0-9_]+\.h>", i)]
        if others:
            return f"header: includes {others}"
        if shutil.which("cc") and not cmsis:  # a CMSIS header needs arm_math.h, which is not here
            cc = subprocess.run(["cc", "-std=c99", "-fsyntax-only", "-Wall", "-x", "c", str(p)],
                                capture_output=True, text=True, cwd=folder, timeout=60)
            if cc.returncode != 0:
                return f"header does not compile as C99: {cc.stderr.strip().splitlines()[0][:200] if cc.stderr.strip() else ''}"
        return None

    return check


def csv_comment_check(name: str) -> Callable[[Path, dict], str | None]:
    """The simulate --log CSV: every line before the header is a comment, the header is the column list."""

    def check(folder: Path, r: dict) -> str | None:
        p = folder / name
        if r["rc"] not in (0, 1) or not p.is_file():
            return None
        with open(p, "rb") as fh:
            for i, raw in enumerate(fh):
                line = raw.decode("utf-8", "replace")
                if line.startswith("#"):
                    if "\x00" in line:
                        return f"log line {i + 1}: a comment with a NUL byte"
                    continue
                if not line.startswith("time_s,"):
                    return f"log line {i + 1}: not a comment and not the header: {line[:80]!r}"
                return None
        return "log: no header line"

    return check


def unchanged(name: str, what: str) -> Callable[[Path, dict], str | None]:
    def check(folder: Path, r: dict) -> str | None:
        p = folder / name
        if os.path.islink(p) or not p.exists():
            return f"{what} {name} was removed or replaced"
        return None
    return check


def still_chardev(name: str) -> Callable[[Path, dict], str | None]:
    def check(folder: Path, r: dict) -> str | None:
        st = os.lstat(folder / name)
        return None if stat.S_ISCHR(st.st_mode) else f"the device {name} was replaced by a regular file"
    return check


def no_file(name: str) -> Callable[[Path, dict], str | None]:
    def check(folder: Path, r: dict) -> str | None:
        return f"wrote {name!r}" if (folder / name).exists() and r["rc"] != 0 else None
    return check


def build_cases() -> list[Case]:
    cases: list[Case] = []
    add = cases.append
    vals = ["1e308", "-1", "0", "nan", "inf"]

    # ---- 1. malformed problem files through every command
    bad_problems: list[tuple[str, Any, str]] = [
        ("syntax", "[plant\ninertia = 1\n", "TOML syntax error (unclosed table header)"),
        ("syntax2", toml() + "inertia = = 3\n", "TOML syntax error (double '=')"),
        ("dupkey", toml(extra="\n[plant]\ninertia = 2.0\n"), "a table defined twice"),
        ("type", toml({("plant", "inertia"): '"heavy"'}), "[plant] inertia = \"heavy\" (a string)"),
        ("type-list", toml({("plant", "stiffness"): "[1535.0]"}), "[plant] stiffness = [1535.0]"),
        ("type-bool", toml({("sensors", "torque"): "true"}), "[sensors] torque = true"),
        ("name-int", toml({(None, "name"): "5"}), "name = 5 (not a string)"),
        ("unknown-key", toml({("plant", "mass"): "3.0"}), "unknown key [plant] mass"),
        ("unknown-table", toml(extra="\n[plantt]\ninertia = 1.0\n"), "unknown table [plantt]"),
        ("missing-key", toml({("plant", "inertia"): DROP}), "[plant] without inertia"),
        ("missing-table", toml({("plant", k): DROP for k in ("inertia", "damping", "stiffness")}), "no [plant] table"),
        ("deep", deep_toml(), "an array nested 10,000 levels deep"),
        ("deep-inline", toml() + "\n[extra]\nd = " + "{a = " * 10000 + "1" + "}" * 10000 + "\n",
         "an inline table nested 10,000 levels deep"),
        ("bigint", toml({("plant", "stiffness"): BIG_INT}), "[plant] stiffness = a 5,000-digit integer"),
        ("bigint-delay", toml({("implementation", "delay_samples"): BIG_INT}),
         "[implementation] delay_samples = a 5,000-digit integer"),
        ("2mb-comment", toml() + ("# " + "x" * 98 + "\n") * 21000, "a valid file padded to 2.1 MB with comments"),
        ("2mb-garbage", "x" * (2 * 2**20 + 7), "2 MB of 'x', no newline"),
        ("empty", "", "an empty file"),
        ("devzero", None, "/dev/zero as the problem file"),
        ("dir", DIR, "a directory as the problem file"),
        ("latin1", toml({(None, "name"): '"caf\xe9"'}).encode("latin-1"), "name in Latin-1 bytes (not UTF-8)"),
        ("binary", bytes(range(256)) * 8, "2 KB of binary bytes"),
        ("bom", "\ufeff" + toml(), "a UTF-8 BOM before a valid file (accepted)"),
        ("utf16", toml().encode("utf-16"), "the valid file in UTF-16"),
        ("missing-file", None, "a file that does not exist"),
        ("fifo", Special("fifo-feed", toml()), "a FIFO that the harness feeds a valid problem (as --problem <(cmd) does)"),
    ]
    for tag, content, note in bad_problems:
        for cmd in COMMANDS:
            kw: dict[str, Any] = {}
            if content is None:
                c = with_problem(cmd, "", note, f"problem-{tag}-{cmd}", "malformed problem file", **kw)
                c.files.pop("p.toml")
                arg = "/dev/zero" if tag == "devzero" else "missing.toml"
                c.argv = [arg if a == "p.toml" else a for a in c.argv]
            else:
                c = with_problem(cmd, content, note, f"problem-{tag}-{cmd}", "malformed problem file", **kw)
            if tag not in ("bom", "2mb-comment", "fifo"):
                c.expect_rc, c.expect_why = {2}, "a bad problem file is a user error"
            add(c)

    # ---- 2. non-finite, non-positive and absurd values in every table, each command in turn
    keys = [(t, k) for t, k, _ in BASE if t not in (None,)]
    i = 0
    for t, k in keys:
        for v in vals:
            cmd = COMMANDS[i % len(COMMANDS)]
            if t == "implementation" and cmd == "solve":
                cmd = "analyze"  # solve's cheap run is --ideal, which ignores [implementation]
            i += 1
            ok_zero = (t, k) in (("implementation", "delay_samples"), ("cpid", "KDo"))
            c = with_problem(cmd, toml({(t, k): v}), f"[{t}] {k} = {v}", f"value-{t}.{k}={v}-{cmd}", f"value in [{t}]")
            if not (v == "0" and ok_zero):
                c.expect_rc, c.expect_why = {2}, "outside LIMITS"
            add(c)

    tune_keys = ["bandwidth_hz", "resonance_peak_db", "noise_rms_max", "passivity_margin", "tracking_error_max",
                 "multistart", "seed", "delay_margin_ms", "grid_per_decade", "max_cuts", "noise_weight",
                 "bandwidth_rtol", "noise_asd_max", "bounds", "damping_ratio"]
    for j, k in enumerate(tune_keys):
        for v in vals:
            raw = {"noise_asd_max": f"{{ torque = {v} }}", "bounds": f"{{ KP = [{v}, 10.0] }}"}.get(k, v)
            cmd = "solve" if (j + vals.index(v)) % 3 else "analyze"
            c = with_problem(cmd, toml({("tune", k): raw}), f"[tune] {k} = {raw}", f"value-tune.{k}={v}-{cmd}", "value in [tune]")
            if v in ("1e308", "nan", "inf"):
                c.expect_rc, c.expect_why = {2}, "non-finite or beyond LIMITS"
            add(c)

    bench_keys = ["substeps", "seed", "torque_limit", "coulomb", "stiction", "stribeck_velocity", "cogging",
                  "cogging_cycles", "deflection_counts", "motor_counts", "load_inertia", "load_damping",
                  "contact_stiffness", "contact_damping", "viscous", "friction_smoothing", "end_stops", "noise"]
    bench_cmds = ["simulate", "analyze", "export", "robust", "simulate", "identify", "solve", "pareto"]
    m = 0
    for k in bench_keys:
        for v in vals:
            raw = f"[{v}, 1.0]" if k == "end_stops" else v
            cmd = bench_cmds[m % len(bench_cmds)]
            m += 1
            c = with_problem(cmd, toml({("bench", k): raw}), f"[bench] {k} = {raw}", f"value-bench.{k}={v}-{cmd}", "value in [bench]")
            if v in ("1e308", "nan") or (v == "inf" and k != "torque_limit"):
                c.expect_rc, c.expect_why = {2}, "non-finite or beyond LIMITS (README: every command checks [bench])"
            add(c)
    # [bench] values that pass the limits but make a nonsense run
    for k, v in (("cogging", "1e6"), ("coulomb", "1e6"), ("torque_limit", "inf"), ("contact_stiffness", "1e9"),
                 ("load_inertia", "1e-9"), ("deflection_counts", "1")):
        for exp in ("impact", "impedance-id"):
            add(Case(f"bench-extreme-{k}={v}-{exp}", "value in [bench]",
                     ["simulate", exp, "--controller", "pd", "--json", "--problem", "p.toml"],
                     {"p.toml": toml({("bench", k): v})}, f"[bench] {k} = {v} (inside the limits)"))

    # ---- 3. huge sizes
    sizes = [
        (["pareto", "--controller", "pd", "--ideal", "--points", "1e9", "--json"], "--points 1e9 (not an int)"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "1000000000", "--json"], "--points 10^9"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "1", "--json"], "--points 1"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "-5", "--json"], "--points -5"),
        (["robust", "--controller", "pd", "--samples", "1e9", "--json"], "--samples 1e9 (not an int)"),
        (["robust", "--controller", "pd", "--samples", "1000000000", "--json"], "--samples 10^9"),
        (["robust", "--controller", "pd", "--samples", "-1", "--json"], "--samples -1"),
        (["robust", "--controller", "pd", "--error-pct", "1e308", "--samples", "1", "--json"], "--error-pct 1e308"),
        (["robust", "--controller", "pd", "--error-pct", "nan", "--samples", "1", "--json"], "--error-pct nan"),
        (["robust", "--controller", "pd", "--error-pct", "-10", "--samples", "1", "--json"], "--error-pct -10"),
        (["robust", "--controller", "pd", "--error-pct", "100", "--samples", "1", "--json"], "--error-pct 100 (zero inertia corner)"),
        (["robust", "--controller", "pd", "--error-pct", "inf", "--samples", "1", "--json"], "--error-pct inf"),
        (["analyze", "--controller", "pd", "--json", "--response", "1e9"], "--response 1e9 (not an int)"),
        (["analyze", "--controller", "pd", "--json", "--response", "1000000000"], "--response 10^9"),
        (["analyze", "--controller", "pd", "--json", "--response", "0"], "--response 0"),
        (["analyze", "--controller", "pd", "--json", "--response", "-3"], "--response -3"),
        (["analyze", "--controller", "pd", "--response", "5"], "--response without --json"),
        (["simulate", "impact", "--controller", "pd", "--json", "--log", "l.csv", "--log-every", "0"], "--log-every 0"),
        (["simulate", "impact", "--controller", "pd", "--json", "--log", "l.csv", "--log-every", "-1"], "--log-every -1"),
        (["simulate", "impact", "--controller", "pd", "--json", "--log", "l.csv", "--log-every", "1000000000000"], "--log-every 10^12"),
        (["simulate", "impact", "--controller", "pd", "--json", "--seed", "-1"], "--seed -1"),
        (["simulate", "impact", "--controller", "pd", "--json", "--seed", BIG_INT], "--seed a 5,000-digit integer"),
        (["solve", "--controller", "pd", "--ideal", "--json", "--seed", BIG_INT], "--seed a 5,000-digit integer"),
        (["robust", "--controller", "pd", "--samples", "1", "--json", "--seed", "-1"], "--seed -1"),
    ]
    for j, (argv, note) in enumerate(sizes):
        bounded = any(w in note for w in ("10^9", "1e9", "-1", "-5", "-3", "--points 1", "--response 0", "nan", "inf", "1e308", "-10"))
        bounded = bounded and "--seed" not in note and "--log-every -1" != note
        add(Case(f"size-{j:02d}-{argv[0]}", "huge or bad size", argv, {}, note,
                 expect_rc={2} if bounded or note == "--log-every -1" else None,
                 expect_why="every user-settable size bounded; a bad value is exit 2" if bounded else ""))
    scen = ", ".join(str(1 + (q % 3)) for q in range(800))
    stiff = ", ".join(f"{-0.5 + q / 800:.5f}" for q in range(800))
    for cmd in ("solve", "analyze", "pareto", "robust"):
        add(with_problem(cmd, toml({("tune", "scenarios"): f"{{ delay_samples = [{scen}], stiffness = [{stiff}] }}"}),
                         "[tune] scenarios with 800 delay values and 800 stiffness values", f"size-scenarios800-{cmd}",
                         "huge or bad size"))
    add(with_problem("solve", toml({("tune", "scenarios"): f"{{ stiffness = [{stiff}] }}"}),
                     "[tune] scenarios with 800 stiffness values", "size-scenarios800-stiffness-solve", "huge or bad size"))
    for v in ("1e9", "1000000000", "1001", "100000"):
        for exp in ("impact", "torque-id"):
            add(Case(f"size-substeps={v}-{exp}", "huge or bad size",
                     ["simulate", exp, "--controller", "pd", "--json", "--problem", "p.toml"],
                     {"p.toml": toml({("bench", "substeps"): v})}, f"[bench] substeps = {v}",
                     expect_rc={2}, expect_why="LIMITS bench_substeps is 1 to 1000"))
    add(with_problem("export", toml({("implementation", "delay_samples"): "100"}), "[implementation] delay_samples = 100 (the limit)",
                     "size-delay100-export", "huge or bad size"))
    add(with_problem("analyze", toml({("implementation", "delay_samples"): "101"}), "[implementation] delay_samples = 101",
                     "size-delay101-analyze", "huge or bad size"))
    add(with_problem("solve", toml({("tune", "multistart"): "1000", ("tune", "grid_per_decade"): "1000"}),
                     "[tune] multistart = 1000, grid_per_decade = 1000 (both at the limit)", "size-multistart1000-solve",
                     "huge or bad size"))
    # process pools: alone, with a process guard
    for j, (argv, note) in enumerate((
        (["pareto", "--controller", "pd", "--ideal", "--points", "2", "--workers", "200", "--json"], "--workers 200"),
        (["robust", "--controller", "pd", "--samples", "2", "--workers", "200", "--json"], "--workers 200"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "2", "--workers", "0", "--json"], "--workers 0"),
        (["robust", "--controller", "pd", "--samples", "2", "--workers", "-3", "--json"], "--workers -3"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "2", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1", "--json"],
         "--workers 2 and --scheduler together"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "2", "--scheduler", "tcp://127.0.0.1:1", "--json"],
         "--scheduler at a closed loopback port"),
        (["robust", "--controller", "pd", "--samples", "2", "--scheduler", "not an address", "--json"], "--scheduler garbage"),
        (["pareto", "--controller", "pd", "--ideal", "--points", "3", "--workers", "2", "--json"], "a good pool run"),
    )):
        add(Case(f"pool-{j}-{argv[0]}-{re.sub('[^a-z0-9]+', '-', note.lower()).strip('-')}",
                 "process pools", argv, {}, note, alone=True,
                 expect_rc=None if j == 7 else {2}, expect_why="" if j == 7 else "a bad pool size or scheduler is a user error"))

    # ---- 4. output paths, through every writer
    long_name = "o" * 295 + ".json"
    writers: list[tuple[str, list[str], str, dict]] = [
        ("solve--out", ["solve", "--controller", "pd", "--ideal", "--json", "--out"], ".json", {}),
        ("pareto--out", ["pareto", "--controller", "pd-dob", "--ideal", "--points", "2", "--json", "--out"], ".json", {}),
        ("pareto--plot", ["pareto", "--controller", "pd-dob", "--ideal", "--points", "2", "--json", "--plot"], ".svg", {}),
        ("robust--out", ["robust", "--controller", "pd", "--samples", "1", "--json", "--out"], ".json", {}),
        ("simulate--log", ["simulate", "impact", "--controller", "pd", "--json", "--log"], ".csv", {}),
        ("simulate--plot", ["simulate", "impact", "--controller", "pd", "--json", "--plot"], ".svg", {}),
        ("identify--plot", ["identify", "--log", "log.csv", "--kind", "torque", "--json", "--plot"], ".svg", {"log.csv": LOG}),
        ("export--out", ["export", "--controller", "pd", "--format", "c", "--out"], ".h", {}),
    ]
    for wname, argv, ext, files in writers:
        stem = long_name[:-5]
        variants: list[tuple[str, str, dict, str, set | None, Any, float]] = [
            ("long-name", stem + ext, {}, "a 300-character file name", {2}, None, DEFAULT_TIMEOUT_S),
            ("empty", "", {}, "an empty path ''", {2}, None, DEFAULT_TIMEOUT_S),
            ("trailing-slash", "out" + ext + "/", {}, "a trailing slash", {2}, no_file("out" + ext), DEFAULT_TIMEOUT_S),
            ("devnull", "nul" + ext, {"nul" + ext: NULLDEV}, "a character device (1,3), /dev/null's twin in the case folder",
             {2}, still_chardev("nul" + ext), DEFAULT_TIMEOUT_S),
            ("devstdout", "/dev/stdout", {}, "/dev/stdout (a pipe)", {2}, None, DEFAULT_TIMEOUT_S),
            ("fifo", "fifo" + ext, {"fifo" + ext: FIFO}, "a FIFO nobody reads", {2}, None, SHORT_TIMEOUT_S),
            ("rodir", "ro/out" + ext, {"ro": RODIR}, "inside a read-only (immutable) folder", {2}, None, DEFAULT_TIMEOUT_S),
            ("dir", "adir", {"adir": DIR}, "an existing folder", {2}, None, DEFAULT_TIMEOUT_S),
            ("nofolder", "nodir/out" + ext, {}, "in a folder that does not exist", {2}, None, DEFAULT_TIMEOUT_S),
            ("nul-byte", "a\x00b" + ext, {}, "a path with a NUL byte", {2}, None, DEFAULT_TIMEOUT_S),
        ]
        if wname in ("simulate--plot", "identify--plot", "pareto--plot"):
            variants.append(("bad-ext", "plot.txt", {}, "--plot with a .txt extension", {2}, no_file("plot.txt"), DEFAULT_TIMEOUT_S))
            variants.append(("no-ext", "mine", {}, "--plot mine (no extension)", {2}, no_file("mine.png"), DEFAULT_TIMEOUT_S))
            variants.append(("pdf", "plot.pdf", {}, "--plot plot.pdf", None, None, DEFAULT_TIMEOUT_S))
        for tag, path, extra, note, expect, chk, tmo in variants:
            if tag == "nul-byte":
                continue  # a NUL cannot be passed in argv (execve refuses it); the problem-name cases cover NUL
            c = Case(f"out-{wname}-{tag}", "output path", argv + [path], {**files, **extra}, note,
                     expect_rc=expect, expect_why="README: refused with exit 2" if expect else "", check=chk, timeout=tmo)
            add(c)
    # the command's own input as its output
    own = [
        ("solve", ["solve", "--controller", "pd", "--ideal", "--json", "--problem", "p.toml", "--out", "p.toml"], {"p.toml": toml()}),
        ("export", ["export", "--controller", "pd", "--format", "json", "--problem", "p.toml", "--out", "p.toml"], {"p.toml": toml()}),
        ("export-gains", ["export", "--controller", "pd", "--format", "json", "--gains", "g.json", "--out", "g.json"],
         {"g.json": copy("pd.json")}),
        ("robust", ["robust", "--controller", "pd", "--samples", "1", "--gains", "g.json", "--json", "--out", "g.json"],
         {"g.json": copy("pd.json")}),
        ("simulate-log", ["simulate", "impact", "--controller", "pd", "--json", "--problem", "p.toml", "--log", "p.toml"],
         {"p.toml": toml()}),
        ("simulate-gains", ["simulate", "impact", "--controller", "pd", "--json", "--gains", "g.json", "--log", "g.json"],
         {"g.json": copy("pd.json")}),
        ("identify", ["identify", "--log", "log.csv", "--kind", "torque", "--json", "--plot", "log.csv"], {"log.csv": LOG}),
        ("identify-svg", ["identify", "--log", "log.svg", "--kind", "torque", "--json", "--plot", "log.svg"], {"log.svg": LOG}),
        ("pareto", ["pareto", "--controller", "pd-dob", "--ideal", "--points", "2", "--problem", "p.toml", "--json", "--out", "p.toml"],
         {"p.toml": toml()}),
        ("symlink", ["export", "--controller", "pd", "--format", "json", "--problem", "p.toml", "--out", "alias.toml"],
         {"p.toml": toml(), "alias.toml": link("p.toml")}),
        ("out-is-plot", ["pareto", "--controller", "pd-dob", "--ideal", "--points", "2", "--json", "--out", "f.svg", "--plot", "f.svg"], {}),
        ("log-is-plot", ["simulate", "impact", "--controller", "pd", "--json", "--log", "s.svg", "--plot", "s.svg"], {}),
    ]
    for tag, argv, files in own:
        add(Case(f"own-input-{tag}", "output path", argv, files, "the command's own input (or other output) as its output",
                 expect_rc={2}, expect_why="issue 17 item 14: an output must not overwrite the command's own input"))

    # ---- 5. hostile names, through export, simulate --log and then identify
    names = {
        "comment-inject": r'"x */\nint f(void){return 1;}\n/* y"',
        "include": r'"x */\n#include \"/etc/hostname\"\n/* y"',
        "endif": r'"\n#endif\n#define SEA 1\n"',
        "nul": r'"a\u0000b"',
        "long": '"' + "N" * 10000 + '"',
        "nonascii": '"\u00e9\u4e2d\u202e\U0001F600"',
        "crlf-header": r'"x\r\ntime_s,excitation_hz\r\n1,2"',
        "csv-fake": r'"x\ntime_s,excitation_hz,tau_d,tau_k\n0,5,1,1"',
        "star-slash": r'"*/*/*/"',
    }
    for tag, raw in names.items():
        p = toml({(None, "name"): raw, (None, "description"): raw})
        add(Case(f"hostile-{tag}-export-c", "hostile name", ["export", "--controller", "pd-dob", "--format", "c", "--problem", "p.toml",
                                                             "--out", "ctl.h"],
                 {"p.toml": p}, f"name = {short(raw)} through export --format c", check=c_header_check("ctl.h")))
        if tag in ("comment-inject", "nul", "long"):
            add(Case(f"hostile-{tag}-export-cmsis", "hostile name",
                     ["export", "--controller", "pd", "--format", "c", "--cmsis", "--problem", "p.toml", "--out", "ctl.h"],
                     {"p.toml": p}, f"name = {short(raw)} through export --format c --cmsis", check=c_header_check("ctl.h")))
            add(Case(f"hostile-{tag}-export-json", "hostile name",
                     ["export", "--controller", "pd", "--format", "json", "--problem", "p.toml", "--out", "ctl.json"],
                     {"p.toml": p}, f"name = {short(raw)} through export --format json"))
        ident = Case(f"hostile-{tag}-identify", "hostile name",
                     ["identify", "--log", "log.csv", "--kind", "torque", "--json"], {},
                     f"identify the log that simulate wrote with name = {short(raw)}",
                     expect_rc={2}, expect_why="an impact log has no stepped sines; the refusal must be about that",
                     check=lambda folder, r: (None if "excitation" in r["stderr_text"].lower() or r["rc"] != 2
                                              else f"identify refused the log for another reason: {r['stderr_text'].strip()[:200]}"))
        add(Case(f"hostile-{tag}-simulate-log", "hostile name",
                 ["simulate", "impact", "--controller", "pd", "--json", "--problem", "p.toml", "--log", "log.csv"],
                 {"p.toml": p}, f"name = {short(raw)} through simulate --log", check=csv_comment_check("log.csv"), then=[ident]))
    # the same through a torque identification log (npz, exact) and identify on it
    p = toml({(None, "name"): names["csv-fake"]})
    add(Case("hostile-csv-fake-torque-id-npz", "hostile name",
             ["simulate", "torque-id", "--controller", "pd", "--json", "--problem", "p.toml", "--log", "log.npz"],
             {"p.toml": p}, "name with a fake CSV header, torque-id --log log.npz, then identify", alone=True,
             then=[Case("hostile-csv-fake-torque-id-npz-identify", "hostile name",
                        ["identify", "--log", "log.npz", "--kind", "torque", "--json"], {}, "identify the npz log", expect_rc={0, 1})]))
    # prefixes
    for tag, pre in (("digit", "1abc"), ("space", "a b"), ("keyword", "int"), ("long", "p" * 10000), ("inject", "x;int f(void){return 1;}"),
                     ("empty", ""), ("unicode", "\u00e9t\u00e9")):
        add(Case(f"hostile-prefix-{tag}", "hostile name",
                 ["export", "--controller", "pd", "--format", "c", "--prefix", pre, "--out", "ctl.h"], {},
                 f"--prefix {short(pre)!r}", check=c_header_check("ctl.h")))
    add(Case("hostile-ascii-stdout", "hostile name", ["analyze", "--controller", "pd", "--problem", "p.toml"],
             {"p.toml": toml({(None, "name"): '"caf\u00e9 \u4e2d"'})}, "non-ASCII name, text output, PYTHONIOENCODING=ascii",
             env={"PYTHONIOENCODING": "ascii"}))
    add(Case("hostile-outname-c", "hostile name", ["export", "--controller", "pd", "--format", "c", "--out", "x */ int f(void){return 1;} .h"],
             {}, "an --out file name with a comment terminator (the default prefix and the first comment)",
             check=c_header_check("x */ int f(void){return 1;} .h")))

    # ---- 6. gains files through robust, export, simulate
    gains_variants: list[tuple[str, Any, str, set | None]] = [
        ("syntax", '{"KP": 2.7, "KD": }', "JSON syntax error", {2}),
        ("empty", "", "an empty file", {2}),
        ("array", "[2.7, 0.095]", "a JSON array", {2}),
        ("string", '"KP"', "a JSON string", {2}),
        ("null", "null", "JSON null", {2}),
        ("deep", deep_json(), "arrays nested 10,000 deep", {2}),
        ("deep-obj", '{"a":' * 10000 + "1" + "}" * 10000, "objects nested 10,000 deep", {2}),
        ("bigint", '{"KP": ' + BIG_INT + ', "KD": 0.095}', "KP = a 5,000-digit integer", {2}),
        ("bigfloat", '{"KP": 1' + "0" * 400 + '.0, "KD": 0.095}', "KP = 1e400 written out", {2}),
        ("2mb", '{"KP": 2.7, "KD": 0.095, "pad": "' + "x" * (2 * 2**20) + '"}', "2 MB object with a padding key", {2}),
        ("2mb-ws", '{"KP": 2.7, "KD": 0.095}' + " " * (2 * 2**20), "valid gains followed by 2 MB of spaces", None),
        ("devzero", None, "/dev/zero as the gains file", {2}),
        ("dir", DIR, "a directory", {2}),
        ("latin1", '{"KP": 2.7, "KD": 0.095, "n\xe9": 1}'.encode("latin-1"), "Latin-1 bytes", {2}),
        ("bom", "\ufeff" + '{"KP": 2.7, "KD": 0.095}', "a BOM before valid gains", None),
        ("nan", '{"KP": NaN, "KD": 0.095}', "KP = NaN", {2}),
        ("inf", '{"KP": Infinity, "KD": 0.095}', "KP = Infinity", {2}),
        # a negative or zero K_P is a design (the loop softens the spring, or is D only; README): its result is
        # honest (0, or 1 where it is not stable and passive), not a user error
        ("neg", '{"KP": -1, "KD": 0.095}', "KP = -1", {0, 1}),
        ("zero", '{"KP": 0, "KD": 0.095}', "KP = 0", {0, 1}),
        ("1e308", '{"KP": 1e308, "KD": 0.095}', "KP = 1e308", {2}),
        ("1e300", '{"KP": 1e300, "KD": 1e300}', "KP = KD = 1e300", {2}),
        ("string-val", '{"KP": "2.7", "KD": 0.095}', "KP = \"2.7\"", {2}),
        ("bool-val", '{"KP": true, "KD": 0.095}', "KP = true", {2}),
        ("unknown", '{"KP": 2.7, "KD": 0.095, "KX": 1}', "an unknown gain KX", {2}),
        ("missing", '{"KP": 2.7}', "KD missing", {2}),
        ("other-ctrl", '{"KPo": 1.0, "KIo": 0.5, "KDo": 0.015, "KPi": 6.0, "KIi": 3.0}', "cpid's gains for pd", {2}),
        ("other-result", copy("cpid_like.json"), "a solve --out result of pd-dob, for pd", {2}),
        ("not-certified", copy("pd_notcert.json"), "a pd solve result with status not_certified", None),
        ("dup-key", '{"KP": 2.7, "KP": -5, "KD": 0.095}', "KP twice (the second -5)", {2}),
        ("wrapper-bad", '{"gains": [1, 2]}', "{\"gains\": [1, 2]}", {2}),
    ]
    gcmds = {
        "robust": ["robust", "--controller", "pd", "--samples", "1", "--json", "--gains", "g.json"],
        "export": ["export", "--controller", "pd", "--format", "json", "--gains", "g.json"],
        "simulate": ["simulate", "impact", "--controller", "pd", "--json", "--gains", "g.json"],
    }
    for tag, content, note, expect in gains_variants:
        for cmd, argv in gcmds.items():
            files: dict[str, Any] = {}
            a = list(argv)
            if content is None:
                a[-1] = "/dev/zero"
            else:
                files["g.json"] = content
            chk = None
            if tag == "not-certified" and cmd == "export":
                expect = {1}
            c = Case(f"gains-{tag}-{cmd}", "gains file", a, files, note, expect_rc=expect,
                     expect_why="README: gains must be finite, within LIMITS, of the same controller" if expect else "", check=chk)
            add(c)
            if tag == "not-certified" and cmd == "export":
                expect = None
    # range checks specific to a controller
    for cmd, argv in gcmds.items():
        a = [x if x != "pd" else "pd-dob" for x in argv]
        add(Case(f"gains-nyquist-{cmd}", "gains file", a,
                 {"g.json": '{"KP": 2.7199, "KD": 0.095122, "alpha": 0.6315, "filter_hz": 900}'},
                 "pd-dob filter_hz = 900 (above Nyquist)", expect_rc={2}, expect_why="README: frequencies below Nyquist"))
        add(Case(f"gains-alpha-{cmd}", "gains file", a,
                 {"g.json": '{"KP": 2.7199, "KD": 0.095122, "alpha": 5.0, "filter_hz": 10}'}, "pd-dob alpha = 5"))
    add(Case("gains-mrac-rho-export", "gains file", ["export", "--controller", "mrac", "--format", "c", "--out", "m.h"], {},
             "mrac's analytic adaptation (rho 0.999 at 1 kHz diverges on the bench)", expect_rc={1},
             expect_why="README: export refuses a diverging MRAC without --force", check=no_file("m.h")))
    add(Case("gains-cmsis-pd-dob", "gains file", ["export", "--controller", "pd-dob", "--format", "c", "--cmsis", "--out", "d.h"], {},
             "pd-dob's marginal analytic alpha in float32", expect_rc={1},
             expect_why="README: float32 breaks the certificate, exit 1, nothing written", check=no_file("d.h")))

    # ---- 7. logs for identify
    logs: list[tuple[str, Any, str, set | None]] = [
        ("good", LOG, "a clean synthetic stepped-sine log", {0}),
        ("empty", "", "an empty file", {2}),
        ("header-only", "time_s,excitation_hz,tau_d,tau_k\n", "a header and no rows", {2}),
        ("no-excitation", synthetic_log(columns=("time_s", "tau_d", "tau_k", "theta_dot", "tau_m")), "no excitation_hz column", {2}),
        ("no-tau_k", synthetic_log(columns=("time_s", "excitation_hz", "tau_d", "theta_dot", "tau_m")), "no tau_k column", {2}),
        ("text-cell", synthetic_log(override={"tau_k": "abc"}), "tau_k = 'abc' in every row", {2}),
        ("tau_k-1e308", synthetic_log(override={"tau_k": "1e308"}), "tau_k = 1e308 in every row", {2}),
        ("tau_k-nan", synthetic_log(override={"tau_k": "nan"}), "tau_k = nan in every row", {1, 2}),
        ("tau_k-inf", synthetic_log(override={"tau_k": "inf"}), "tau_k = inf in every row", {1, 2}),
        ("tau_k-big", synthetic_log(tau_k_scale=1e200), "tau_k a sine of amplitude 1e200", None),
        ("bigint-cell", synthetic_log(override={"tau_d": BIG_INT}), "tau_d = a 5,000-digit integer in every row", {2}),
        ("time-const", synthetic_log(override={"time_s": "0"}), "time_s = 0 in every row", {2}),
        ("chirp", LOG.replace(",5.0,", ",5.001,", 50), "a marker that changes within a sine", None),
        ("ragged", LOG.replace("\n", "\n1,2\n", 3), "rows with two fields", {2}),
        ("devzero", None, "/dev/zero as the log", {2}),
        ("dir", DIR, "a directory as the log", {2}),
        ("latin1", LOG.replace("# format", "# caf\xe9 format").encode("latin-1"), "a Latin-1 comment", None),
        ("bom", "\ufeff" + LOG, "a BOM before a good log", {0}),
        ("binary", bytes(range(256)) * 64, "16 KB of binary bytes", {2}),
        ("2mb-line", "#" + "x" * (2 * 2**20) + "\n" + LOG, "a 2 MB comment line", {2}),
        ("2mb-noline", "x" * (2 * 2**20), "2 MB without a newline", {2}),
        ("upper", LOG.replace("time_s,excitation_hz,tau_d,tau_k", "TIME_S,Excitation_Hz,TAU_D,Tau_K"), "column names in other cases", {0}),
        ("npz-garbage", None, "random bytes named .npz", {2}),
        ("npz-pickle", None, ".npz holding a pickled object array", {2}),
        ("fifo", FIFO, "a FIFO as the log (nobody writes)", {2}),
    ]
    for tag, content, note, expect in logs:
        argv = ["identify", "--log", "log.csv", "--kind", "torque", "--json"]
        files: dict[str, Any] = {}
        kw: dict[str, Any] = {}
        if tag == "devzero":
            argv[2] = "/dev/zero"
        elif tag == "npz-garbage":
            argv[2] = "log.npz"
            files["log.npz"] = os.urandom(4096)
        elif tag == "npz-pickle":
            argv[2] = "log.npz"
            files["log.npz"] = Special("copy", "pickle.npz")
        else:
            files["log.csv"] = content
        if tag == "fifo":
            kw["timeout"] = SHORT_TIMEOUT_S
        add(Case(f"log-{tag}", "identify log", argv, files, note, expect_rc=expect, **kw))
    for tag, lim in (("neg", "-1"), ("zero", "0"), ("nan", "nan"), ("inf", "inf"), ("1e308", "1e308"), ("text", "lots")):
        add(Case(f"log-torque-limit-{tag}", "identify log",
                 ["identify", "--log", "log.csv", "--kind", "torque", "--json", "--torque-limit", lim], {"log.csv": LOG},
                 f"--torque-limit {lim}", expect_rc={0, 2} if tag in ("inf", "1e308") else {2}))
    add(Case("log-impedance-kind", "identify log", ["identify", "--log", "log.csv", "--kind", "impedance", "--json"], {"log.csv": LOG},
             "the synthetic log as an impedance identification", expect_rc={0, 1}))

    # ---- 8. unknown controllers and options, careless command lines
    careless = [
        ["analyze", "--controller", "nope", "--json"], ["analyze", "--controller", "PD", "--json"],
        ["analyze", "--controller", "", "--json"], ["analyze", "--controller", "pd-dob-dob", "--ideal", "--json"],
        ["analyze", "--controller", "dob", "--json"], ["analyze", "--controller", "cpid-af-dob-af", "--ideal", "--json"],
        ["solve", "--controller", "nope", "--json"], ["solve", "--controller", "pd-", "--json"],
        ["robust", "--controller", "nope", "--json"], ["simulate", "impact", "--controller", "nope", "--json"],
        ["export", "--controller", "nope", "--format", "c"], ["pareto", "--controller", "nope", "--ideal", "--points", "2", "--json"],
        ["export", "--controller", "pd", "--format", "xml"], ["export", "--controller", "pd"],
        ["identify", "--log", "log.csv", "--kind", "other", "--json"], ["identify", "--kind", "torque", "--json"],
        ["simulate", "bounce", "--controller", "pd", "--json"], ["simulate", "--controller", "pd", "--json"],
        ["solve", "--bandwidth-hz", "nan", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--bandwidth-hz", "inf", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--bandwidth-hz", "-1", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--bandwidth-hz", "0", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--bandwidth-hz", "1e308", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--bandwidth-hz", "1e-300", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--bandwidth-hz", "thirty", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--method", "convex", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--method", "magic", "--controller", "pd", "--json"],
        ["solve", "--out-always", "--controller", "pd", "--ideal", "--json"],
        ["solve", "--controller", "pd", "--ideal", "--json", "--seed", "nan"],
        ["pareto", "--controller", "pd", "--ideal", "--points", "2", "--x", "foo", "--json"],
        ["pareto", "--controller", "pd", "--ideal", "--points", "2", "--x", "impedance_db", "--y", "impedance_db", "--json"],
        ["pareto", "--controller", "pd", "--ideal", "--points", "2", "--x", "noise_asd_peak:nosuch", "--json"],
        ["pareto", "--controller", "pd", "--ideal", "--points", "2", "--x", "peak_db", "--y", "noise_rms", "--json"],
        ["pareto", "--controller", "pd", "--ideal", "--points", "2", "--x", "delay_margin_ms", "--json"],
        ["pareto", "--controller", "pd", "--controller", "pd", "--ideal", "--points", "2", "--json"],
        ["robust", "--controller", "pd", "--vary", "mass", "--json"], ["robust", "--controller", "pd", "--vary", "", "--json"],
        ["robust", "--controller", "pd", "--vary", "inertia", "--vary", "inertia", "--samples", "1", "--json"],
        ["analyze", "--bogus"], ["analyze", "--js"], ["--json"], [], ["frobnicate", "--json"], ["analyze", "--json", "extra"],
        ["analyze", "--ideal", "--json", "--controller"], ["export", "--controller", "pd", "--format", "c", "--force", "--prefix"],
        ["simulate", "impact", "--controller", "pd", "--json", "--gains"],
        ["identify", "--log", "", "--kind", "torque", "--json"], ["analyze", "--problem", "", "--json"],
        ["solve", "--problem", "/dev/null", "--controller", "pd", "--json"],
        ["analyze", "--problem", "/etc", "--json"],
    ]
    for j, argv in enumerate(careless):
        files = {"log.csv": LOG} if "log.csv" in argv else {}
        add(Case(f"option-{j:02d}-{(argv[0] if argv else 'none')}", "unknown controller or option", argv, files,
                 "a careless or unknown command line", expect_rc=None))
    # a closed stdout (piped into something that quit)
    for argv in (["analyze", "--ideal", "--json"], ["analyze", "--ideal"], ["export", "--controller", "pd", "--format", "c"],
                 ["analyze", "--bogus", "--json"]):
        add(Case(f"closed-stdout-{'-'.join(a.strip('-') for a in argv)}", "closed stdout", argv, {},
                 "stdout a pipe whose reader has exited", stdout_closed=True))

    # ---- 9. signal latency
    sig_cmds = [
        ("solve-cpid", ["solve", "--controller", "cpid", "--json"], 1.0),
        ("simulate-torque-id-pd-dob", ["simulate", "torque-id", "--controller", "pd-dob", "--json"], 0.5),
        ("pareto-pd-ideal-workers2", ["pareto", "--controller", "pd", "--ideal", "--points", "6", "--workers", "2", "--json"], 1.0),
    ]
    for tag, argv, promise in sig_cmds:
        for s in (signal.SIGINT, signal.SIGTERM):
            for at in (0.05, 0.5, 2.0):
                add(Case(f"signal-{tag}-{s.name}-{at:g}s", "signal latency", argv, {},
                         f"{s.name} {at:g} s after start", sig=(int(s), at), promise_s=promise, alone=True))
    return cases


# --------------------------------------------------------------------------- setup artifacts

def make_artifacts(exe: str, folder: Path, env: dict[str, str]) -> list[str]:
    """Files the cases copy: a pd solve result, a pd-dob one (another controller's), a not_certified one, an npz with a pickle."""
    notes = []
    folder.mkdir(parents=True, exist_ok=True)
    for out, argv in (("pd.json", ["solve", "--controller", "pd", "--out", "pd.json"]),
                      ("cpid_like.json", ["solve", "--controller", "pd-dob", "--out", "cpid_like.json"])):
        r = subprocess.run([exe] + argv, cwd=folder, capture_output=True, env=env, timeout=120)
        if r.returncode != 0 or not (folder / out).is_file():
            notes.append(f"setup: {' '.join(argv)} exited {r.returncode}: {r.stderr.decode()[-300:]}")
            (folder / out).write_text('{"status": "optimal", "gains": {"KP": 2.72, "KD": 0.0951}}')
    doc = json.loads((folder / "pd.json").read_text())
    doc["status"] = "not_certified"
    (folder / "pd_notcert.json").write_text(json.dumps(doc))
    import numpy as np

    np.savez(folder / "pickle.npz", time_s=np.array([object(), 1], dtype=object), excitation_hz=np.zeros(2))
    return notes


# --------------------------------------------------------------------------- main

def run_case(exe: str, case: Case, root: Path, env: dict[str, str], artifacts: Path, index: int = 0) -> list[dict]:
    folder = root / re.sub(r"[^A-Za-z0-9_.=-]", "_", case.id)[:120]
    folder.mkdir(parents=True, exist_ok=True)
    make_inputs(folder, case.files, artifacts)
    records = []
    for step, c in enumerate([case] + case.then):
        order = [index, step]
        if c is not case:
            make_inputs(folder, c.files, artifacts)
        r = execute(exe, c, folder, env)
        r["folder"] = folder
        verdict = classify(c, r)
        records.append({
            "_order": order,
            "id": c.id, "group": c.group, "command": cmdline(c.argv), "argv": [short(a, 200) for a in c.argv],
            "inputs": describe_files(c.files), "note": c.note, "timeout_s": c.timeout, **verdict,
            "rc": r["rc"], "wall_s": r["wall_s"], "peak_procs": r["peak_procs"],
            "signal": None if not c.sig else {"name": signal.Signals(c.sig[0]).name, "at_s": c.sig[1],
                                              "sent_at_s": r["signal_at_s"], "exit_after_s": r["exit_after_signal_s"],
                                              "promise_s": c.promise_s},
            "new_files": [short(f) for f in r["new_files"]],
            "stderr": r["stderr"].decode("utf-8", "replace")[-3000:],
            "stdout_head": r["stdout"].decode("utf-8", "replace")[:600],
            "stdout_bytes": len(r["stdout"]),
        })
    unlock(folder)
    shutil.rmtree(folder, ignore_errors=True)
    return records


def summarize(records: list[dict], wall: float, skipped: list[str], notes: list[str]) -> str:
    defects = [r for r in records if r["verdict"] == "defect"]
    suspects = [r for r in records if r["suspect"]]
    out = [f"sea-tune audit: {len(records)} runs, {len(records) - len(defects)} clean, {len(defects)} defects, "
           f"{len(suspects)} suspect nonsense; wall {wall:.0f} s"]
    if skipped:
        out.append(f"not run (time budget): {len(skipped)} cases")
    out += notes
    groups: dict[str, list[dict]] = {}
    for r in records:
        groups.setdefault(r["group"], []).append(r)
    out.append("\nby group:")
    for g, rs in groups.items():
        nd = sum(r["verdict"] == "defect" for r in rs)
        out.append(f"  {g:32s} {len(rs):4d} runs  {nd:3d} defects  {sum(bool(r['suspect']) for r in rs):3d} suspect")
    by_reason: dict[str, list[dict]] = {}
    for r in defects:
        for reason in r["reasons"]:
            key = re.sub(r"\d+\.\d+|\d{3,}", "N", reason)[:110]
            key = re.sub(r"'[^']*'|\"[^\"]*\"", "'...'", key)
            by_reason.setdefault(key, []).append({**r, "reason": reason})
    if defects:
        out.append("\ndefects, grouped by reason:")
        for key, rs in sorted(by_reason.items(), key=lambda kv: -len(kv[1])):
            out.append(f"\n  [{len(rs)}] {key}")
            for r in rs:
                out.append(f"      {short(r['command'], 160)}")
                out.append(f"          input: {r['note']}; exit {r['rc']} in {r['wall_s']} s: {r['reason'][:300]}")
    if suspects:
        out.append("\nsuspect nonsense (exit 0):")
        for r in suspects:
            out.append(f"  {short(r['command'], 160)}\n      input: {r['note']}; {'; '.join(r['suspect'])[:300]}")
    sig = [r for r in records if r["signal"]]
    if sig:
        out.append("\nsignal latency (exit after the signal, s):")
        for r in sig:
            s = r["signal"]
            out.append(f"  {r['id']:55s} exit {r['rc']:4d}  "
                       + (f"{s['exit_after_s']:.3f}" if s["exit_after_s"] is not None else "ended before the signal")
                       + ("" if r["verdict"] == "clean" else "  DEFECT"))
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", metavar="FILE", help="write every run to FILE (JSON)")
    ap.add_argument("--jobs", type=int, default=2, help="cases at once (default 2, at most 2)")
    ap.add_argument("--only", metavar="REGEX", help="only the cases whose id matches")
    ap.add_argument("--list", action="store_true", help="list the cases and exit")
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder")
    ap.add_argument("--budget", type=float, default=BUDGET_S, help="seconds after which no new case starts")
    args = ap.parse_args(argv)
    jobs = max(1, min(args.jobs, 2))
    cases = build_cases()
    if args.only:
        cases = [c for c in cases if re.search(args.only, c.id)]
    if args.list:
        for c in cases:
            print(f"{c.id:60s} {cmdline(c.argv)[:120]}   # {c.note[:80]}")
        print(f"{len(cases)} cases, {sum(1 + len(c.then) for c in cases)} runs")
        return 0
    exe = shutil.which("sea-tune") or str(Path(sys.executable).with_name("sea-tune"))
    t0 = time.monotonic()
    root = Path(tempfile.mkdtemp(prefix="sea_tune_audit_"))
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONIOENCODING",)}
    env.update({"MPLCONFIGDIR": str(root / "_mpl"), "MPLBACKEND": "Agg", "NO_PROXY": "*", "no_proxy": "*"})
    for k in ("http_proxy", "https_proxy", "HTTP_PROXY", "HTTPS_PROXY", "ALL_PROXY", "all_proxy"):
        env.pop(k, None)
    records: list[dict] = []
    skipped: list[str] = []
    lock = threading.Lock()
    try:
        artifacts = root / "_artifacts"
        notes = make_artifacts(exe, artifacts, env)
        parallel = [c for c in cases if not c.alone]
        serial = [c for c in cases if c.alone]
        done = [0]
        total = len(cases)
        index = {c.id: i for i, c in enumerate(cases)}

        def one(c: Case) -> None:
            if time.monotonic() - t0 > args.budget:
                with lock:
                    skipped.append(c.id)
                return
            recs = run_case(exe, c, root, env, artifacts, index[c.id])
            with lock:
                records.extend(recs)
                done[0] += 1
                bad = [r for r in recs if r["verdict"] == "defect"]
                print(f"[{done[0]:3d}/{total}] {time.monotonic() - t0:6.0f}s {'DEFECT' if bad else 'clean '} {c.id}",
                      file=sys.stderr, flush=True)

        for c in serial:  # first, so that the time budget never skips the signal cases
            one(c)
        with ThreadPoolExecutor(max_workers=jobs) as pool:
            list(pool.map(one, parallel))
    finally:
        unlock(root)
        if args.keep:
            print(f"kept {root}", file=sys.stderr)
        else:
            shutil.rmtree(root, ignore_errors=True)
    wall = time.monotonic() - t0
    records.sort(key=lambda r: r.pop("_order"))
    print(summarize(records, wall, skipped, notes))
    if args.json:
        doc = {
            "runs": len(records), "clean": sum(r["verdict"] == "clean" for r in records),
            "defects": sum(r["verdict"] == "defect" for r in records),
            "suspect": sum(bool(r["suspect"]) for r in records), "wall_s": round(wall, 1),
            "not_run": skipped, "setup_notes": notes, "records": records,
        }
        tmp = Path(args.json).with_name(f".{Path(args.json).name}.tmp")
        tmp.write_text(json.dumps(doc, indent=1) + "\n")
        os.replace(tmp, args.json)
    return 1 if any(r["verdict"] == "defect" for r in records) else 0


if __name__ == "__main__":
    sys.exit(main())
