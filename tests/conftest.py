"""Shared fixtures: where the evaluation data (../shared) lives.

The data is never copied into the repository. Tests that need it ask for the
``shared_dir`` fixture and are skipped with a clear message when the folder is
absent (set FFJAX_SHARED to point elsewhere).
"""
from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("JAX_PLATFORMS", "cpu")

REPO_ROOT = Path(__file__).resolve().parents[1]


def _session_compilation_cache() -> Path | None:
    """One persistent JAX compilation cache for the whole test session, shared by the test process and the
    worker processes its tests start (they inherit the environment; a test's own ``--jax-cache`` folder is
    this one too, see ``tests/experiments/conftest.py``): a planner configuration compiles once per session,
    not once per process and again after every ``release_compiled_kernels``. The test process runs XLA with a
    one-thread worker's flags because XLA_FLAGS are part of the cache key. None (nothing set) where the
    caller chose a cache folder of their own."""
    if os.environ.get("JAX_COMPILATION_CACHE_DIR"):
        return None
    from ffjax.experiment import thread_settings, use_jax_cache  # noqa: PLC0415 (before any JAX backend starts)

    os.environ["XLA_FLAGS"] = thread_settings(1)["XLA_FLAGS"]
    path = Path(tempfile.mkdtemp(prefix="ffjax-test-jax-cache-"))
    use_jax_cache(str(path))
    return path


SESSION_JAX_CACHE = _session_compilation_cache()


def pytest_sessionfinish(session, exitstatus):
    if SESSION_JAX_CACHE is not None:
        shutil.rmtree(SESSION_JAX_CACHE, ignore_errors=True)


def find_shared_dir() -> Path | None:
    """The shared data folder: $FFJAX_SHARED, else ``<repo>/../shared``."""
    env = os.environ.get("FFJAX_SHARED")
    candidates = [Path(env)] if env else []
    candidates.append(REPO_ROOT.parent / "shared")
    for path in candidates:
        if (path / "scenarios").is_dir():
            return path
    return None


@pytest.fixture(autouse=True, scope="module")
def _release_compiled_kernels():
    """Before each test module (before its own fixtures, which may hold warmed planners): drop the compiled
    kernels once the process nears ``vm.max_map_count`` (the whole suite compiles thousands of kernels in one
    process; past the limit XLA aborts it). Within a module, every planner warm-up checks again."""
    from ffjax._compiled import release_compiled_kernels  # noqa: PLC0415 (imports JAX)
    release_compiled_kernels()


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    path = find_shared_dir()
    if path is None:
        pytest.skip("shared data folder not found: set FFJAX_SHARED or place it at ../shared "
                    "(needs scenarios/, motion_primitives/)")
    return path


@pytest.fixture(scope="session")
def scenarios_dir(shared_dir: Path) -> Path:
    return shared_dir / "scenarios"


@pytest.fixture(scope="session")
def shared_scenario(scenarios_dir: Path):
    """``shared_scenario(name)``: the path of the shared scenario file ``name``; skips the test with a clear
    message where the folder lacks it."""
    def find(name: str) -> Path:
        path = scenarios_dir / name
        if not path.is_file():
            pytest.skip(f"{name} not in the shared scenarios folder {scenarios_dir}")
        return path
    return find
