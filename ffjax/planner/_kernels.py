"""The planner's jit-compiled pieces.

``evaluate_level`` is one call per planning level: build every start's stream grids, sample them,
add the braking tail, and test all footprints against the prediction windows, returning only the
per-candidate scalars the certification needs (a ``LevelResult``: cost, masks, first collision step).
The handful of certified candidates is then re-sampled by ``resample_picks`` for their full
trajectories, so the ``[N,S]`` arrays of thousands of candidates are never written out.

Shapes: B starts (the first is the root, the rest chained starts), N candidates per start (the
registry's streams of ``LevelGrid.size`` each, in registry order), S grid steps, E braking steps,
M obstacles, P picks.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ffjax.collision import ObstacleWindow, check_collisions
from ffjax.sampling import MASK_NAMES, Candidates, FrenetStart, path_at, sample_candidates

from ._streams import stream_grids

__all__ = ["LevelParams", "LevelResult", "evaluate_level", "resample_picks", "TRAJECTORY_FIELDS", "within_lateral_bounds"]

MAX_HEADING_TAN = 0.27          # tan(15°)
TRAJECTORY_FIELDS = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds", "dds", "l", "dl", "ddl")
END_FIELDS = ("T", "cost", "end_s", "end_ds", "end_dds", "end_l", "end_dl", "end_ddl", "end_x", "end_y", "end_yaw")


@struct.dataclass
class LevelParams:
    """The traced scalars of one level's call (float32).

    Attributes:
        dt: grid step, s.
        decel: deceleration of the braking tail after the grid, m/s².
        a_lat_max: bound on |v²κ|, m/s².
        zone: ``[2]`` arclength range (start, end) of the conflict zone, m ((inf, inf) where none).
        ego_half: half the ego length, m.
    """

    dt: jax.Array
    decel: jax.Array
    a_lat_max: jax.Array
    zone: jax.Array
    ego_half: jax.Array


@struct.dataclass
class LevelResult:
    """What certification needs of every candidate of a level, all ``[B·N]`` (start-major, then the
    registry's streams in order) unless noted.

    Attributes:
        cost, T: the cost J and the horizon, s.
        feasible: sampler masks, |v²κ| ≤ a_lat_max and no sideways motion (|l̇| ≤ tan 15°·ṡ + 0.01).
        zone_ok: the braking tail does not come to rest inside the conflict zone.
        first: ``[B·N, M]`` int32 first colliding step of grid + tail (S+E where none).
        rejected: ``[len(MASK_NAMES)]`` int32, how many candidates each sampler mask rejects.
    """

    cost: jax.Array
    T: jax.Array
    feasible: jax.Array
    zone_ok: jax.Array
    first: jax.Array
    rejected: jax.Array


def _footprint_with_brake_tail(cand: Candidates, path, dt, decel, steps: int):
    """Footprint centres ``[..., S+E]``: the grid, then braking at ``decel`` along the path holding l."""
    s_last, v_last, l_last = cand.s[..., -1:], jnp.maximum(cand.ds[..., -1:], 0.0), cand.l[..., -1:]
    tau = dt * jnp.arange(1, steps + 1, dtype=jnp.float32)
    t_stop = v_last / decel
    travelled = jnp.where(tau < t_stop, v_last * tau - 0.5 * decel * tau ** 2, 0.5 * v_last * t_stop)
    ref = path_at(path, s_last + travelled)
    x = jnp.concatenate([cand.x, ref.x - l_last * ref.sin_theta], axis=-1)
    y = jnp.concatenate([cand.y, ref.y + l_last * ref.cos_theta], axis=-1)
    yaw = jnp.concatenate([cand.yaw, jnp.broadcast_to(cand.yaw[..., -1:], travelled.shape)], axis=-1)
    return x, y, yaw, s_last[..., 0] + travelled[..., -1]


def within_lateral_bounds(v, kappa, dl, ds, a_lat_max, *, xp=np):
    """Per trajectory (the last axis is time): lateral acceleration |v²κ| ≤ ``a_lat_max`` (m/s²) and heading
    relative to the route |dl/dt| ≤ tan 15°·ṡ (+0.01 m/s) at every step; the bound every certified
    trajectory keeps, sampled candidate or last resort (``xp``: ``jnp`` inside jit, ``np`` on the host)."""
    return xp.all((xp.abs(v ** 2 * kappa) <= a_lat_max)
                  & (xp.abs(dl) <= MAX_HEADING_TAN * xp.maximum(ds, 0.0) + 0.01), axis=-1)


@functools.partial(jax.jit, static_argnames=("level", "streams", "brake_steps"))
def evaluate_level(sampling, collision, path, starts: FrenetStart, contexts, root_window: ObstacleWindow,
                   chain_window: ObstacleWindow, params: LevelParams, *, level, streams, brake_steps: int
                   ) -> LevelResult:
    """Sample, filter and collision-test every candidate of one level.

    Args:
        root_window, chain_window: the prediction over the S+E steps from t = 0 (the root start is
            tested against it) and from the grid horizon on (the chained starts).
        params: the level's traced scalars.
        level, streams: the ``LevelGrid`` and the stream registry (static: they fix the shapes).
    """
    cand = jax.vmap(lambda st, ctx: sample_candidates(sampling, path, st, stream_grids(ctx, level, streams),
                                                      check=False))(starts, contexts)
    x, y, yaw, s_rest = _footprint_with_brake_tail(cand, path, params.dt, params.decel, brake_steps)
    lat_ok = within_lateral_bounds(cand.v, cand.kappa, cand.dl, cand.ds, params.a_lat_max, xp=jnp)
    zone, half = params.zone, params.ego_half
    zone_ok = (s_rest + half <= zone[0]) | (s_rest - half >= zone[1])
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    x, y, yaw = flat(x), flat(y), flat(yaw)
    n = cand.T.shape[1]
    first = [check_collisions(collision, x[:n], y[:n], yaw[:n], root_window).first_collision_step]
    if starts.s.shape[0] > 1:
        first.append(check_collisions(collision, x[n:], y[n:], yaw[n:], chain_window).first_collision_step)
    rejected = jnp.stack([jnp.sum(~getattr(cand, m)) for m in MASK_NAMES])
    return LevelResult(cost=flat(cand.cost), T=flat(cand.T), feasible=flat(cand.feasible & lat_ok),
                       zone_ok=flat(zone_ok), first=jnp.concatenate(first), rejected=rejected)


@functools.partial(jax.jit, static_argnames=("level", "streams"))
def resample_picks(sampling, path, starts: FrenetStart, contexts, flat_index, *, level, streams):
    """Full trajectories ``[P,S]`` and end states ``[P]`` of the candidates at ``flat_index`` (into B·N)."""
    grids = jax.vmap(lambda ctx: stream_grids(ctx, level, streams))(contexts)
    n = grids.T.shape[1]
    b, i = flat_index // n, flat_index % n
    start = jax.tree.map(lambda a: a[b], starts)
    grid = jax.tree.map(lambda a: a[b, i], grids)
    one = lambda st, g: sample_candidates(sampling, path, st, jax.tree.map(lambda a: a[None], g), check=False)  # noqa: E731
    cand = jax.vmap(one)(start, grid)
    out = {k: getattr(cand, k)[:, 0] for k in TRAJECTORY_FIELDS + END_FIELDS}
    return out
