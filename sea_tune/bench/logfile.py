"""Reading bench logs in chunks (CSV or NumPy ``.npz``), and writing ``.npz``.

A long rig log does not fit in memory as text: ``identify`` reads it
:data:`CHUNK_ROWS` rows at a time (:meth:`LogStream.chunks`), so its memory
is bounded by a chunk and the longest single segment it identifies, not by
the file's length; between chunks a signal (Ctrl-C) is seen at once.

**Formats**, chosen by the file's extension:

* ``.npz`` (NumPy's archive, uncompressed): one float64 array per column,
  named as in the CSV, plus ``__meta__``, the comment lines' ``key: value``
  pairs as a JSON object. Exact, and about 40 times quicker to write and
  read than the CSV; read without pickles (``allow_pickle=False``);
* anything else is the CSV of :mod:`.logs`.

Column names are case-insensitive in both: they are read in lower case.
"""

from __future__ import annotations

import io
import itertools
import json
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np

from .logs import COLUMNS, BenchLog, LogFormatError, _row_error

__all__ = ["CHUNK_ROWS", "LogStream", "open_log", "write_npz"]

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
    from .._io import check_writable, write_atomic

    check_writable(path, "--log")
    buf = io.BytesIO()
    arrays = {k: np.asarray(v, float) for k, v in log.columns.items()}
    np.savez(buf, __meta__=np.array(json.dumps(dict(log.meta))), **arrays)
    write_atomic(path, buf.getvalue(), "--log")
