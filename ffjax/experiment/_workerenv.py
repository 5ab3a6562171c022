"""A worker process's environment: its thread counts (BLAS, OpenMP, XLA, torch) and the persistent JAX
compilation cache the workers share. Set before the worker imports numpy, torch or JAX, so N workers on N
cores do not oversubscribe them (two QCNet workers on 2 cores took 3.2 s per prediction instead of 20 ms)."""
from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path

__all__ = ["thread_settings", "use_jax_cache"]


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
