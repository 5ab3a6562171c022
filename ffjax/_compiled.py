"""This process's compiled JAX kernels against the kernel's memory-mapping limit.

XLA:CPU holds memory mappings per compiled (or cache-loaded) executable for as long as a jit cache keeps it (a
handful for a small kernel, ~800 for one of the planner's level kernels, measured with ``memory_maps``), and once
a process passes ``vm.max_map_count`` (65 530 by default) the next mmap fails inside the compiler: the process
aborts (SIGSEGV / SIGABRT) or, worse, goes on with corrupted state (a scenario folder's rows turned into
``TypeError``s inside JAX's lowering, 31 of 91 files). A process that compiles for many configurations, routes or
obstacle buckets (a sweep, a soak, a scenario folder, the test suite) calls ``release_compiled_kernels`` where
dropping every kernel is cheap: before a warm-up compiles a new episode's.
"""
from __future__ import annotations

import gc
import sys

__all__ = ["memory_maps", "release_compiled_kernels"]


def memory_maps() -> tuple[int, int] | None:
    """(this process's memory mappings, the kernel's per-process limit ``vm.max_map_count``); None where the
    system has no ``/proc`` (not Linux)."""
    try:
        with open("/proc/self/maps") as maps:
            count = sum(1 for _ in maps)
        with open("/proc/sys/vm/max_map_count") as limit:
            return count, int(limit.read())
    except (OSError, ValueError):
        return None


def release_compiled_kernels(fraction: float = 0.5) -> bool:
    """Drop every compiled JAX kernel of this process (``jax.clear_caches``) when its memory mappings pass
    ``fraction`` of ``vm.max_map_count``; returns whether it did.

    Kernels of other planners in the process compile again on their next call (a slow cycle, never a wrong
    one); a warm-up right after compiles what its episode needs."""
    maps = memory_maps()
    if maps is None or maps[0] <= fraction * maps[1] or "jax" not in sys.modules:
        return False
    sys.modules["jax"].clear_caches()
    gc.collect()
    return True
