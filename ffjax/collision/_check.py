"""Batched ego-vs-prediction collision checking (the jitted kernel and its wrapper).

Shapes (DESIGN.md letters): N candidates, S steps, M obstacles, K modes.
The kernel broadcasts to an ``[M,K,N,S]`` layout internally (the fastest of
the layouts measured on XLA CPU) and returns ``[N,M]`` arrays.

Broad phase: for each (candidate, obstacle) pair the minimum centre distance
over steps and selected modes is compared with the sum of the bounding radii
(half-diagonals) plus a slack. Pairs whose circles never touch cannot collide,
so their exact test is skipped. Because masked work is not saved in XLA, the
busiest obstacles (a fraction of M, e.g. the lead vehicle that most candidates
approach) are tested densely and every other obstacle's near candidates are
*compacted* into a fixed-size tier (a fraction of N) and only those are tested
exactly, in the same ``[M,K,C,S]`` layout as the dense test; when an obstacle
overflows the largest tier, every pair is tested instead, so the broad phase
never changes the answer (see ``CollisionConfig.broad_phase_*``).
"""
from __future__ import annotations

import functools
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.typing import ArrayLike

from ffjax.collision._geometry import select_modes
from ffjax.collision._sat import CONTACT_TOLERANCE, separation_gap
from ffjax.collision._types import CollisionConfig, CollisionResult, ObstacleWindow
from ffjax.collision._validate import validate_inputs

#: Extra slack (m) of the broad-phase circle test, far above float32 error.
_BROAD_SLACK = 1e-3


class _Ego(NamedTuple):
    x: jax.Array  # [N,S]
    y: jax.Array  # [N,S]
    cos: jax.Array  # [N,S]
    sin: jax.Array  # [N,S]
    half: tuple  # (half_length, half_width), m, scalars incl. margins and tolerance
    radius: jax.Array  # [] bounding radius, m


class _Obstacles(NamedTuple):
    x: jax.Array  # [M,K,S]
    y: jax.Array  # [M,K,S]
    cos: jax.Array  # [M,K,S]
    sin: jax.Array  # [M,K,S]
    half: tuple  # (half_length [M], half_width [M]), m
    radius: jax.Array  # [M] bounding radius, m
    selected: jax.Array  # [M,K] bool


def fusion_barrier(fn, token, *operands):
    """``fn(*operands)`` as a separate XLA computation (the taken branch of a conditional).

    XLA CPU fuses cheap-looking producers into consumers: left alone it
    recomputes each pose's cos/sin inside the per-pair loops (M*K resp. N
    times per pose) and emits the big pair reductions into slower fused
    loops (measured 1.5-2.5x). A conditional's branches are compiled as their
    own computations and its results cannot be fused into consumers, so this
    is a fusion barrier that XLA keeps (``optimization_barrier`` is dropped
    on CPU). ``token`` is a traced bool that is true for every valid input
    (``x == x`` of a validated scalar: false only for NaN). The other branch
    fills ``fn``'s outputs with poison (NaN, False, 0: no candidate is feasible
    or collision-free) instead of calling ``fn`` again, so ``fn`` is compiled
    once, not once per branch (with ``fn`` in both, the sampler was compiled
    twice into every level kernel).
    """
    shapes = jax.eval_shape(fn, *operands)

    def poison(*_):
        return jax.tree.map(lambda out: jnp.full(out.shape, _poison_value(out.dtype), out.dtype), shapes)

    return jax.lax.cond(token, fn, poison, *operands)


def _poison_value(dtype):
    if jnp.issubdtype(dtype, jnp.floating):
        return jnp.nan
    return False if dtype == jnp.bool_ else 0


def _trig(ego_yaw, pred_yaw):
    return jnp.cos(ego_yaw), jnp.sin(ego_yaw), jnp.cos(pred_yaw), jnp.sin(pred_yaw)


def _prepare(config, ego_x, ego_y, ego_yaw, obstacles: ObstacleWindow):
    half_a = (config.ego_length / 2 + config.margin_lon + CONTACT_TOLERANCE,
              config.ego_width / 2 + config.margin_lat + CONTACT_TOLERANCE)
    token = config.ego_length == config.ego_length
    ego_cos, ego_sin, obs_cos, obs_sin = fusion_barrier(_trig, token, ego_yaw, obstacles.yaw)
    ego = _Ego(ego_x, ego_y, ego_cos, ego_sin, half_a, jnp.hypot(half_a[0], half_a[1]))
    half_b = (obstacles.length / 2, obstacles.width / 2)
    obs = _Obstacles(jnp.asarray(obstacles.xy[..., 0]), jnp.asarray(obstacles.xy[..., 1]), obs_cos, obs_sin,
                     half_b, jnp.hypot(half_b[0], half_b[1]),
                     select_modes(obstacles.prob, config.num_modes))
    return ego, obs, token


def _min_center_dist2(ego: _Ego, obs: _Obstacles) -> jax.Array:
    """``[M,N]`` min over steps and selected modes of the squared centre distance."""
    dx = obs.x[:, :, None, :] - ego.x  # [M,K,N,S]
    dy = obs.y[:, :, None, :] - ego.y
    d2 = jnp.where(obs.selected[:, :, None, None], dx * dx + dy * dy, jnp.inf)
    # Non-negative float32 values order like their int32 bit patterns, and an
    # integer min reduction vectorises where XLA's NaN-aware float min does not.
    bits = jnp.min(jax.lax.bitcast_convert_type(d2, jnp.int32), axis=(1, 3))
    return jax.lax.bitcast_convert_type(bits, jnp.float32)


def _first_step_dense(ego: _Ego, obs: _Obstacles) -> jax.Array:
    """``[M,N]`` int32 first colliding step (S where none), exact test on all pairs."""
    e = lambda a: a[:, :, None, :]  # noqa: E731  [M,K,S] -> [M,K,1,S]
    m = lambda a: a[:, None, None, None]  # noqa: E731  [M] -> [M,1,1,1]
    gap = separation_gap(e(obs.x) - ego.x, e(obs.y) - ego.y, ego.cos, ego.sin,
                         e(obs.cos), e(obs.sin), ego.half, (m(obs.half[0]), m(obs.half[1])))
    hit = (gap <= 0.0) & obs.selected[:, :, None, None]  # [M,K,N,S]
    num_steps = ego.x.shape[1]
    return jnp.min(jnp.where(hit, jnp.arange(num_steps, dtype=jnp.int32), num_steps), axis=(1, 3))


def _first_step_gathered(ego: _Ego, obs: _Obstacles, n_idx: jax.Array) -> jax.Array:
    """``[M,C]`` int32 first colliding step of obstacle m vs candidates ``n_idx[m]``."""
    g = lambda a: a[n_idx][:, None]  # noqa: E731  [N,S] -> [M,1,C,S]
    e = lambda a: a[:, :, None, :]  # noqa: E731  [M,K,S] -> [M,K,1,S]
    m = lambda a: a[:, None, None, None]  # noqa: E731  [M] -> [M,1,1,1]
    gap = separation_gap(e(obs.x) - g(ego.x), e(obs.y) - g(ego.y), g(ego.cos), g(ego.sin),
                         e(obs.cos), e(obs.sin), ego.half, (m(obs.half[0]), m(obs.half[1])))
    hit = (gap <= 0.0) & obs.selected[:, :, None, None]  # [M,K,C,S]
    num_steps = ego.x.shape[1]
    return jnp.min(jnp.where(hit, jnp.arange(num_steps, dtype=jnp.int32), num_steps), axis=(1, 3))


def _take(obs: _Obstacles, idx: jax.Array) -> _Obstacles:
    """The obstacles ``idx`` (every field has the obstacle axis first)."""
    return jax.tree.map(lambda a: a[idx], obs)


def _first_step_sparse(ego: _Ego, obs: _Obstacles, near: jax.Array, capacity: int) -> jax.Array:
    """``[M,N]`` first colliding step, testing each obstacle against at most ``capacity`` near candidates.

    Exact only if no row of ``near`` has more than ``capacity`` entries.
    """
    num_obs, num_cand = near.shape
    num_steps = ego.x.shape[1]
    n_idx = jax.vmap(lambda row: jnp.nonzero(row, size=capacity, fill_value=0)[0])(near)  # [M,C]
    valid = jnp.arange(capacity) < jnp.sum(near, axis=1, keepdims=True)
    first = jnp.where(valid, _first_step_gathered(ego, obs, n_idx), num_steps)
    rows = jnp.broadcast_to(jnp.arange(num_obs)[:, None], n_idx.shape)
    return jnp.full((num_obs, num_cand), num_steps, jnp.int32).at[rows, n_idx].min(first)


def _hybrid_branch(num_busy: int, capacity: int):
    """The ``num_busy`` busiest obstacles against all candidates, the rest against their near ones."""
    def branch(ego: _Ego, obs: _Obstacles, near: jax.Array, order: jax.Array):
        busy, rest = order[:num_busy], order[num_busy:]
        parts = [_first_step_sparse(ego, _take(obs, rest), near[rest], capacity)]
        if num_busy:
            parts.insert(0, _first_step_dense(ego, _take(obs, busy)))
        first = jnp.zeros(near.shape, jnp.int32).at[order].set(jnp.concatenate(parts))
        return first, jnp.int32(num_busy * near.shape[1] + (near.shape[0] - num_busy) * capacity)
    return branch


def _dense_branch(ego: _Ego, obs: _Obstacles, near: jax.Array, order: jax.Array | None):
    del order
    return _first_step_dense(ego, obs), jnp.int32(near.size)


def _first_step_broad(ego: _Ego, obs: _Obstacles, near: jax.Array, *, busy: float, tiers: tuple):
    """Exact test on all pairs of the busiest obstacles and on the near pairs of the others.

    The ``ceil(busy * M)`` obstacles with the most near candidates are tested
    against every candidate; each other obstacle against its near candidates,
    compacted into the smallest tier of ``ceil(t * N)`` slots that holds the
    busiest of them. When no tier does, every pair is tested (the dense
    branch), so no pair is ever dropped.
    """
    num_obs, num_cand = near.shape
    num_busy = math.ceil(busy * num_obs)
    capacities = sorted({max(1, math.ceil(t * num_cand)) for t in tiers if t * num_cand < num_cand})
    if num_busy >= num_obs or not capacities:
        return _dense_branch(ego, obs, near, None)
    counts = jnp.sum(near, axis=1, dtype=jnp.int32)
    order = jnp.argsort(-counts, stable=True)
    needed = counts[order[num_busy]]  # near candidates of the busiest sparse obstacle
    tier = jnp.searchsorted(jnp.asarray(capacities, jnp.int32), needed)  # == len: dense
    branches = [_hybrid_branch(num_busy, c) for c in capacities] + [_dense_branch]
    return jax.lax.switch(tier, branches, ego, obs, near, order)


@functools.partial(jax.jit, static_argnames=("broad_phase",))
def _check_kernel(config, ego_x, ego_y, ego_yaw, obstacles: ObstacleWindow,
                  broad_phase: bool) -> CollisionResult:
    ego, obs, token = _prepare(config, ego_x, ego_y, ego_yaw, obstacles)
    d2 = fusion_barrier(_min_center_dist2, token, ego, obs)  # [M,N]
    center_dist = jnp.sqrt(d2)
    radii = ego.radius + obs.radius[:, None]  # [M,1]
    if broad_phase:
        near = center_dist <= radii + _BROAD_SLACK
        first, exact_pairs = _first_step_broad(ego, obs, near, busy=config.broad_phase_busy,
                                               tiers=config.broad_phase_tiers)
    else:
        first, exact_pairs = fusion_barrier(_first_step_dense, token, ego, obs), jnp.int32(d2.size)
    # A non-finite ego pose counts as a collision from its first bad step on.
    num_steps = ego_x.shape[1]
    bad = ~(jnp.isfinite(ego_x) & jnp.isfinite(ego_y) & jnp.isfinite(ego_yaw))  # [N,S]
    first_bad = jnp.min(jnp.where(bad, jnp.arange(num_steps, dtype=jnp.int32), num_steps), axis=1)
    first = jnp.minimum(first, first_bad[None, :])
    min_distance = jnp.where(first_bad[None, :] < num_steps, 0.0, jnp.maximum(center_dist - radii, 0.0))
    return CollisionResult(
        collision_free=(first == num_steps).T,
        first_collision_step=first.T,
        min_distance=min_distance.T,
        exact_pairs=exact_pairs)


def check_collisions(config: CollisionConfig, ego_x: ArrayLike, ego_y: ArrayLike, ego_yaw: ArrayLike,
                     obstacles: ObstacleWindow, *, broad_phase: bool = True) -> CollisionResult:
    """Test every candidate footprint against every obstacle's selected modes.

    The ego pose is the **centre** of its footprint (see
    :func:`rear_axle_to_center`). Inputs are validated here, outside jit;
    the kernel compiles once per shape (and ``broad_phase`` value).

    Args:
      config: :class:`CollisionConfig` (footprint, margins, ``num_modes``).
      ego_x, ego_y: ``[N,S]`` footprint centre, m.
      ego_yaw: ``[N,S]`` heading, rad. A candidate with NaN/inf in its poses
        (e.g. an infeasible sample) is reported colliding from that step on.
      obstacles: :class:`ObstacleWindow`: ``xy [M,K,S,2]``, ``yaw [M,K,S]``,
        ``prob [M,K]``, ``length, width [M]`` over the same S steps (error
        messages call its fields pred_xy, pred_yaw, pred_prob, pred_length,
        pred_width).
      broad_phase: skip the exact test for pairs whose bounding circles never
        touch (same answer either way).

    Returns:
      :class:`CollisionResult` with ``[N,M]`` arrays.

    Raises:
      ValueError: a wrong shape (naming the argument and its letters), a
        non-finite prediction (naming the obstacle), or a bad config value.
    """
    ego_x, ego_y, ego_yaw, obstacles = validate_inputs(config, ego_x, ego_y, ego_yaw, obstacles)
    num_cand, num_obs = ego_x.shape[0], obstacles.num_obstacles
    if num_obs == 0 or num_cand == 0:
        return CollisionResult(
            collision_free=jnp.ones((num_cand, num_obs), bool),
            first_collision_step=jnp.full((num_cand, num_obs), ego_x.shape[1], jnp.int32),
            min_distance=jnp.full((num_cand, num_obs), np.inf, jnp.float32),
            exact_pairs=jnp.int32(0))
    return _check_kernel(config, ego_x, ego_y, ego_yaw, obstacles, broad_phase=broad_phase)
