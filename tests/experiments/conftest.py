"""Fixtures of the experiment-workflow tests: one persistent JAX compilation cache per test session, so
that only the first process (the test process or a worker) compiles the planner's kernels."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "experiments"))


@pytest.fixture(scope="session")
def jax_cache_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("jax_cache")
