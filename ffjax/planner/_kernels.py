"""The planner's jit-compiled pieces.

``evaluate_level`` is one call per planning level: build every start's six stream grids, sample them,
add the braking tail, and test all footprints against the prediction windows, returning only the
per-candidate scalars the certification needs (cost, masks, first collision step). The handful of
certified candidates is then re-sampled by ``resample_picks`` for their full trajectories, so the
``[N,S]`` arrays of thousands of candidates are never written out.

Shapes: B starts (the first is the root, the rest chained starts), N candidates per start (six streams
of ``LevelGrid.size``), S grid steps, E braking steps, M obstacles, P picks.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ffjax.collision import check_collisions
from ffjax.sampling import Candidates, FrenetStart, path_at, sample_candidates

from ._streams import stream_grids

__all__ = ["evaluate_level", "resample_picks", "TRAJECTORY_FIELDS"]

MAX_HEADING_TAN = 0.27          # tan(15°)
TRAJECTORY_FIELDS = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds", "dds", "l", "dl", "ddl")
END_FIELDS = ("T", "cost", "end_s", "end_ds", "end_dds", "end_l", "end_dl", "end_ddl", "end_x", "end_y", "end_yaw")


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


@functools.partial(jax.jit, static_argnames=("level", "brake_steps"))
def evaluate_level(sampling, collision, path, starts: FrenetStart, contexts, windows, params, *, level,
                   brake_steps: int):
    """Sample, filter and collision-test every candidate of one level.

    Args:
        windows: ``(root, chain)`` prediction windows, each ``(xy [M,K,S+E,2], yaw, prob, length, width)``;
            the root start is tested against ``root``, the chained starts against ``chain``.
        params: ``dict(dt, decel, a_lat_max, zone [2], ego_half)`` (traced).

    Returns:
        ``cost, T [B·N]``, ``feasible [B·N]`` (sampler masks, |v²κ| ≤ a_lat_max, no sideways motion:
        |l̇| ≤ tan 15°·ṡ + 0.01), ``zone_ok [B·N]`` (the braking tail does not rest inside the conflict
        zone) and ``first [B·N, M]`` (first colliding step of grid + tail; S+E where none), plus the
        sampler's per-mask rejection counts.
    """
    cand = jax.vmap(lambda st, ctx: sample_candidates(sampling, path, st, stream_grids(ctx, level), check=False))(
        starts, contexts)
    x, y, yaw, s_rest = _footprint_with_brake_tail(cand, path, params["dt"], params["decel"], brake_steps)
    lat_ok = jnp.all((jnp.abs(cand.v ** 2 * cand.kappa) <= params["a_lat_max"])
                     & (jnp.abs(cand.dl) <= MAX_HEADING_TAN * jnp.maximum(cand.ds, 0.0) + 0.01), axis=-1)
    zone, half = params["zone"], params["ego_half"]
    zone_ok = (s_rest + half <= zone[0]) | (s_rest - half >= zone[1])
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    x, y, yaw = flat(x), flat(y), flat(yaw)
    n = cand.T.shape[1]
    first = [check_collisions(collision, x[:n], y[:n], yaw[:n], *windows[0]).first_collision_step]
    if starts.s.shape[0] > 1:
        first.append(check_collisions(collision, x[n:], y[n:], yaw[n:], *windows[1]).first_collision_step)
    masks = ("ok_acc", "ok_speed", "ok_curvature", "ok_forward", "ok_corridor", "ok_frame")
    return dict(cost=flat(cand.cost), T=flat(cand.T), feasible=flat(cand.feasible & lat_ok), zone_ok=flat(zone_ok),
                first=jnp.concatenate(first), rejected={m: jnp.sum(~getattr(cand, m)) for m in masks})


@functools.partial(jax.jit, static_argnames=("level",))
def resample_picks(sampling, path, starts: FrenetStart, contexts, flat_index, *, level):
    """Full trajectories ``[P,S]`` and end states ``[P]`` of the candidates at ``flat_index`` (into B·N)."""
    grids = jax.vmap(lambda ctx: stream_grids(ctx, level))(contexts)
    n = grids.T.shape[1]
    b, i = flat_index // n, flat_index % n
    start = jax.tree.map(lambda a: a[b], starts)
    grid = jax.tree.map(lambda a: a[b, i], grids)
    one = lambda st, g: sample_candidates(sampling, path, st, jax.tree.map(lambda a: a[None], g), check=False)  # noqa: E731
    cand = jax.vmap(one)(start, grid)
    out = {k: getattr(cand, k)[:, 0] for k in TRAJECTORY_FIELDS + END_FIELDS}
    return out
