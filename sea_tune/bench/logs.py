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
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
import numpy as np

from .._io import check_writable
from ..errors import SeaTuneError

__all__ = ["COLUMNS", "FORMAT", "BenchLog", "LogFormatError", "read_csv", "required_columns"]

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
            from .logfile import write_npz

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
        for k, v in self.meta.items():
            buf.write(f"# {k}: {v}\n")
        buf.write(",".join(names) + "\n")
        data = np.column_stack([np.asarray(self.columns[c], float) for c in names])
        np.savetxt(buf, data, fmt="%.17g", delimiter=",")
        write_atomic(path, buf.getvalue())


def read_csv(path: str | Path) -> BenchLog:
    """Read a whole log (CSV, or ``.npz`` by extension) into memory; :mod:`.logfile` streams one instead.

    Raises
    ------
    LogFormatError
        Unreadable file, no header, duplicate header names (case-insensitive),
        non-numeric or ragged rows (the message gives the line).
    """
    from .logfile import open_log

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

