"""Every benchmark module imports and has a `main`: a moved or renamed module fails here, not in a user's hands."""
from __future__ import annotations

import importlib
import pkgutil

import pytest

import avatarpose_core.bench as bench

MODULES = sorted(m.name for m in pkgutil.iter_modules(bench.__path__))


def test_the_documented_benchmarks_exist():
    assert {"shelf", "init_synth", "hashgrid", "avatar", "synth_speed", "rosmsg_io", "body_model",
            "interpenetration"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_benchmark_module_imports_and_is_runnable(name):
    module = importlib.import_module(f"avatarpose_core.bench.{name}")
    assert callable(getattr(module, "main", None)), f"avatarpose_core.bench.{name} has no main()"
