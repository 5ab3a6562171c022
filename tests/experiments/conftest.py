"""Fixtures of the experiment-workflow tests: one persistent JAX compilation cache per test session, so
that only the first process (the test process or a worker) compiles the planner's kernels."""
from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def jax_cache_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("jax_cache")
