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
import json
import math
import os
import stat
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ._validate import LIMITS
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


def read_user_bytes(path: str | Path, what: str, error: type[Exception] = ParameterError,
                    max_bytes: int | None = None) -> bytes:
    """The bytes of a file a user named, or ``error`` with a one-line reason (``what`` names the file's role).

    With ``max_bytes``, at most that many bytes are read: a larger file, or an
    endless one (``/dev/zero``, a pipe that never closes its end), is refused
    naming the limit instead of filling the memory.
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh:
            if max_bytes is None:
                return fh.read()
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise error(f"{what} {p} not found; check the path") from None
    except (OSError, ValueError) as exc:  # a folder, a permission, a NUL byte in the path
        raise error(f"cannot read {what} {p}: {os_reason(exc) if isinstance(exc, OSError) else exc}") from None
    if len(data) > max_bytes:
        raise error(f"{what} {p} is larger than {max_bytes:,} bytes, the supported input file size "
                    "(limit 'input_bytes' of sea_tune._validate.LIMITS); give the file itself, not a device or a stream")
    return data


def read_user_text(path: str | Path, what: str, error: type[Exception] = ParameterError,
                   max_bytes: int | None = None) -> str:
    """The UTF-8 text of a file a user named (see :func:`read_user_bytes`), or ``error`` with a one-line reason."""
    data = read_user_bytes(path, what, error, max_bytes)
    try:  # newlines as text mode reads them (universal newlines)
        return data.decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {path} is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                    "save it as UTF-8") from None


def nesting_depth(doc: Any) -> int:
    """How deeply dicts and lists nest in ``doc`` (a scalar: 0), counted without recursion."""
    deepest = 0
    stack = [(doc, 1)]
    while stack:
        x, d = stack.pop()
        if isinstance(x, dict):
            x = list(x.values())
        if isinstance(x, (list, tuple)):
            deepest = max(deepest, d)
            stack.extend((y, d + 1) for y in x)
    return deepest


def check_depth(doc: Any, where: str, error: type[Exception] = ParameterError) -> Any:
    """Return ``doc`` if its tables and lists nest at most ``LIMITS["nesting_depth"]`` deep, else raise ``error``."""
    top = int(LIMITS["nesting_depth"].high)
    if nesting_depth(doc) > top:
        raise error(too_deep_message(where, top))
    return doc


def too_deep_message(where: str, top: int | None = None) -> str:
    """The message for a document nested deeper than ``top`` levels (default ``LIMITS["nesting_depth"]``)."""
    top = int(LIMITS["nesting_depth"].high) if top is None else top
    return (f"{where}: tables and lists nest more than {top} levels deep, the supported nesting depth "
            "(limit 'nesting_depth' of sea_tune._validate.LIMITS); no sea_tune file needs more")


def _parse_int(digits: str) -> int | float:
    # Python refuses to convert an integer of more than 4300 digits (a ValueError); as a float it is just
    # too large (inf), which the range checks then name with the key
    return int(digits) if len(digits) <= 300 else float(digits)


class DuplicateKeyError(ValueError):
    """A JSON object names one key twice (JSON parsers keep the last silently; a user's file means one)."""


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, val in pairs:
        if k in out:
            raise DuplicateKeyError(f"the key {comment_text(k, 40)!r} is given twice; keep one")
        out[k] = val
    return out


def parse_json(text: str, where: str, error: type[Exception] = ParameterError) -> Any:
    """Parse JSON text from a user's file, or raise ``error``: invalid JSON, too deep (see :func:`check_depth`)."""
    try:
        doc = json.loads(text, parse_int=_parse_int, object_pairs_hook=_no_duplicates)
    except RecursionError:
        raise error(too_deep_message(where)) from None
    except ValueError as exc:  # json.JSONDecodeError is one
        raise error(f"{where} is not valid JSON: {exc}") from None
    return check_depth(doc, where, error)


def os_reason(exc: OSError) -> str:
    """``"No space left on device (ENOSPC)"``: the OS's words and the errno name."""
    name = errno.errorcode.get(exc.errno or 0)
    words = exc.strerror or str(exc)
    return f"{words} ({name})" if name else words


def _describe(path: Path, target: Path) -> str:
    # islink and lexists: False on any OSError; a /proc link to "pipe:[N]" resolves to no real name, so none is shown
    return f"{path} (a symlink to {target})" if os.path.islink(path) and os.path.lexists(target) else str(path)


#: the longest file name (one path component) and whole path, bytes, that POSIX file systems commonly take
NAME_MAX = 255
PATH_MAX = 4096


def _check_shape(path: str | Path, field: str) -> Path:
    """The path as a Path if its text can name a file to write, else :class:`OutputError` naming ``field``."""
    try:
        text = os.fspath(path)
    except TypeError as exc:  # not a path at all
        raise OutputError(f"{field}: {path!r} is not a usable file path ({exc})") from None
    if isinstance(text, bytes):
        text = os.fsdecode(text)
    if text == "":
        raise OutputError(f"{field}: the path is empty; give a file name such as result.json")
    if "\0" in text:
        raise OutputError(f"{field}: {text!r} is not a usable file path (it holds a NUL byte)")
    if text.endswith(("/", os.sep)):  # "." and ".." name folders, which the kind check refuses as such
        raise OutputError(f"{field}: {text} is a directory path; give a file name such as "
                          f"{text.rstrip('/' + os.sep) or '.'}/result.json")
    longest = max(os.path.normpath(text).split(os.sep), key=lambda part: len(os.fsencode(part)))
    if len(os.fsencode(longest)) > NAME_MAX:
        raise OutputError(f"{field}: a file name of {len(os.fsencode(longest))} bytes is too long "
                          f"(ENAMETOOLONG: at most {NAME_MAX}); choose a shorter name")
    if len(os.fsencode(os.path.abspath(text))) >= PATH_MAX:
        raise OutputError(f"{field}: the path is too long (ENAMETOOLONG: at most {PATH_MAX - 1} bytes); choose a shorter one")
    return Path(text)


def _existing(target: Path, path: Path, field: str) -> os.stat_result | None:
    """``os.stat`` of the path, links followed; None if absent; refuse anything but a regular file.

    The user's path is what is stat'ed, not its ``realpath``: ``/dev/stdout``
    on a pipe is a link to ``pipe:[N]``, which ``realpath`` turns into a file
    name that does not exist, while the kernel's own lookup finds the pipe.
    """
    shown = _describe(path, target)
    try:
        st = os.stat(path)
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
        The path is empty, ends in a slash, or has a name too long for the
        file system; it is a folder, FIFO, socket or device (``/dev/stdout``
        on a pipe included), a read-only file, or in a folder that is
        missing or not writable.
    """
    p = _check_shape(path, field)
    try:
        target = Path(os.path.realpath(p))  # every link in the chain followed; a dangling one names the file to create
    except (TypeError, ValueError) as exc:  # a non-path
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


def _same_file(a: Path, b: str | Path) -> bool:
    """Whether ``b`` names the file ``a`` (a resolved path), through any link; False if ``b`` cannot be looked at."""
    try:
        if os.path.realpath(b) == str(a):
            return True
        return os.path.exists(a) and os.path.samefile(a, b)
    except (OSError, ValueError):
        return False


def check_outputs(outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None] = {}) -> None:
    """The pre-flight check of a command's outputs, before any work: each writable, none an input or another output.

    Parameters
    ----------
    outputs : mapping
        Option name (``"--out"``) to the path given, None for an option not
        given (an empty string is given, and refused).
    inputs : mapping
        Option name (``"--problem"``) to the path of a file the command
        reads, None if not given.

    Raises
    ------
    OutputError
        An output is refused by :func:`check_writable`, or names the same
        file as an input (after following symlinks) or as another output.
    """
    seen: dict[str, Path] = {}
    for field, path in outputs.items():
        if path is None:
            continue
        target = check_writable(path, field)
        for other, inp in [*inputs.items(), *seen.items()]:
            if inp is not None and _same_file(target, inp):
                role = "input" if other in inputs else "output"
                raise OutputError(f"{field}: {path} is also the {other} {role} ({inp}); writing it would "
                                  f"overwrite it, choose another path")
        seen[field] = target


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
    p = Path(os.fspath(path))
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
        raise OutputError(f"{field}: cannot write {_describe(p, target)}: {os_reason(exc)}; "
                          "this file was not written (an old one is unchanged)") from None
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
