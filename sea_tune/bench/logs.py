"""Bench logs: the signals of a run (simulated or from a rig) and their CSV format.

**The CSV format** (``sea-tune simulate --log`` writes it, ``sea-tune identify
--log`` reads it; one row per controller sample, uniform sampling):

* optional comment lines first, ``# key: value`` (the simulator writes the
  format version, protocol, controller, seed and settings there; a reader
  may ignore them);
* one header line of column names, comma separated, any order;
* one row per sample, every field a number (``nan`` is accepted in columns
  the identification does not read).

======================  =======  ==========================================================
column                  unit     meaning
======================  =======  ==========================================================
``time_s``              s        sample time; uniform, no gaps (required)
``excitation_hz``       Hz       frequency of the sine being applied at this sample, 0 in
                                 pauses (required): it marks the identification segments
``tau_d``               N m      desired torque (required for ``--kind torque``)
``tau_k``               N m      measured interaction (spring) torque (required)
``theta_dot``           rad/s    output velocity (required for ``--kind impedance``)
``q_dot``               rad/s    measured motor velocity
``theta_ddot``          rad/s^2  measured output acceleration
``theta``               rad      output angle
``tau_m``               N m      controller output (before the loop delay)
``tau_m_applied``       N m      motor torque applied (after the delay and saturation)
``tau_k_true``          N m      simulated spring torque without sensor noise
``q_dot_true``          rad/s    simulated motor velocity without sensor noise
``c_hat``, ``b_hat``    -, s     MRAC's adaptive terms after this sample's update
``contact_torque``      N m      end-stop contact torque
======================  =======  ==========================================================

Sampling is uniform when every step is within 0.1 % of the median step; a
step above 1.5 times the median is a gap.

**Reading in chunks.** A long rig log does not fit in memory as text:
``identify`` reads a CSV :data:`CHUNK_ROWS` rows at a time
(:meth:`LogStream.chunks`), so its memory is bounded by a chunk and the
longest single segment it identifies, not by the file's length; between
chunks a signal (Ctrl-C) is seen at once.

**The .npz format** (chosen by that extension; anything else is the CSV):
NumPy's archive, uncompressed, one float64 array per column named as in the
CSV, plus ``__meta__``, the comment lines' ``key: value`` pairs as a JSON
object. Exact, and read without pickles (``allow_pickle=False``). The
paper's pd-dob torque-id log: 243 MB, written in about 1 s and identified in
0.8 s, against 423 MB, 20 s and 8 s as CSV; ``identify`` reads each column
it needs whole (8 bytes per sample).

Column names are case-insensitive in both: they are read in lower case.
"""

from __future__ import annotations

import io
import itertools
import json
import os
import stat
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from .._io import check_writable, comment_text
from ..errors import SeaTuneError

__all__ = ["CHUNK_ROWS", "COLUMNS", "FORMAT", "BenchLog", "LogFormatError", "LogStream", "open_log", "read_csv",
           "required_columns", "write_npz"]

FORMAT = "sea_tune bench log 1"
#: every column the format defines, in the order the simulator writes them
COLUMNS = ("time_s", "excitation_hz", "tau_d", "tau_k", "q_dot", "theta", "theta_dot", "theta_ddot", "tau_m",
           "tau_m_applied", "tau_k_true", "q_dot_true", "c_hat", "b_hat", "contact_torque")
_REQUIRED = {"torque": ("time_s", "excitation_hz", "tau_d", "tau_k"),
             "impedance": ("time_s", "excitation_hz", "tau_k", "theta_dot")}
JITTER = 1e-3
GAP = 1.5


class LogFormatError(SeaTuneError):
    """A log cannot be read or used: missing columns, non-numeric rows, bad sampling, too few periods."""


def required_columns(kind: str) -> tuple[str, ...]:
    """The columns an identification of ``kind`` (``"torque"`` or ``"impedance"``) reads."""
    if kind not in _REQUIRED:
        raise LogFormatError(f"kind must be torque or impedance, got {kind!r}")
    return _REQUIRED[kind]


@dataclass(frozen=True)
class BenchLog:
    """Sampled signals of one run, by column name, and where they come from.

    Attributes
    ----------
    columns : dict of str to numpy array
        Equal-length float arrays (see the module docstring for names and units).
    meta : dict of str to str
        Free-form provenance (protocol, controller, seed, ...).
    """

    columns: Mapping[str, np.ndarray]
    meta: Mapping[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        lengths = {len(v) for v in self.columns.values()}
        if len(lengths) > 1:
            raise LogFormatError(f"log columns have different lengths {sorted(lengths)}")

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    @property
    def sample_hz(self) -> float:
        """The sample rate from ``time_s`` (checked uniform by :meth:`check_sampling`)."""
        t = self.columns["time_s"]
        return 1.0 / float(np.median(np.diff(t)))

    def check(self, kind: str, where: str = "log") -> None:
        """Raise :class:`LogFormatError` unless the log has ``kind``'s columns and uniform sampling."""
        missing = [c for c in required_columns(kind) if c not in self.columns]
        if missing:
            raise LogFormatError(
                f"{where}: missing column(s) {', '.join(missing)} for --kind {kind}; "
                f"it needs {', '.join(required_columns(kind))} (see sea_tune.bench.logs for the format)"
            )
        for c in required_columns(kind):
            bad = np.nonzero(~np.isfinite(self.columns[c]))[0]
            if bad.size:
                raise LogFormatError(f"{where}: column {c} is not a finite number at data row {int(bad[0]) + 1}")
        self.check_sampling(where)

    def check_sampling(self, where: str = "log") -> None:
        t = np.asarray(self.columns["time_s"], float)
        if t.size < 3:
            raise LogFormatError(f"{where}: {t.size} sample(s); a log needs at least a few periods of each sine")
        step = float(np.median(np.diff(t)))
        message = sampling_error(t, step, 0)
        if message:
            raise LogFormatError(f"{where}: {message}")

    def first_non_finite(self, names: tuple[str, ...]) -> tuple[str, float] | None:
        """The first of ``names`` with a non-finite sample, and that sample's ``time_s``; None if all are finite."""
        for name in names:
            bad = np.nonzero(~np.isfinite(self.columns[name]))[0]
            if bad.size:
                return name, float(self.columns["time_s"][int(bad[0])])
        return None

    def decimated(self, every: int) -> BenchLog:
        """Every ``every``-th sample (``--log-every``); ``meta`` records it and the new rate."""
        if every == 1:
            return self
        meta = dict(self.meta)
        meta["decimated_every"] = str(every)
        if "sample_hz" in meta:
            meta["sample_hz"] = f"{float(meta['sample_hz']) / every:g}"
        return BenchLog({k: np.asarray(v)[::every] for k, v in self.columns.items()}, meta)

    def write(self, path: str | Path) -> None:
        """Write the log atomically: NumPy ``.npz`` by that extension, else CSV (see the module docstring)."""
        if str(path).lower().endswith(".npz"):
            write_npz(self, path)
        else:
            self.to_csv(path)

    # ------------------------------------------------------------- CSV

    def to_csv(self, path: str | Path) -> None:
        """Write the log atomically in the documented CSV format (17 significant digits: exact round trip)."""
        from .._io import write_atomic

        check_writable(path, "--log")
        names = [c for c in COLUMNS if c in self.columns] + sorted(set(self.columns) - set(COLUMNS))
        buf = io.StringIO()
        buf.write(f"# format: {FORMAT}\n")
        for k, v in self.meta.items():  # escaped: a problem name must not end the line and fake a header
            buf.write(f"# {comment_text(k, 40)}: {comment_text(v)}\n")
        buf.write(",".join(names) + "\n")
        data = np.column_stack([np.asarray(self.columns[c], float) for c in names])
        np.savetxt(buf, data, fmt="%.17g", delimiter=",")
        write_atomic(path, buf.getvalue(), "--log")


def read_csv(path: str | Path) -> BenchLog:
    """Read a whole log (CSV, or ``.npz`` by extension) into memory; :func:`open_log` streams one instead.

    Raises
    ------
    LogFormatError
        Unreadable file, no header, duplicate header names (case-insensitive),
        non-numeric or ragged rows (the message gives the line).
    """
    with open_log(path) as stream:
        parts = list(stream.chunks())
        names, meta = stream.names, stream.meta
    if not parts:
        raise LogFormatError(f"{path}: no data rows after the header")
    return BenchLog({n: np.concatenate([c[n] for c in parts]) for n in names}, meta)


def sampling_error(t: np.ndarray, step: float, row0: int) -> str:
    """Why the times ``t`` (data rows ``row0 + 1`` on) are not uniform at ``step`` s, or "" if they are.

    The first problem found wins, in this order: a step back, a gap, jitter.
    """
    dt = np.diff(t)
    if not step > 0:
        return f"time_s must increase (median step {step:g} s)"
    back = np.nonzero(dt <= 0)[0]
    if back.size:  # rows out of order or repeated: say so, rather than call it a gap further on
        i = int(back[0])
        return (f"time_s must increase from row to row, but goes from {t[i]:.6g} s to {t[i + 1]:.6g} s "
                f"at data row {row0 + i + 2}; sort the rows and drop repeated samples")
    gap = np.nonzero(dt > GAP * step)[0]
    if gap.size:
        i = int(gap[0])
        return (f"gap in the sampling after time_s = {t[i]:.6g} s ({dt[i]:.3g} s against the {step:.3g} s step); "
                "the FFT identification needs every sample (split the log at the gap or fill it)")
    odd = np.nonzero(np.abs(dt - step) > JITTER * step)[0]
    if odd.size:
        i = int(odd[0])
        return (f"non-uniform sampling at time_s = {t[i]:.6g} s (step {dt[i]:.6g} s against the median "
                f"{step:.6g} s, more than {100 * JITTER:g} % off); resample the log to a uniform rate")
    return ""


def _row_error(body: list[str], ncols: int, header_line: int) -> str:
    """The first offending row, found the slow way only once loadtxt has failed."""
    for j, row in enumerate(body):
        if not row.strip() or row.lstrip().startswith("#"):
            continue
        cells = row.split(",")
        if len(cells) != ncols:
            return f"line {header_line + j + 1} has {len(cells)} fields, the header {ncols}"
        for c in cells:
            try:
                float(c)
            except ValueError:
                return f"line {header_line + j + 1} is not numeric ({c.strip()!r}); every field must be a number"
    return "the data rows are not numeric"


#: rows per chunk: about 0.1 s of parsing for the simulator's 15 columns
CHUNK_ROWS = 65536
#: the longest header or comment line read, characters (a file without newlines is not a log)
MAX_LINE = 1 << 20


class LogStream:
    """An open log: its ``meta`` and column ``names`` (lower case), and its rows in chunks.

    Use :func:`open_log`, as a context manager.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.meta: dict[str, str] = {}
        self.names: list[str] = []
        self._fh: IO[str] | None = None
        self._npz: Any = None
        self._line = 0  # lines of the CSV read so far
        try:
            st = os.stat(self.path)
        except FileNotFoundError:
            raise LogFormatError(f"log file {self.path} not found; check the path") from None
        except OSError as exc:
            raise LogFormatError(f"cannot read log file {self.path}: {exc}") from None
        if not stat.S_ISREG(st.st_mode):
            raise LogFormatError(f"log file {self.path} is not a regular file; give a CSV or .npz file")
        if self.path.suffix.lower() == ".npz":
            self._open_npz()
        else:
            self._open_csv()

    def _open_npz(self) -> None:
        try:
            self._npz = np.load(self.path, allow_pickle=False)
            files = list(self._npz.files)
            meta = json.loads(str(self._npz["__meta__"])) if "__meta__" in files else {}
        except (OSError, ValueError, KeyError, EOFError) as exc:
            raise LogFormatError(f"{self.path}: not a readable .npz log ({exc})") from None
        self.meta = {str(k): str(v) for k, v in dict(meta).items()}
        self.names = _lower_names([f for f in files if f != "__meta__"], str(self.path))
        self._npz_keys = [f for f in files if f != "__meta__"]

    def _open_csv(self) -> None:
        try:
            self._fh = open(self.path, encoding="utf-8-sig", newline="")  # noqa: SIM115 - closed by close()
            while True:
                line = self._fh.readline(MAX_LINE)
                self._line += 1
                if not line:
                    raise LogFormatError(
                        f"{self.path}: no header line of column names (expected e.g. {','.join(COLUMNS[:4])})")
                if len(line) >= MAX_LINE:
                    raise LogFormatError(f"{self.path}: line {self._line} is longer than {MAX_LINE} characters; not a log")
                if line.startswith("#") or not line.strip():
                    body = line.lstrip("#").strip()
                    if ":" in body:
                        k, _, val = body.partition(":")
                        self.meta[k.strip()] = val.strip()
                    continue
                raw = [c.strip() for c in line.split(",")]
                if any(not c for c in raw):
                    raise LogFormatError(f"{self.path}: the header line {line.rstrip()!r} must name each column once, "
                                         "comma separated")
                self.names = _lower_names(raw, str(self.path), line.rstrip())
                return
        except UnicodeDecodeError as exc:
            self.close()
            raise LogFormatError(f"cannot read log file {self.path}: {exc}") from None
        except BaseException:
            self.close()
            raise

    def chunks(self, columns: list[str] | None = None, rows: int = CHUNK_ROWS) -> Iterator[dict[str, np.ndarray]]:
        """The rows, ``rows`` at a time, as float arrays by column (``columns``: those only, default all)."""
        want = self.names if columns is None else columns
        if self._npz is not None:
            arrays = {}
            for n in want:
                try:
                    arrays[n] = np.asarray(self._npz[self._npz_keys[self.names.index(n)]], float).reshape(-1)
                except (OSError, ValueError) as exc:
                    raise LogFormatError(f"{self.path}: column {n} is not a float array ({exc})") from None
            if len({a.size for a in arrays.values()}) > 1:
                raise LogFormatError(f"{self.path}: the columns have different lengths")
            total = next(iter(arrays.values())).size if arrays else 0
            for a in range(0, total, rows):
                yield {n: x[a:a + rows] for n, x in arrays.items()}
            return
        yield from self._csv_chunks(want, rows)

    def _csv_chunks(self, want: list[str], rows: int) -> Iterator[dict[str, np.ndarray]]:
        if self._fh is None:  # closed
            return
        idx = [self.names.index(n) for n in want]
        ncols = len(self.names)
        while True:
            try:
                lines = list(itertools.islice(self._fh, rows))
            except UnicodeDecodeError as exc:
                raise LogFormatError(f"cannot read log file {self.path}: {exc}") from None
            if not lines:
                return
            first = self._line
            self._line += len(lines)
            data = [ln for ln in lines if ln.strip() and not ln.lstrip().startswith("#")]
            if not data:
                continue
            if any(ln.count(",") != ncols - 1 for ln in data):
                raise LogFormatError(f"{self.path}: {_row_error(lines, ncols, first)}")
            try:
                block = np.loadtxt(io.StringIO("".join(data)), delimiter=",", ndmin=2, dtype=float, usecols=idx)
            except ValueError:
                raise LogFormatError(f"{self.path}: {_row_error(lines, ncols, first)}") from None
            yield {n: block[:, j].copy() for j, n in enumerate(want)}

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None
        if self._npz is not None:
            self._npz.close()
            self._npz = None

    def __enter__(self) -> LogStream:
        return self

    def __exit__(self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None) -> None:
        self.close()


def _lower_names(raw: list[str], where: str, line: str = "") -> list[str]:
    names = [c.lower() for c in raw]
    if len(set(names)) != len(names):
        shown = f"the header line {line!r}" if line else "the column names"
        raise LogFormatError(f"{where}: {shown} must name each column once (names are case-insensitive)")
    return names


def open_log(path: str | Path) -> LogStream:
    """Open a log for reading in chunks (see :class:`LogStream`)."""
    return LogStream(path)


def write_npz(log: BenchLog, path: str | Path) -> None:
    """Write ``log`` atomically as an uncompressed ``.npz`` (see the module docstring)."""
    from .._io import write_atomic

    check_writable(path, "--log")
    buf = io.BytesIO()
    arrays = {k: np.asarray(v, float) for k, v in log.columns.items()}
    np.savez(buf, __meta__=np.array(json.dumps(dict(log.meta))), **arrays)
    write_atomic(path, buf.getvalue(), "--log")
