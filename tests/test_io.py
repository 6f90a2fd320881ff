"""Atomic result files: regular files only, symlinks followed, modes kept, nothing half-written."""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

import pytest
from paths import ROOT_ONLY, listing, special_files

from sea_tune import _io
from sea_tune._io import check_writable, write_atomic
from sea_tune.errors import OutputError


def test_new_file_gets_the_umask_mode(tmp_path, umask):
    umask(0o027)
    write_atomic(tmp_path / "r.json", "{}\n")
    assert stat.S_IMODE(os.stat(tmp_path / "r.json").st_mode) == 0o640
    umask(0o022)
    write_atomic(tmp_path / "s.json", "{}\n")
    assert stat.S_IMODE(os.stat(tmp_path / "s.json").st_mode) == 0o644
    assert listing(tmp_path) == ["r.json", "s.json"]


@pytest.mark.parametrize("mode", [0o644, 0o600, 0o640, 0o664])
def test_existing_file_keeps_its_mode(tmp_path, umask, mode):
    umask(0o077)  # a new file would be 0600: only the old mode can give the answer
    p = tmp_path / "r.json"
    p.write_text("old\n")
    os.chmod(p, mode)
    write_atomic(p, "new\n")
    assert p.read_text() == "new\n"
    assert stat.S_IMODE(os.stat(p).st_mode) == mode


def test_symlink_is_followed_and_kept(tmp_path):
    real = tmp_path / "runs" / "a.json"
    real.parent.mkdir()
    real.write_text("old\n")
    os.chmod(real, 0o644)
    link = tmp_path / "latest.json"
    link.symlink_to(Path("runs") / "a.json")
    assert write_atomic(link, "new\n") == real
    assert link.is_symlink() and os.readlink(link) == str(Path("runs") / "a.json")
    assert real.read_text() == "new\n" and stat.S_IMODE(os.stat(real).st_mode) == 0o644
    assert listing(tmp_path) == ["latest.json", "runs"] and listing(real.parent) == ["a.json"]


def test_dangling_symlink_creates_its_target(tmp_path):
    link = tmp_path / "latest.json"
    link.symlink_to("a.json")
    write_atomic(link, "new\n")
    assert link.is_symlink() and (tmp_path / "a.json").read_text() == "new\n"


def test_symlink_loop_is_refused(tmp_path):
    (tmp_path / "a").symlink_to("b")
    (tmp_path / "b").symlink_to("a")
    with pytest.raises(OutputError, match=r"--out: cannot use .*a .*\(ELOOP\)"):
        check_writable(tmp_path / "a", "--out")


KIND = {"fifo": stat.S_ISFIFO, "socket": stat.S_ISSOCK, "symlink": stat.S_ISFIFO, "device": stat.S_ISCHR}
WORDS = {"fifo": "a FIFO", "socket": "a socket", "symlink": r"link \(a symlink to .*fifo\) is a FIFO", "device": "a character device"}


@pytest.mark.parametrize("kind", ["fifo", "socket", "symlink", pytest.param("device", marks=ROOT_ONLY)])
def test_special_files_are_refused_and_left_alone(tmp_path, kind):
    path = special_files(tmp_path)[kind]
    before = listing(tmp_path)
    for call in (lambda: check_writable(path, "--out"), lambda: write_atomic(path, "{}\n", "--out")):
        with pytest.raises(OutputError, match=WORDS[kind] + ".*only regular files are written"):
            call()
    assert KIND[kind](os.stat(path).st_mode)
    assert listing(tmp_path) == before


def test_folder_is_refused(tmp_path):
    with pytest.raises(OutputError, match=r"is a folder; give a file name such as .*result\.json"):
        write_atomic(tmp_path, "{}\n")
    with pytest.raises(OutputError, match=r"folder .*nope does not exist"):
        write_atomic(tmp_path / "nope" / "r.json", "{}\n")


def test_unusable_path_string():
    with pytest.raises(OutputError, match="is not a usable file path"):
        check_writable("a\0b", "--out")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write read-only files and folders")
def test_read_only_file_and_folder(tmp_path):
    p = tmp_path / "r.json"
    p.write_text("old\n")
    os.chmod(p, 0o444)
    with pytest.raises(OutputError, match=r"is read-only \(mode 0444\)"):
        write_atomic(p, "new\n")
    sub = tmp_path / "ro"
    sub.mkdir()
    os.chmod(sub, 0o555)
    with pytest.raises(OutputError, match="is not writable"):
        write_atomic(sub / "r.json", "new\n")


def failing(name: str, exc: BaseException):
    """``os.write`` or ``os.fsync`` failing on our file, not on stdin, stdout or stderr."""
    real = getattr(os, name)

    def fake(fd, *a):
        if fd > 2:
            raise exc
        return real(fd, *a)
    return fake


def refuse(*a, **k):
    raise PermissionError(errno.EACCES, "Permission denied")


ENOSPC = OSError(errno.ENOSPC, "No space left on device")
WRITE_FAILURES = {
    # case: (module, attribute, replacement, error raised, message)
    "full disk in write": (os, "write", failing("write", ENOSPC), OutputError, r"No space left on device \(ENOSPC\)"),
    "full disk in fsync": (os, "fsync", failing("fsync", ENOSPC), OutputError, r"No space left on device \(ENOSPC\)"),
    "quota": (os, "write", failing("write", OSError(errno.EDQUOT, "Disk quota exceeded")), OutputError, r"Disk quota exceeded \(EDQUOT\)"),
    "I/O error": (os, "fsync", failing("fsync", OSError(errno.EIO, "Input/output error")), OutputError, r"Input/output error \(EIO\)"),
    # permissions simulated where the temporary file is made or renamed, so that they show as root too
    "permission to create": (_io, "_create_temp", refuse, OutputError, r"Permission denied \(EACCES\)"),
    "permission to rename": (os, "replace", refuse, OutputError, r"Permission denied \(EACCES\)"),
    "interrupt": (os, "fsync", failing("fsync", KeyboardInterrupt()), KeyboardInterrupt, ""),
}


@pytest.mark.parametrize("case", list(WRITE_FAILURES))
def test_failed_write_names_path_and_reason_and_leaves_old_file(tmp_path, monkeypatch, case):
    module, attr, fake, error, reason = WRITE_FAILURES[case]
    p = tmp_path / "r.json"
    p.write_text("old\n")
    monkeypatch.setattr(module, attr, fake)
    match = rf"^--out: cannot write {p}: {reason}; this file was not written \(an old one is unchanged\)$" if error is OutputError else None
    with pytest.raises(error, match=match):
        write_atomic(p, "new\n", "--out")
    monkeypatch.undo()
    assert p.read_text() == "old\n"
    assert listing(tmp_path) == ["r.json"]  # no temporary file left


def test_kind_checked_again_at_write_time(tmp_path, monkeypatch):
    """A path that becomes a FIFO while the text is written is still refused, and stays a FIFO."""
    p = tmp_path / "r.json"
    p.write_text("old\n")
    real_fsync = os.fsync

    def swap(fd):
        real_fsync(fd)
        if fd > 2 and not stat.S_ISFIFO(os.lstat(p).st_mode):
            p.unlink()
            os.mkfifo(p)
    monkeypatch.setattr(os, "fsync", swap)
    with pytest.raises(OutputError, match="is a FIFO"):
        write_atomic(p, "new\n")
    assert stat.S_ISFIFO(os.lstat(p).st_mode) and listing(tmp_path) == ["r.json"]
