"""``release_compiled_kernels``: a process that compiles many kernels stays below ``vm.max_map_count``.

XLA:CPU holds memory mappings per compiled executable; the full test suite and a scenario folder reach
tens of thousands, and past the kernel's limit the next compilation aborts the process."""
from __future__ import annotations

import sys

import jax
import jax.numpy as jnp
import pytest

from ffjax._compiled import memory_maps, release_compiled_kernels

linux_only = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc (Linux)")


@linux_only
def test_compiled_kernels_hold_mappings_until_released():
    kernel = jax.jit(lambda x: jnp.sin(x) * 2.0 + jnp.cos(x).sum())
    release_compiled_kernels(fraction=0.0)
    before = memory_maps()
    assert before is not None and before[1] > 0
    for n in range(1, 61):                  # 60 shapes: 60 executables
        kernel(jnp.zeros(n, jnp.float32)).block_until_ready()
    compiled = memory_maps()
    assert compiled is not None
    assert kernel._cache_size() == 60
    assert compiled[0] - before[0] > 60, "each compiled executable keeps at least one mapping"
    assert release_compiled_kernels(fraction=0.0)
    released = memory_maps()
    assert released is not None
    assert kernel._cache_size() == 0
    assert released[0] - before[0] < 0.2 * (compiled[0] - before[0]), "released kernels unmap their code"


@linux_only
def test_below_the_threshold_nothing_is_released():
    kernel = jax.jit(lambda x: x + 1.0)
    kernel(jnp.zeros(3)).block_until_ready()
    assert not release_compiled_kernels(fraction=1.0)
    assert kernel._cache_size() == 1
