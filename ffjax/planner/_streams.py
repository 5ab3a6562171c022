"""Maneuver streams: pure functions from a start context to an end-condition grid.

Every stream maps a ``StreamContext`` (where it starts, in the route path's
Frenet frame) to an ``EndGrid`` of ``LevelGrid.size`` candidates; the six grids
are concatenated in ``STREAMS`` order. The builders are written in ``jnp`` so the
planner vmaps them over start configurations and fuses them with sampling in
one jit call per level. A stream that does not apply where it starts (no lane
to change to, no leader, no intersection) still returns a grid of the same
size; ``applicable`` says which ones the planner may certify.

Every stream scores its candidates against the same cruise speed (``v_desired`` in the cost J's
error term), so slowing down costs what it loses; with a stream-specific target (yield to 0 m/s)
yielding would look free and the ego would wait forever once it has stopped.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from ffjax.sampling import EndGrid

from ._config import STREAMS, LevelGrid

__all__ = ["STREAMS", "ACTION_OF", "TYPE_FACT_OF", "StreamContext", "stream_grids", "applicable"]

ACTION_OF = {"follow": "keep_speed", "yield": "keep_lane_yield", "left": "left_change",
             "right": "right_change", "overtake": "overtake", "stop": "stop"}
TYPE_FACT_OF = {"follow": "keep_speed_traj", "yield": "yield_traj", "left": "left_traj",
                "right": "right_traj", "overtake": "overtake_traj", "stop": "stop_traj"}


@struct.dataclass
class StreamContext:
    """Where the streams start (float32 scalars, or ``[B]`` when stacked).

    Attributes:
        s0, v0: start arclength (m) and speed ṡ (m/s).
        lane_l: centre offset l of the lane the start is in, m.
        left_l, right_l: centre offsets of the neighbour lanes, m (``has_left/has_right`` say if they exist).
        v_desired: cruise speed target, m/s (limited by the curvature ahead).
        leader_s, leader_v: where the ego centre would be at zero gap behind the leader in its lane at the
            start (leader centre minus both half lengths), m, and the leader's speed, m/s (``has_leader``).
        overtaking: a slower obstacle in the route lane is not yet passed and the ego is on another lane.
        stop_s: where the ego centre must stop before a conflict zone, m (``has_stop``).
        entry_s: where it stops at an intersection entry for the stop stream, m (``has_entry``).
    """

    s0: jax.Array
    v0: jax.Array
    lane_l: jax.Array
    left_l: jax.Array
    right_l: jax.Array
    has_left: jax.Array
    has_right: jax.Array
    v_desired: jax.Array
    leader_s: jax.Array
    leader_v: jax.Array
    has_leader: jax.Array
    overtaking: jax.Array
    stop_s: jax.Array
    has_stop: jax.Array
    entry_s: jax.Array
    has_entry: jax.Array

    @classmethod
    def create(cls, **values) -> "StreamContext":
        """From Python scalars (missing optional values default to 0 / False)."""
        fields = {k: np.float32(values.get(k, 0.0)) for k in cls.__dataclass_fields__}
        for flag in ("has_left", "has_right", "has_leader", "overtaking", "has_stop", "has_entry"):
            fields[flag] = np.bool_(values.get(flag, False))
        return cls(**fields)


def applicable(ctx: StreamContext) -> np.ndarray:
    """``[6]`` bool (host side): which streams apply at ``ctx`` (scalar fields)."""
    return np.array([True, True, bool(ctx.has_left), bool(ctx.has_right), bool(ctx.overtaking),
                     bool(ctx.has_entry) and float(ctx.entry_s) > float(ctx.s0)])


def _lateral(centre, level: LevelGrid):
    return centre + jnp.linspace(-level.lateral_spread, level.lateral_spread, level.n_lateral)


def _grid(T, l_end, lon, *, quintic: bool, v_end, v_desired, l_desired, s_rate=0.0) -> EndGrid:
    """Cartesian product horizons × lateral targets × ``lon`` (end speeds, or end positions if quintic)."""
    tt, ll, xx = jnp.meshgrid(jnp.asarray(T, jnp.float32), l_end, lon, indexing="ij")
    n = tt.size
    full = lambda v: jnp.broadcast_to(jnp.asarray(v, jnp.float32), (n,))  # noqa: E731
    return EndGrid(T=tt.ravel(), quintic_lon=jnp.full((n,), quintic), l_end=ll.ravel(), a_end=full(0.0),
                   s_end=(xx + s_rate * tt).ravel() if quintic else full(0.0),
                   v_end=full(v_end) if quintic else xx.ravel(), v_desired=full(v_desired), l_desired=full(l_desired))


def _cruise(ctx, level, lane_l, v_lo, v_hi, v_desired, n=None) -> EndGrid:
    v_lo = jnp.maximum(v_lo, 0.0)
    v_hi = jnp.maximum(v_hi, v_lo + 0.1)
    return _grid(level.horizons, _lateral(lane_l, level), jnp.linspace(v_lo, v_hi, n or level.n_speeds),
                 quintic=False, v_end=0.0, v_desired=v_desired, l_desired=lane_l)


def _stop_at(ctx, level, s_stop, n) -> EndGrid:
    return _grid(level.horizons, _lateral(ctx.lane_l, level), s_stop - jnp.linspace(0.0, 8.0, n), quintic=True,
                 v_end=0.0, v_desired=ctx.v_desired, l_desired=ctx.lane_l)


def _concat(*grids: EndGrid) -> EndGrid:
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *grids)


def _select(flag, a: EndGrid, b: EndGrid) -> EndGrid:
    return jax.tree.map(lambda x, y: jnp.where(flag, x, y), a, b)


def _follow(ctx, level):
    return _cruise(ctx, level, ctx.lane_l, jnp.minimum(ctx.v0, ctx.v_desired) - 1.0,
                   jnp.maximum(ctx.v0, ctx.v_desired) + 0.5, ctx.v_desired)


def _yield(ctx, level):
    n_pos = level.n_speeds // 2
    n_vel = level.n_speeds - n_pos
    gaps = 2.0 + 0.5 * ctx.v0 * jnp.linspace(0.0, 1.0, n_pos)          # close to relaxed following
    behind = _concat(_grid(level.horizons, _lateral(ctx.lane_l, level), ctx.leader_s - gaps, quintic=True,
                           v_end=ctx.leader_v, v_desired=ctx.v_desired, l_desired=ctx.lane_l, s_rate=ctx.leader_v),
                     _cruise(ctx, level, ctx.lane_l, 0.0, jnp.maximum(ctx.leader_v, 0.5), ctx.v_desired, n_vel))
    slow = _cruise(ctx, level, ctx.lane_l, 0.0, 0.8 * ctx.v0, ctx.v_desired, n_vel)
    before = _concat(_stop_at(ctx, level, ctx.stop_s, n_pos), slow)
    brake = _concat(_cruise(ctx, level, ctx.lane_l, 0.0, 0.5 * ctx.v0, ctx.v_desired, n_pos), slow)
    return _select(ctx.has_leader, behind, _select(ctx.has_stop & (ctx.stop_s > ctx.s0), before, brake))


def _change(ctx, level, target):
    return _cruise(ctx, level, target, jnp.minimum(ctx.v0, ctx.v_desired) - 1.5,
                   jnp.maximum(ctx.v0, ctx.v_desired) + 1.0, ctx.v_desired)


def _overtake(ctx, level):
    return _cruise(ctx, level, ctx.lane_l, ctx.v0 - 1.0, ctx.v_desired + 3.0, ctx.v_desired)


def stream_grids(ctx: StreamContext, level: LevelGrid) -> EndGrid:
    """The six streams' grids concatenated in ``STREAMS`` order: ``6·level.size`` candidates."""
    return _concat(_follow(ctx, level), _yield(ctx, level), _change(ctx, level, ctx.left_l),
                   _change(ctx, level, ctx.right_l), _overtake(ctx, level),
                   _stop_at(ctx, level, ctx.entry_s, level.n_speeds))
