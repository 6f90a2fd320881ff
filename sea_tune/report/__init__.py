"""Layer 7, reports and figures: reads results, computes nothing they do not already hold.

``sea_tune.report(result, "DIR")`` writes a result's report as one folder
(``index.html`` with every figure inline, ``report.md``, and each figure as
SVG and PNG); each figure is also a function returning a matplotlib Figure,
for a notebook: ``sea_tune.report.bode(result)``, ``.impedance``, ``.re_z``,
``.noise``, ``.nyquist``, ``.fronts``, ``.spread``, ``.worst_impedance``,
``.identification``, ``.traces``, ``.impact``. :func:`build` returns the
:class:`~.document.Report` value itself (figures, tables, metadata), whose
renderers give the HTML, the Markdown and each figure's SVG and PNG.

Modules: :mod:`.style` (colours, line styles, labels), :mod:`.data` (what is
drawn), :mod:`.frequency` and :mod:`.studies` (the figures), :mod:`.tables`,
:mod:`.document` (the value and its renderers), :mod:`.assemble` (the registry
of figure builders), :mod:`.folder` (the atomic folder), :mod:`.figures` (the
bench's ``--plot`` figures) and :mod:`.gallery` (the README's figures).

The package is callable. Called with a folder as its second argument it
writes a report; the old call ``sea_tune.report(loop, problem)``, the
deprecated name of :func:`sea_tune.summarize`, still returns the summary
with a DeprecationWarning for one more release, told apart by its second
argument (a :class:`~sea_tune.model.problem.Problem`, never a path).
"""

from __future__ import annotations

import os
import sys
import types
import warnings
from typing import Any

#: the figure functions, each ``name(result, problem=None) -> matplotlib Figure`` (see :data:`.assemble.FIGURES`)
FIGURE_NAMES = ("bode", "impedance", "re_z", "noise", "nyquist", "fronts", "spread", "worst_impedance",
                "identification", "traces", "impact")


def write(result: Any, directory: str | os.PathLike[str], *, problem: Any = None, gains: Any = None,
          force: bool = False, command: str = "") -> Any:
    """Write the report of ``result`` as the folder ``directory``, atomically; returns the :class:`~.document.Report`.

    Parameters
    ----------
    result : object
        What :func:`sea_tune.analyze`, :func:`~sea_tune.solve` (one or a
        list), :func:`~sea_tune.front`, :func:`~sea_tune.robustness` or
        :func:`~sea_tune.bench.experiments.simulate` returned.
    directory : str or PathLike
        The folder to create. An existing one is refused unless ``force``,
        and even then only an earlier report (or an empty folder) is replaced.
    problem : Problem, optional
        The problem the result was computed on (default: the built-in one).
    gains : Gains, optional
        A simulation's gains (default: the analytic tuning, as ``simulate``'s).
    force : bool
    command : str
        The command line, recorded in the report's metadata.

    Raises
    ------
    ParameterError
        matplotlib is missing (``pip install 'sea_tune[plot]'``), or the
        result is not one a report is made of.
    OutputError
        The folder cannot be written (see :func:`.folder.check_report_dir`).
    """
    from .assemble import build_report
    from .folder import check_report_dir, write_files

    check_report_dir(directory, force, "directory")  # before any drawing
    rep = build_report(result, problem, gains=gains, command=command)
    write_files(rep.files(), directory, force, "directory")
    return rep


def build(result: Any, problem: Any = None, *, gains: Any = None, command: str = "") -> Any:
    """The :class:`~.document.Report` of ``result`` (see :func:`write`), not written anywhere."""
    from .assemble import build_report

    return build_report(result, problem, gains=gains, command=command)


def __getattr__(name: str) -> Any:
    """The figure functions, made on first use (matplotlib loads only when one draws)."""
    if name in FIGURE_NAMES:
        from .assemble import figure

        def draw(result: Any, problem: Any = None) -> Any:
            return figure(name, result, problem)

        draw.__name__ = draw.__qualname__ = name
        draw.__doc__ = f"The report's {name!r} figure of ``result`` (a matplotlib Figure); see :func:`sea_tune.report.build`."
        globals()[name] = draw
        return draw
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _CallableModule(types.ModuleType):
    """The package's module type: calling it writes a report, or (old use) is :func:`sea_tune.summarize`."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        if len(args) >= 2 and isinstance(args[1], (str, os.PathLike)):
            return write(*args, **kwargs)
        if "directory" in kwargs:
            return write(*args, **kwargs)
        warnings.warn("sea_tune.report(loop, problem) is deprecated; use sea_tune.summarize(loop, problem). "
                      "sea_tune.report(result, 'DIR') writes a report", DeprecationWarning, stacklevel=2)
        from ..analysis.summary import summarize  # loaded on the first call: importing the package costs nothing

        return summarize(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
