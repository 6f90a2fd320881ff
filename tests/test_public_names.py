"""Every public name of ``sea_tune`` resolves and works, whatever was imported first.

Before issue 14, ``sea_tune.report`` was both the analysis summary (a function
loaded on first use) and the figures package: importing ``sea_tune.report.figures``
first bound the package to the name, and ``st.report(...)`` then raised
``TypeError: 'module' object is not callable``. The in-process public-names test
missed it, since it depends on import order; each order here runs in a fresh
interpreter.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

PROBE = """
import importlib, inspect, types, warnings
{first}
import sea_tune as st

for name in st.__all__:
    obj = getattr(st, name)
    if isinstance(obj, types.ModuleType):
        assert name == "report" and callable(obj), name
    elif inspect.isclass(obj) or inspect.isfunction(obj):
        assert getattr(importlib.import_module(obj.__module__), obj.__name__) is obj, name  # a real home
    else:
        assert obj, name  # the tables: CONTROLLERS, PAPER_CONTROLLERS, STATUSES
assert st.ControllerReport is st.LoopSummary
assert importlib.import_module("sea_tune.report.figures").plot_impact and callable(st.report)  # in any order

prob = st.default_problem().ideal()
loop = st.closed_loop("pd", prob, ideal=True)
assert isinstance(loop, st.Loop) and isinstance(loop.response(), st.FrequencyResponse)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    old = st.report(loop, prob)
assert [w.category for w in caught] == [DeprecationWarning], caught
new = st.summarize(loop, prob)
assert isinstance(new, st.LoopSummary) and old.to_dict() == new.to_dict()
assert st.analyze(prob, ["pd"]).controllers[0].to_dict() == new.to_dict()
print("ok")
"""


@pytest.mark.parametrize("first", ["import sea_tune.report.figures", "import sea_tune.report", ""],
                         ids=["figures-first", "report-first", "plain"])
def test_every_public_name_after_any_import(first):
    out = subprocess.run([sys.executable, "-c", PROBE.format(first=first)], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "ok", out.stderr[-3000:]


def test_importing_report_loads_nothing_heavy():
    """The callable package costs nothing at import: no matplotlib, not even the analysis."""
    probe = "import sys, sea_tune.report\nprint('matplotlib' in sys.modules, 'sea_tune.analysis' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["False", "False"]
