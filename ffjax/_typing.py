"""Type aliases shared by the JAX packages (a leaf module: it imports nothing of ffjax)."""
from __future__ import annotations

import jax
import numpy as np

__all__ = ["HostOrDevice"]

#: A struct leaf that is built on the host (a numpy array) and traced inside jit (``jax.Array``).
HostOrDevice = jax.Array | np.ndarray
