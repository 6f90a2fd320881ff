"""The package's size and model-branch limits (issue 14): small modules and functions, one loop interface.

* No module over :data:`MAX_MODULE_LINES` lines and no function over :data:`MAX_FUNCTION_LINES`, except where
  the function says why: a ``# long: ...`` comment at the top of its body, or a docstring sentence with
  "although long:". The largest modules are printed (``-s``).
* At most :data:`MAX_MODEL_BRANCHES` places outside the loop modules branch on the model
  (``isinstance(..., SampledLoop)``, ``... model == / != ...``), each with a comment on its line or the line
  before saying why: consumers take a :class:`~sea_tune.analysis.loops.Loop` and never ask which one it is.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "sea_tune"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60
MAX_MODEL_BRANCHES = 3
#: the modules that define the two loop types, where telling them apart is their job
LOOP_MODULES = {"analysis/loops.py", "analysis/sampled.py"}
BRANCH = re.compile(r"isinstance\([^)]*SampledLoop\b|\bmodel\s*[!=]=|[!=]=\s*\S*\bmodel\b|\.model\s+(not\s+)?in\b")


def _sources() -> dict[str, str]:
    return {str(p.relative_to(PKG)): p.read_text() for p in sorted(PKG.rglob("*.py"))}


def _long_functions(src: str) -> list[tuple[int, str]]:
    out = []
    for node in ast.walk(ast.parse(src)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            n = node.end_lineno - node.lineno + 1
            if n <= MAX_FUNCTION_LINES:
                continue
            doc = ast.get_docstring(node) or ""
            first = node.body[0]
            start = first.end_lineno if doc else node.lineno
            lines = src.splitlines()[start: start + 3]
            if "although long:" not in doc and not any(ln.strip().startswith("# long:") for ln in lines):
                out.append((n, node.name))
    return out


def test_no_module_or_function_over_the_limits():
    sizes = sorted(((len(s.splitlines()), m) for m, s in _sources().items()), reverse=True)
    print("largest modules:", sizes[:5])
    over = [(n, m) for n, m in sizes if n > MAX_MODULE_LINES]
    assert not over, f"modules over {MAX_MODULE_LINES} lines: {over}"
    funcs = sorted(((n, f"{m}::{f}") for m, s in _sources().items() for n, f in _long_functions(s)), reverse=True)
    assert not funcs, f"functions over {MAX_FUNCTION_LINES} lines without a '# long:' comment: {funcs}"


def model_branches() -> list[tuple[str, int, str]]:
    """Every line outside the loop modules that branches on the model: (module, line number, text)."""
    out = []
    for m, src in _sources().items():
        if m in LOOP_MODULES:
            continue
        for i, line in enumerate(src.splitlines(), 1):
            code = line.split("#", 1)[0]
            if BRANCH.search(code):
                out.append((m, i, line.strip()))
    return out


def test_at_most_three_places_branch_on_the_model_each_saying_why():
    got = model_branches()
    print("model branches:", got)
    assert len(got) <= MAX_MODEL_BRANCHES, got
    for m, i, _ in got:
        lines = _sources()[m].splitlines()
        assert "#" in lines[i - 1] or lines[i - 2].strip().startswith("#"), f"{m}:{i} branches on the model without saying why"


def test_the_branch_counter_sees_what_it_counts():
    for text in ("if isinstance(loop, SampledLoop):", "x = a if r.model == 'ideal' else b", "if 'ideal' != front.model:",
                 "return [b for b in chain if r.model in b.models]"):
        assert BRANCH.search(text), text
    assert not BRANCH.search("self.model_name = 3")


def test_the_architecture_page_lists_every_module():
    page = (PKG.parent / "docs" / "architecture.md").read_text()
    missing = [m for m in _sources() if f"`{m}`" not in page]
    assert not missing, f"docs/architecture.md does not list: {missing}"
