"""A report written as one folder, atomically: built in a temporary sibling, then renamed into place.

Readers see no folder, the old one, or the whole new one: never a part. On
any failure, and on an interrupt (the CLI's SIGINT and SIGTERM raise in the
main thread, where this runs), the temporary folder is removed as the
exception passes. An existing folder is replaced only with ``force``, and
only if it is a report itself (it holds ``index.html``) or empty: ``--force``
never deletes a folder of other files.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path

from .._io import os_reason
from ..errors import OutputError

#: the files that make a folder a report (what ``force`` may replace)
MARKER = "index.html"


def check_report_dir(path: str | os.PathLike[str], force: bool = False, field: str = "--report") -> Path:
    """Check, before any work, that ``path`` can become the report's folder; returns it, absolute.

    Raises
    ------
    OutputError
        The path is empty; it exists and ``force`` is not given, or is not
        a folder, or is a folder that is not a report and not empty; or
        its parent folder is missing or not writable.
    """
    text = os.fspath(path)
    if not text or "\0" in text:
        raise OutputError(f"{field}: {text!r} is not a usable folder path; give a new folder's name such as report/")
    target = Path(os.path.abspath(text))
    if os.path.lexists(target):
        if not force:
            raise OutputError(f"{field}: {text} already exists; add --force to replace it, or choose a new folder")
        if target.is_symlink() or not target.is_dir():
            raise OutputError(f"{field}: {text} exists and is not a folder; --force replaces only an earlier report's folder")
        try:
            entries = os.listdir(target)
        except OSError as exc:
            raise OutputError(f"{field}: cannot look into {text}: {os_reason(exc)}") from None
        if entries and MARKER not in entries:
            raise OutputError(f"{field}: {text} is a folder of other files (no {MARKER}); --force replaces only an "
                              "earlier report, choose a new folder")
    parent = target.parent
    if not parent.is_dir():
        raise OutputError(f"{field}: folder {parent} does not exist; create it or choose another path")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(f"{field}: folder {parent} is not writable; choose another path")
    try:  # what access() cannot tell (root, a read-only or virtual file system): make a folder there, and remove it
        os.rmdir(tempfile.mkdtemp(prefix=f".{target.name[:200]}.", suffix=".probe", dir=parent))
    except OSError as exc:
        raise OutputError(f"{field}: cannot make a folder in {parent}: {os_reason(exc)}; choose another path") from None
    return target


def write_files(files: Mapping[str, bytes], path: str | os.PathLike[str], force: bool = False,
                field: str = "--report") -> Path:
    """Write ``files`` (name to bytes) as the folder ``path``, atomically (see the module docstring); returns it."""
    target = check_report_dir(path, force, field)
    tmp: Path | None = None
    old: Path | None = None
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name[:200]}.", suffix=".tmp", dir=target.parent))
        os.chmod(tmp, 0o777 & ~_umask())  # a folder's usual mode, not mkdtemp's private 0700
        for name, data in files.items():
            if os.sep in name or name.startswith("."):
                raise OutputError(f"{field}: {name!r} is not a file name a report may hold")
            with open(tmp / name, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
        if os.path.lexists(target):  # force, checked above: move the old report aside, then the new one in
            check_report_dir(path, force, field)  # again, just before the rename: it may have changed meanwhile
            old = Path(tempfile.mkdtemp(prefix=f".{target.name[:200]}.", suffix=".old", dir=target.parent))
            os.replace(target, old)  # onto the empty folder just made: a rename, atomic
            try:
                os.replace(tmp, target)
            except OSError:
                os.replace(old, target)  # put the old report back
                old = None
                raise
        else:
            os.rename(tmp, target)
        tmp = None
    except OSError as exc:
        raise OutputError(f"{field}: cannot write {target}: {os_reason(exc)}; no report was written"
                          + (" (the old one is unchanged)" if os.path.lexists(target) else "")) from None
    finally:
        for leftover in (tmp, old):
            if leftover is not None:
                shutil.rmtree(leftover, ignore_errors=True)
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
