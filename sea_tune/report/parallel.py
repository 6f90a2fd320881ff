"""Figures rendered in a second process while this one renders others: the CLI's ``--report`` on two cores.

A report's figures are drawn twice, once per format (SVG and PNG), and each
draw is pure Python holding the GIL, so a thread would not overlap them. A
forked child shares the figures as they are (no pickling of matplotlib
objects), draws one format and sends the bytes back through a pipe, while
the parent draws the other: the same files, about 0.4 s sooner when a core
is idle. Fork is used only where it is safe and pays: on Linux, when no
other thread runs (a fork copies one thread, and a lock another thread holds
would stay held in the child: a web service or a notebook renders serially),
and when a core is idle (:func:`can_fork`). Any failure of the
child (it died, was killed, or sent nothing) makes the parent render
those figures itself; an exception in the parent (an interrupt) kills and
reaps the child as it passes.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from .._fork import Child, can_fork, fork_child

#: the child's figures come back within this (six PNGs take about 0.6 s), else it is killed and the caller draws them, s
RESULT_TIMEOUT_S = 60.0

__all__ = ["Forked", "can_fork"]


class Forked:
    """``render(item)`` for each of ``items``, in a forked child; :meth:`result` collects the bytes, by key.

    Use as a context manager: leaving the block kills the child if it still
    runs (an exception in the parent) and always reaps it.
    """

    def __init__(self, items: Sequence[tuple[str, Any]], render: Callable[[Any], bytes]) -> None:
        self._child: Child | None = None
        if not items or not can_fork():
            return
        self._child = fork_child(lambda: {key: render(item) for key, item in items})  # None: the caller draws them

    @property
    def pid(self) -> int | None:
        """The child's process id while it is not reaped, else None."""
        return None if self._child is None else self._child.pid

    def result(self) -> dict[str, bytes]:
        """The child's bytes by key; ``{}`` if there is no child or it failed (the caller renders them itself)."""
        return {} if self._child is None else self._child.result(RESULT_TIMEOUT_S)

    def __enter__(self) -> Forked:
        return self

    def __exit__(self, *exc: object) -> None:
        if self._child is not None:
            self._child.close()
