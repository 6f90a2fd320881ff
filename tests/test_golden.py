"""Behaviour unchanged: the README's examples print the JSON recorded from main at df10cc1.

The recorded outputs are ``tests/golden/*.json`` (``python tests/golden/record.py`` rewrites them,
which a change of behaviour made on purpose does, with the reason in its commit). Wall times and
the package version are removed before the comparison; every other value must be equal, floats
bit for bit (JSON round-trips a float exactly).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "golden"))
import record  # noqa: E402

CASES = [
    pytest.param(name, marks=() if fast else pytest.mark.acceptance, id=name)
    for name, (_, fast) in record.CASES.items()
]


@pytest.mark.parametrize("name", CASES)
def test_output_is_the_recorded_one(name):
    want = json.loads((record.HERE / f"{name}.json").read_text())
    code, got = record.run(name)
    assert code == want["exit_code"]
    assert got == want["output"]


def test_normalise_drops_only_run_dependent_keys():
    d = {"a": 1.5, "solve_time_s": 3.0, "solver": {"rounds": [{"build_s": 0.1, "grid_points": 4}]}, "version": "x"}
    assert record.normalise(d) == {"a": 1.5, "solver": {"rounds": [{"grid_points": 4}]}}
