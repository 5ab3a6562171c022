"""The planner's jit-compiled pieces: batched stream sampling, the braking tail, sample gathering.

Shapes: B starts, N candidates per start (six streams of ``LevelGrid.size``), S grid steps,
E braking steps, P picked candidates. One compilation per (B, N, S, E, P, path length).
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ffjax.sampling import Candidates, path_at, sample_candidates

from ._streams import stream_grids

__all__ = ["sample_level", "footprint_with_brake_tail", "gather_samples", "TRAJECTORY_FIELDS"]

MAX_HEADING_TAN = 0.27          # tan(15°)
TRAJECTORY_FIELDS = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds", "dds", "l", "dl", "ddl")


@functools.partial(jax.jit, static_argnames=("level",))
def sample_level(config, path, starts, contexts, *, level):
    """The six streams' grids built at, and sampled from, each of B starts: fields ``[B,N,...]``."""
    def one(start, ctx):
        return sample_candidates(config, path, start, stream_grids(ctx, level), check=False)
    return jax.vmap(one)(starts, contexts)


@functools.partial(jax.jit, static_argnames=("steps",))
def footprint_with_brake_tail(cand: Candidates, path, dt, decel, a_lat_max, zone, ego_half, *, steps: int):
    """Ego centre poses of every candidate followed by a braking continuation.

    After the grid ends the ego brakes at ``decel`` m/s² along the path, holding its offset l, for
    ``steps`` steps of ``dt``. Returns ``x, y, yaw`` ``[B·N, S+E]``, ``lat_ok [B·N]`` (|v²κ| ≤ a_lat_max
    and |l̇| ≤ tan 15°·ṡ + 0.01 over the grid) and ``zone_ok [B·N]``: the braking continuation does not come to rest with the ego
    (half length ``ego_half``) inside the conflict zone ``zone = (s_start, s_end)`` (never block it).
    """
    s_last, v_last, l_last = cand.s[..., -1:], jnp.maximum(cand.ds[..., -1:], 0.0), cand.l[..., -1:]
    tau = dt * jnp.arange(1, steps + 1, dtype=jnp.float32)
    t_stop = v_last / decel
    travelled = jnp.where(tau < t_stop, v_last * tau - 0.5 * decel * tau ** 2, 0.5 * v_last * t_stop)
    ref = path_at(path, s_last + travelled)
    tail_x = ref.x - l_last * ref.sin_theta
    tail_y = ref.y + l_last * ref.cos_theta
    x = jnp.concatenate([cand.x, tail_x], axis=-1)
    y = jnp.concatenate([cand.y, tail_y], axis=-1)
    yaw = jnp.concatenate([cand.yaw, jnp.broadcast_to(cand.yaw[..., -1:], tail_x.shape)], axis=-1)
    # Lateral acceleration bound, and no sideways motion: a car's lateral speed is bounded by its
    # forward speed (heading at most ~15° off the lane), also when it is almost stopped.
    lat_ok = jnp.all((jnp.abs(cand.v ** 2 * cand.kappa) <= a_lat_max)
                     & (jnp.abs(cand.dl) <= MAX_HEADING_TAN * jnp.maximum(cand.ds, 0.0) + 0.01), axis=-1)
    s_rest = s_last[..., 0] + travelled[..., -1]
    zone_ok = (s_rest + ego_half <= zone[0]) | (s_rest - ego_half >= zone[1])
    flat = lambda a: a.reshape((-1,) + a.shape[2:])  # noqa: E731
    return flat(x), flat(y), flat(yaw), flat(lat_ok), flat(zone_ok)


@jax.jit
def gather_samples(cand: Candidates, flat_index):
    """Trajectory fields ``[P,S]``, ``T [P]`` and end states ``[P]`` of the candidates at ``flat_index``."""
    def take(a):
        return a.reshape((-1,) + a.shape[2:])[flat_index]
    out = {k: take(getattr(cand, k)) for k in TRAJECTORY_FIELDS}
    out.update({k: take(getattr(cand, k)) for k in ("T", "cost", "end_s", "end_ds", "end_dds", "end_l",
                                                     "end_dl", "end_ddl", "end_x", "end_y", "end_yaw")})
    return out
