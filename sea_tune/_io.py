"""File output and JSON helpers: atomic writes of regular files, JSON-safe values.

The output rules, shared by every command that writes a file:

* only regular files are written. An existing folder, FIFO, socket or device
  is refused (:class:`~sea_tune.errors.OutputError`), so ``--out /dev/null``
  never turns the device into a file;
* a symlink is followed: the file it points to (through any chain of links)
  is replaced atomically and the link itself stays. A dangling link creates
  its target, as the shell's ``>`` would;
* a new file gets the mode ``open()`` would give it (0666 less the umask);
  an existing file keeps its mode, and its owner where the OS allows;
* readers see the old file or the whole new one, never a part: the text goes
  to a temporary file in the same folder, is flushed to disk, then renamed
  over the target. On any failure (or an interrupt) the temporary file is
  removed and the old file is untouched.

The kind of the target is checked when :func:`check_writable` is called (the
CLI does so before a solve) and again just before the rename. A path swapped
for a FIFO between that check and the rename is a race no portable call
closes.
"""

from __future__ import annotations

import errno
import math
import os
import stat
from pathlib import Path
from typing import Any

import numpy as np

from .errors import OutputError, ParameterError


def json_safe(x: Any) -> Any:
    """Nested dicts/lists with numpy floats made plain and non-finite floats made ``None`` (JSON null)."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, np.floating):
        x = float(x)
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x



#: characters a comment line of a written file may carry as they are: no comment terminator (``*/``), no
#: backslash (a line continuation), no ``?`` (a trigraph's start), no ``#`` or quote, no newline or NUL
COMMENT_SAFE = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789 _.,:;=+()[]-")
#: longest text a comment carries from input, characters (the rest is cut and marked)
COMMENT_MAX = 160


def comment_text(text: Any, limit: int = COMMENT_MAX) -> str:
    """``text`` made safe for one comment line of a C header or a CSV log.

    Characters of :data:`COMMENT_SAFE` pass; every other one becomes ``~XX``
    per UTF-8 byte (``~`` itself included), so nothing from input can end the
    comment, start a line or a preprocessor directive, or continue a line.
    Input beyond ``limit`` characters is cut, marked ``~..``.
    """
    s = str(text)
    cut = len(s) > limit
    out = "".join(c if c in COMMENT_SAFE else "".join(f"~{b:02X}" for b in c.encode("utf-8", "replace"))
                  for c in s[:limit])
    return out + ("~.." if cut else "")

#: what a path is, for the messages, when it is not a regular file
_KINDS = {
    stat.S_IFDIR: "a folder",
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFSOCK: "a socket",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
}


def read_user_text(path: str | Path, what: str, error: type[Exception] = ParameterError) -> str:
    """The text of a file a user named, or ``error`` with a one-line reason (``what`` names the file's role)."""
    p = Path(path)
    try:
        return p.read_text("utf-8")
    except FileNotFoundError:
        raise error(f"{what} {p} not found; check the path") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"cannot read {what} {p}: {exc}") from None


def os_reason(exc: OSError) -> str:
    """``"No space left on device (ENOSPC)"``: the OS's words and the errno name."""
    name = errno.errorcode.get(exc.errno or 0)
    words = exc.strerror or str(exc)
    return f"{words} ({name})" if name else words


def _describe(path: Path, target: Path) -> str:
    return f"{path} (a symlink to {target})" if path.is_symlink() else str(path)


def _existing(target: Path, path: Path, field: str) -> os.stat_result | None:
    """``os.stat`` of the target, None if absent; refuse anything but a regular file."""
    shown = _describe(path, target)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return None
    except OSError as exc:  # a symlink loop, a folder we may not search, ...
        raise OutputError(f"{field}: cannot use {shown}: {os_reason(exc)}; choose another path") from None
    kind = stat.S_IFMT(st.st_mode)
    if kind == stat.S_IFDIR:
        raise OutputError(f"{field}: {shown} is a folder; give a file name such as {path / 'result.json'}")
    if kind != stat.S_IFREG:
        what = _KINDS.get(kind, "not a regular file")
        raise OutputError(f"{field}: {shown} is {what}; only regular files are written, give a file path")
    return st


def check_writable(path: str | Path, field: str = "path") -> Path:
    """Check that ``path`` can take a result file, before any work is done.

    Parameters
    ----------
    path : str or Path
        The file to write. A symlink is followed to the file it names.
    field : str
        How the messages name the setting (``"--out"`` for the CLI).

    Returns
    -------
    Path
        The absolute path of the file that a write replaces (the symlink's
        target for a symlink).

    Raises
    ------
    OutputError
        The path is a folder, FIFO, socket or device, a read-only file, or
        in a folder that is missing or not writable.
    """
    try:
        p = Path(path)
        target = Path(os.path.realpath(p))  # every link in the chain followed; a dangling one names the file to create
    except (TypeError, ValueError) as exc:  # an embedded NUL byte, a non-path
        raise OutputError(f"{field}: {path!r} is not a usable file path ({exc})") from None
    st = _existing(target, p, field)
    if st is not None and not os.access(target, os.W_OK):
        raise OutputError(
            f"{field}: {_describe(p, target)} is read-only (mode {stat.S_IMODE(st.st_mode):04o}); make it writable or choose another path"
        )
    folder = target.parent
    if not folder.is_dir():
        raise OutputError(f"{field}: folder {folder} does not exist; create it or choose another path")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise OutputError(f"{field}: folder {folder} is not writable; choose another path")
    return target


def _create_temp(target: Path) -> tuple[int, Path]:
    """A new file next to ``target``, created with mode 0666 so that the umask applies as for ``open()``."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    stem = target.name[:200]  # room for the suffix within the usual 255-byte name limit
    for _ in range(100):
        tmp = target.with_name(f".{stem}.{os.urandom(4).hex()}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(errno.EEXIST, "no free temporary file name", str(target.parent))


def _keep_owner_and_mode(fd: int, old: os.stat_result) -> None:
    os.fchmod(fd, stat.S_IMODE(old.st_mode))
    if (old.st_uid, old.st_gid) != (os.geteuid(), os.getegid()):
        try:  # only root may give a file away; a user may still keep its group
            os.fchown(fd, old.st_uid, old.st_gid)
        except PermissionError:
            try:
                os.fchown(fd, -1, old.st_gid)
            except PermissionError:
                pass


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def write_atomic(path: str | Path, text: str | bytes, field: str = "path") -> Path:
    """Write ``text`` (UTF-8; or bytes, as they are) to ``path`` so that readers see the old file or the whole new one.

    The rules are those of the module docstring: regular files only, a
    symlink is followed, a new file gets the umask's mode and an existing one
    keeps its own, and nothing is left behind on failure.

    Parameters
    ----------
    path : str or Path
        The file to write.
    text : str or bytes
        Its whole content (a figure's bytes, for instance).
    field : str
        How the messages name the setting (``"--out"`` for the CLI).

    Returns
    -------
    Path
        The file written (the symlink's target for a symlink).

    Raises
    ------
    OutputError
        The path is refused (see :func:`check_writable`), or writing failed
        (a full disk, a permission, an I/O error); the message names the
        path and the operating system's reason. The old file, if any, is
        untouched.
    """
    target = check_writable(path, field)
    p = Path(path)
    data = text.encode("utf-8") if isinstance(text, str) else bytes(text)
    tmp: Path | None = None
    try:
        old = _existing(target, p, field)
        fd, tmp = _create_temp(target)
        try:
            if old is not None:
                _keep_owner_and_mode(fd, old)
            _write_all(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        _existing(target, p, field)  # again, just before the rename: it may have changed meanwhile
        os.replace(tmp, target)
        tmp = None
    except OSError as exc:
        raise OutputError(f"{field}: cannot write {_describe(p, target)}: {os_reason(exc)}; nothing was written") from None
    finally:
        if tmp is not None:  # a failure or an interrupt: leave no temporary file behind
            try:
                os.unlink(tmp)
            except OSError:
                pass
    _sync_folder(target.parent)
    return target


def _sync_folder(folder: Path) -> None:
    """Make the rename itself durable; best effort, as not every file system can sync a folder."""
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
