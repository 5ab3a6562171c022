"""A worker process's environment: its thread counts (BLAS, OpenMP, XLA, torch) and the persistent JAX
compilation cache the workers share. Set before the worker imports numpy, torch or JAX, so N workers on N
cores do not oversubscribe them (two QCNet workers on 2 cores took 3.2 s per prediction instead of 20 ms)."""
from __future__ import annotations

import contextlib
import gc
import os
import sys
from pathlib import Path

__all__ = ["memory_maps", "release_compiled_kernels", "thread_settings", "use_jax_cache"]


def thread_settings(threads: int) -> dict[str, str]:
    """The environment of a worker with ``threads`` threads: OpenMP, MKL, OpenBLAS and XLA's CPU client
    (``XLA_FLAGS``, the caller's other flags kept); ``FFJAX_WORKER_THREADS`` tells the worker's torch."""
    own = ("--xla_cpu_multi_thread_eigen", "intra_op_parallelism_threads")
    flags = [f for f in os.environ.get("XLA_FLAGS", "").split() if not f.startswith(own)]
    flags += [f"--xla_cpu_multi_thread_eigen={'true' if threads > 1 else 'false'}",
              f"intra_op_parallelism_threads={threads}"]
    n = str(threads)
    return {"OMP_NUM_THREADS": n, "MKL_NUM_THREADS": n, "OPENBLAS_NUM_THREADS": n, "XLA_FLAGS": " ".join(flags),
            "FFJAX_WORKER_THREADS": n}


@contextlib.contextmanager
def _environment(settings: dict[str, str]):
    """``os.environ`` with ``settings`` while the block runs (the processes it starts inherit them)."""
    saved = {k: os.environ.get(k) for k in settings}
    os.environ.update(settings)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _pin_threads(threads: int) -> None:
    """In a worker process: the thread settings again (for anything that reads them late) and torch's."""
    os.environ.update(thread_settings(threads))
    import torch
    torch.set_num_threads(threads)


def use_jax_cache(path: str | None) -> None:
    """Point this process's JAX at a persistent compilation cache ``path`` (None: leave JAX as it is).

    Workers that share one cache compile each kernel once between them: a fresh worker then loads its
    kernels in seconds instead of compiling for ~20-80 s. Set before JAX compiles anything."""
    if path is None:
        return
    Path(path).mkdir(parents=True, exist_ok=True)
    settings = {"jax_compilation_cache_dir": str(path), "jax_persistent_cache_min_compile_time_secs": 0,
                "jax_persistent_cache_min_entry_size_bytes": 0}
    for name, value in settings.items():
        os.environ[name.upper()] = str(value)
    if "jax" in sys.modules:
        for name, value in settings.items():
            sys.modules["jax"].config.update(name, value)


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

    Why: XLA:CPU holds about seven mappings per compiled executable for as long as a jit cache keeps it, and
    once a process passes the limit (65 530 by default) the next mmap fails inside the compiler and the process
    aborts (SIGABRT / SIGSEGV, no Python error). A process that compiles for many configurations, map routes or
    obstacle buckets (a sweep, a soak, a scenario folder, the test suite) calls this between episodes; the
    next episode's warm-up compiles what it needs again."""
    maps = memory_maps()
    if maps is None or maps[0] <= fraction * maps[1] or "jax" not in sys.modules:
        return False
    sys.modules["jax"].clear_caches()
    gc.collect()
    return True
