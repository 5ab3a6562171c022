"""Maneuver streams: one end-condition grid per maneuver, all of the same static size.

A stream is a grid builder: given where it starts (``StreamContext``) it returns
an ``EndGrid`` of ``LevelGrid.size`` candidates and whether it applies there
(its domain facts hold). Inapplicable streams still return a grid of the same
size so that every level compiles once; their candidates are never certified.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffjax.sampling import EndGrid, concat_grids, position_grid, velocity_keeping_grid

from ._config import LevelGrid

__all__ = ["STREAMS", "ACTION_OF", "TYPE_FACT_OF", "StreamContext", "build_stream_grids"]

STREAMS = ("follow", "yield", "left", "right", "overtake", "stop")
ACTION_OF = {"follow": "keep_speed", "yield": "keep_lane_yield", "left": "left_change",
             "right": "right_change", "overtake": "overtake", "stop": "stop"}
TYPE_FACT_OF = {"follow": "keep_speed_traj", "yield": "yield_traj", "left": "left_traj",
                "right": "right_traj", "overtake": "overtake_traj", "stop": "stop_traj"}


@dataclass(frozen=True)
class StreamContext:
    """Where a stream starts, in the Frenet frame of the ego's route path.

    Attributes:
        s0, v0: start arclength (m) and speed ds (m/s).
        lane_l: centre offset of the lane the start is in, m.
        left_l, right_l: centre offsets of the neighbour lanes (None = no lane there).
        v_desired: cruise speed target, m/s (already limited by the curvature ahead).
        leader: (s_target, v) for following the leader in this lane: ``s_target`` is where the ego's
            centre would be at zero gap at t = 0 (leader centre minus both half lengths), m; or None.
        overtaking: a slower obstacle in the route lane has not been passed yet (ego on another lane).
        stop_s: arclength where the ego's centre must stop (conflict zone / stop line), or None.
        entry_s: arclength of the intersection entry for the stop stream, or None.
    """

    s0: float
    v0: float
    lane_l: float
    left_l: float | None
    right_l: float | None
    v_desired: float
    leader: tuple[float, float] | None = None
    overtaking: bool = False
    stop_s: float | None = None
    entry_s: float | None = None


def _lateral(centre: float, level: LevelGrid) -> np.ndarray:
    return centre + np.linspace(-level.lateral_spread, level.lateral_spread, level.n_lateral) \
        if level.n_lateral > 1 else np.array([centre])


def _cruise(ctx: StreamContext, level: LevelGrid, lane_l: float, v_lo: float, v_hi: float,
            v_desired: float, n: int | None = None) -> EndGrid:
    v_lo, v_hi = max(v_lo, 0.0), max(v_hi, v_lo + 0.1)
    return velocity_keeping_grid(np.linspace(v_lo, v_hi, n or level.n_speeds), _lateral(lane_l, level),
                                 level.horizons, v_desired=v_desired, l_desired=lane_l)


def _stop_at(ctx: StreamContext, level: LevelGrid, s_stop: float, n: int) -> EndGrid:
    offsets = np.linspace(0.0, 8.0, n)
    return position_grid(s_stop - offsets, 0.0, _lateral(ctx.lane_l, level), level.horizons,
                         v_desired=0.0, l_desired=ctx.lane_l)


def _follow(ctx, level):
    lo, hi = min(ctx.v0, ctx.v_desired) - 1.0, max(ctx.v0, ctx.v_desired) + 0.5
    return _cruise(ctx, level, ctx.lane_l, lo, hi, ctx.v_desired), True


def _yield(ctx, level):
    n_pos = level.n_speeds // 2
    n_vel = level.n_speeds - n_pos
    slow = _cruise(ctx, level, ctx.lane_l, 0.0, 0.8 * ctx.v0, 0.0, n_vel)
    if ctx.leader is not None:
        s_lead, v_lead = ctx.leader
        gap = 2.0 + ctx.v0 * 0.5 * np.linspace(0.0, 1.0, n_pos)  # from close to relaxed following
        base = s_lead - gap
        follow = position_grid(base, v_lead, _lateral(ctx.lane_l, level), level.horizons,
                               v_desired=v_lead, l_desired=ctx.lane_l, s_rate=v_lead)
        slow = _cruise(ctx, level, ctx.lane_l, 0.0, max(v_lead, 0.5), v_lead, n_vel)
        return concat_grids(follow, slow), True
    if ctx.stop_s is not None and ctx.stop_s > ctx.s0:
        return concat_grids(_stop_at(ctx, level, ctx.stop_s, n_pos), slow), True
    return concat_grids(_cruise(ctx, level, ctx.lane_l, 0.0, 0.5 * ctx.v0, 0.0, n_pos), slow), True


def _change(ctx, level, target):
    if target is None:
        return _follow(ctx, level)[0], False
    lo, hi = min(ctx.v0, ctx.v_desired) - 1.5, max(ctx.v0, ctx.v_desired) + 1.0
    return _cruise(ctx, level, target, lo, hi, ctx.v_desired), True


def _overtake(ctx, level):
    grid = _cruise(ctx, level, ctx.lane_l, ctx.v0 - 1.0, ctx.v_desired + 3.0, ctx.v_desired)
    return grid, ctx.overtaking


def _stop(ctx, level):
    if ctx.entry_s is None or ctx.entry_s <= ctx.s0:
        return _follow(ctx, level)[0], False
    return _stop_at(ctx, level, ctx.entry_s, level.n_speeds), True


def build_stream_grids(ctx: StreamContext, level: LevelGrid) -> tuple[EndGrid, np.ndarray]:
    """All six streams' grids concatenated in ``STREAMS`` order (``6·level.size`` candidates) and
    ``applicable [6]`` bool."""
    builders = (_follow, _yield, lambda c, lv: _change(c, lv, c.left_l),
                lambda c, lv: _change(c, lv, c.right_l), _overtake, _stop)
    grids, applicable = zip(*(b(ctx, level) for b in builders))
    for name, grid in zip(STREAMS, grids):
        if grid.size != level.size:
            raise AssertionError(f"stream {name}: grid of {grid.size} candidates, expected {level.size}")
    return concat_grids(*grids), np.array(applicable, dtype=bool)
