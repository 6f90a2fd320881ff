"""The package's shape: no import cycles, imports only down the layers, no heavy import at start-up.

The import graph is read from the source (AST), so imports inside functions
and under ``TYPE_CHECKING`` count as much as module-level ones. Importing a
module also imports its parent packages, so those edges count too (the root
``sea_tune/__init__.py``, which re-exports the API, is the one exception).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "sea_tune"

#: layer of each top-level part of the package (see ../shared/DESIGN.md and sea_tune/__init__.py)
LAYERS = {
    "errors": 0, "status": 0, "units": 0, "_validate": 0, "_io": 0, "_fork": 0,
    "exact": 1,
    "model": 2, "problems": 2,
    "analysis": 3,
    "design": 4,
    "tuning": 5,
    "fronts": 6, "bench": 6, "export": 6,
    "report": 7,
    "cli": 8, "service": 8,
}
HEAVY = ("control", "casadi", "cvxpy", "matplotlib", "dask", "distributed", "numba", "fastapi", "uvicorn", "starlette")


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PKG.rglob("*.py"))}


def is_package(mod: str) -> bool:
    return MODULES.get(mod, Path()).name == "__init__.py"


def resolve(mod: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".") if is_package(mod) else mod.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(mod: str) -> set[str]:
    """Every sea_tune module that importing ``mod`` imports directly (anywhere in its source)."""
    tree = ast.parse(MODULES[mod].read_text(), str(MODULES[mod]))
    targets: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = resolve(mod, node)
            targets.add(base)
            targets |= {f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES}
    out = set()
    for t in targets:
        if not (t == "sea_tune" or t.startswith("sea_tune.")):
            continue
        parts = t.split(".")
        out |= {".".join(parts[:i]) for i in range(2, len(parts) + 1)}  # parent packages, not the root
    # a module's own packages are initialised before it runs: no edge back to them
    own = {".".join(mod.split(".")[:i]) for i in range(1, mod.count(".") + 1)}
    return {t for t in out if t in MODULES and t != mod and t not in own}


GRAPH = {m: imports_of(m) for m in MODULES if m != "sea_tune"}


def layer(mod: str) -> int:
    top = mod.split(".")[1]
    assert top in LAYERS, f"{mod}: give its part {top!r} a layer in tests/test_layers.py"
    return LAYERS[top]


def test_every_module_has_a_layer():
    for m in GRAPH:
        layer(m)


def test_no_import_cycles():
    """Depth-first search for a back edge; the message prints the cycle."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for n in sorted(GRAPH.get(m, ())):
            if state.get(n) == 1:
                cycle = stack[stack.index(n):] + [n]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if n not in state:
                visit(n)
        stack.pop()
        state[m] = 2

    for m in sorted(GRAPH):
        if m not in state:
            visit(m)


def test_imports_only_go_down():
    bad = [f"{m} (L{layer(m)}) imports {n} (L{layer(n)})" for m, ns in GRAPH.items() for n in ns if layer(n) > layer(m)]
    assert not bad, "\n".join(bad)


def test_nothing_below_the_api_imports_the_package_root():
    for m in GRAPH:
        tree = ast.parse(MODULES[m].read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                assert all(a.name != "sea_tune" for a in node.names), m
            elif isinstance(node, ast.ImportFrom) and resolve(m, node) == "sea_tune":
                names = [a.name for a in node.names if f"sea_tune.{a.name}" not in MODULES]
                assert not names, f"{m} imports {names} from the package root"


def test_the_cycle_detector_finds_a_cycle(monkeypatch):
    """The detector itself can fail: a planted cycle is reported."""
    monkeypatch.setitem(GRAPH, "sea_tune.exact.poly", GRAPH["sea_tune.exact.poly"] | {"sea_tune.exact.passivity"})
    with pytest.raises(pytest.fail.Exception, match="import cycle"):
        test_no_import_cycles()


def test_function_local_imports_are_seen():
    """``sea_tune.cli.solve`` imports the tuner inside ``run``; the graph has that edge."""
    assert "sea_tune.tuning.solve" in GRAPH["sea_tune.cli.solve"]


@pytest.mark.parametrize(
    "code",
    [
        "import sea_tune",
        "import sea_tune.cli.main as m; m.build_parser()",
        "from sea_tune.design.analyze import analyze; analyze()",
        "import contextlib, io, sea_tune.cli.main as m\nwith contextlib.redirect_stdout(io.StringIO()): m.main(['analyze'])",
    ],
    ids=["import", "parser", "analyze", "sea-tune analyze"],
)
def test_no_heavy_import(code):
    """``import sea_tune``, ``sea-tune --help`` and ``analyze`` load none of the heavy libraries."""
    probe = f"{code}\nimport sys\nprint(','.join(m for m in {HEAVY!r} if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip() == "", f"{code!r} imported {out.stdout.strip()}"


def test_cli_entry_point_loads_almost_nothing():
    """The command installs its signal handlers first thing; the API (numpy and all) loads after."""
    probe = "import sys, sea_tune.cli.main\nprint('numpy' in sys.modules, 'sea_tune.model' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_every_public_name_resolves():
    """``sea_tune`` loads its API on first use; each name of ``__all__`` is where the table says."""
    import importlib

    import sea_tune

    for name in sea_tune.__all__:
        if name in sea_tune._SUBPACKAGES:  # the name is the subpackage itself
            assert getattr(sea_tune, name) is importlib.import_module(f"sea_tune.{name}"), name
            continue
        real = sea_tune._ALIASES.get(name, name)
        home = importlib.import_module(f"sea_tune.{sea_tune._EXPORTS[real]}")
        assert getattr(sea_tune, name) is getattr(home, real), name
    assert set(dir(sea_tune)) >= set(sea_tune.__all__)
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        sea_tune.nope  # noqa: B018


def test_solve_imports_only_the_backend_it_uses():
    probe = (
        "import sys, sea_tune as st\n"
        "p = st.default_problem().ideal()\n"  # the convex backends are for the ideal model
        "st.solve(p, 'pd-dob', st.TuneSpec(method='nlp'))\n"
        "a = 'casadi' in sys.modules, 'cvxpy' in sys.modules\n"
        "st.solve(p, 'pd-dob', st.TuneSpec(method='convex'))\n"
        "print(a, 'cvxpy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300, check=True)
    assert out.stdout.split() == ["(True,", "False)", "True"]
