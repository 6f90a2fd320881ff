"""Layer 7, figures and documents: reads results, computes nothing (:mod:`.figures`).

The package is also callable: ``sea_tune.report(loop, problem)`` is the
deprecated name of :func:`sea_tune.summarize` (the analysis summary), kept
for one release. Making the module itself callable lets ``sea_tune.report``
be this package and that function at once, whatever was imported first.
"""

from __future__ import annotations

import sys
import types
import warnings
from typing import Any


class _CallableModule(types.ModuleType):
    """The package's module type: calling it is :func:`sea_tune.summarize`, with a DeprecationWarning."""

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        warnings.warn("sea_tune.report(loop, problem) is deprecated; use sea_tune.summarize(loop, problem)",
                      DeprecationWarning, stacklevel=2)
        from ..analysis.summary import summarize  # loaded on the first call: importing the package costs nothing

        return summarize(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
