"""Fixtures of the experiment-workflow tests: one persistent JAX compilation cache per test session (the
root conftest's, which the test process uses too), so that only the first process (the test process or a
worker) compiles the planner's kernels."""
from __future__ import annotations

import os
from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def jax_cache_dir(tmp_path_factory) -> Path:
    session = os.environ.get("JAX_COMPILATION_CACHE_DIR")
    return Path(session) if session else tmp_path_factory.mktemp("jax_cache")
