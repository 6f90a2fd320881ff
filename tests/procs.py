"""Processes seen through /proc (Linux), for the tests of forked children: none may outlive or escape its parent."""

from __future__ import annotations

import os
from pathlib import Path


def _stat(pid: int | str) -> list[str] | None:
    """The fields of ``/proc/PID/stat`` after the command name (state first, then the parent's pid); None if gone."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def children_of(pid: int) -> list[int]:
    """The child processes of ``pid``."""
    return [int(d.name) for d in Path("/proc").iterdir()
            if d.name.isdigit() and (f := _stat(d.name)) is not None and f[1] == str(pid)]


def running(pid: int) -> bool:
    """The process exists and is not a zombie (a dead child not yet reaped by its new parent)."""
    f = _stat(pid)
    return f is not None and f[0] != "Z"


def gone(pid: int) -> bool:
    """This process's child ``pid`` has been reaped (it is no child of ours any more)."""
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False
