"""Reference path on a uniform arclength grid; lookups are index computations."""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ffjax.sampling._fastmath import SMALL_ANGLE, sincos_small


class PathSample(NamedTuple):
    """Reference geometry at query arclengths (each field has the query's shape)."""

    x: jax.Array  # m
    y: jax.Array  # m
    theta: jax.Array  # rad, continuous (unwrapped along the path)
    cos_theta: jax.Array  # cos(theta)
    sin_theta: jax.Array  # sin(theta)
    kappa: jax.Array  # 1/m
    dkappa: jax.Array  # dκ/ds, 1/m²


@struct.dataclass
class PathTable:
    """A reference path sampled at s_i = s0 + i·ds, i = 0..P-1.

    Attributes:
      s0: arclength of the first point, ``[]`` float32, m.
      ds: grid spacing, ``[]`` float32, m.
      x, y: positions, ``[P]`` float32, m.
      theta: heading, ``[P]`` float32, rad, unwrapped so that linear
        interpolation is interpolation with wrap-around; consecutive headings
        differ by at most π/4 (`from_arrays` checks it).
      kappa: curvature, ``[P]`` float32, 1/m.
      dkappa: dκ/ds by central differences (one-sided at the ends), ``[P]``, 1/m².
    """

    s0: jax.Array
    ds: jax.Array
    x: jax.Array
    y: jax.Array
    theta: jax.Array
    kappa: jax.Array
    dkappa: jax.Array

    @classmethod
    def from_arrays(cls, s, x, y, theta, kappa, *, spacing_rtol: float = 1e-3) -> PathTable:
        """Builds the table from numpy arrays ``[P]`` (s in m, theta in rad, kappa in 1/m).

        Raises:
          ValueError: naming the input, if an array is not 1-D, lengths differ,
            P < 2, a value is not finite, s is not uniformly increasing (within
            ``spacing_rtol`` of the mean spacing), or the heading turns by more
            than π/4 between two points (resample with a smaller ds).
        """
        arrays = {}
        for name, value in (("s", s), ("x", x), ("y", y), ("theta", theta), ("kappa", kappa)):
            arr = np.asarray(value, dtype=np.float64)
            if arr.ndim != 1:
                raise ValueError(f"PathTable: {name} must be 1-D, got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"PathTable: {name} contains NaN or inf")
            arrays[name] = arr
        sizes = {name: arr.shape[0] for name, arr in arrays.items()}
        if len(set(sizes.values())) != 1:
            raise ValueError(f"PathTable: arrays must have equal lengths, got {sizes}")
        if sizes["s"] < 2:
            raise ValueError(f"PathTable: need at least 2 points, got {sizes['s']}")
        steps = np.diff(arrays["s"])
        ds = (arrays["s"][-1] - arrays["s"][0]) / (len(steps))
        if ds <= 0 or np.max(np.abs(steps - ds)) > spacing_rtol * ds:
            raise ValueError("PathTable: s must increase with uniform spacing "
                             f"(mean {ds:.6g} m, steps in [{steps.min():.6g}, {steps.max():.6g}])")
        theta = np.unwrap(arrays["theta"])
        if np.max(np.abs(np.diff(theta))) > SMALL_ANGLE:
            raise ValueError("PathTable: theta turns by more than pi/4 between two points; "
                             "resample the path with a smaller ds")
        dkappa = np.gradient(arrays["kappa"], ds)
        f32 = lambda a: jnp.asarray(a, dtype=jnp.float32)  # noqa: E731
        return cls(s0=f32(arrays["s"][0]), ds=f32(ds), x=f32(arrays["x"]), y=f32(arrays["y"]),
                   theta=f32(theta), kappa=f32(arrays["kappa"]),
                   dkappa=f32(dkappa))

    @property
    def num_points(self) -> int:
        """P, the number of table points."""
        return self.x.shape[-1]

    @property
    def s_end(self) -> jax.Array:
        """Arclength of the last point, m."""
        return self.s0 + self.ds * (self.num_points - 1)


def segment_table(path: PathTable) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Per-segment interpolation rows: value at the segment start and increment to its end.

    Returns ``pos [P-1, 4]`` (x, Δx, y, Δy), ``head [P-1, 4]`` (θ, Δθ, cos θ,
    sin θ) and ``curv [P-1, 4]`` (κ, Δκ, κ′, Δκ′). On XLA:CPU a row gather costs
    about as much as a 1-D gather (the index arithmetic dominates), so rows beat
    one 1-D gather per column (measured ~15% faster for the whole sampler); three
    narrow tables let each consumer read only the columns it needs.
    """
    def rows(*fields):
        return jnp.stack([c for f in fields for c in (f[:-1], f[1:] - f[:-1])], axis=-1)

    theta = path.theta[:-1]
    head = jnp.concatenate([rows(path.theta), jnp.stack([jnp.cos(theta), jnp.sin(theta)], -1)], -1)
    return rows(path.x, path.y), head, rows(path.kappa, path.dkappa)


def lookup(path: PathTable, table: tuple[jax.Array, jax.Array, jax.Array],
           s: jax.Array) -> PathSample:
    """Reference geometry at arclengths ``s`` (any shape), via ``table = segment_table(path)``.

    Inside [s0, s_end] fields are linearly interpolated (θ too, which is
    interpolation with wrap-around since θ is unwrapped); cos θ and sin θ are
    exact, rotating the segment start's by the small angle frac·Δθ (|Δθ| ≤ π/4
    is checked by `PathTable.from_arrays`). Beyond either end
    the path is extended straight along the end heading: position moves along
    that heading, theta stays, kappa and dkappa are 0.
    """
    u = (s - path.s0) / path.ds
    last = table[0].shape[0]
    uc = jnp.clip(u, 0.0, jnp.float32(last))
    idx = jnp.minimum(jnp.floor(uc), last - 1).astype(jnp.int32)
    frac = uc - idx
    pos, head, curv = (t.at[idx].get(mode="promise_in_bounds") for t in table)  # idx clamped
    theta = head[..., 0] + frac * head[..., 1]
    sin_p, cos_p = sincos_small(frac * head[..., 1])
    cos_t = head[..., 2] * cos_p - head[..., 3] * sin_p
    sin_t = head[..., 3] * cos_p + head[..., 2] * sin_p
    beyond = (u - uc) * path.ds  # signed distance past the nearest end, m (0 inside)
    inside = beyond == 0
    return PathSample(x=pos[..., 0] + frac * pos[..., 1] + beyond * cos_t,
                      y=pos[..., 2] + frac * pos[..., 3] + beyond * sin_t,
                      theta=theta, cos_theta=cos_t, sin_theta=sin_t,
                      kappa=jnp.where(inside, curv[..., 0] + frac * curv[..., 1], 0.0),
                      dkappa=jnp.where(inside, curv[..., 2] + frac * curv[..., 3], 0.0))


def path_at(path: PathTable, s: jax.Array) -> PathSample:
    """Reference geometry of ``path`` at arclengths ``s`` (any shape, m); see `lookup`."""
    return lookup(path, segment_table(path), jnp.asarray(s, jnp.float32))
