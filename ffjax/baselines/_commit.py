"""Closed-loop commitment: finish the primitive being executed, plan from its end.

A 0.2 s replanning cycle cuts 0.5 s primitives in the middle. When the ego is
still on the previous plan (position within ``pos_tol``, speed within
``speed_tol``, heading within ``yaw_tol`` of the remembered state at the
current time), the rest of the current primitive is kept (it is re-checked
against the new prediction by the planner) and the search starts at its end,
which lies exactly on the automaton's (v, steer) grid with the primitive's
own successor list. This is option (a) of the spec's closed-loop section.

A remembered plan that reaches the goal is kept whole (``kept_goal_plan``):
commonroad-search executes its one-shot plan open loop; here it is executed
as long as each new prediction leaves it collision-free.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._primitives import STATES_PER_PRIMITIVE

__all__ = ["PlanMemory", "commitment", "kept_goal_plan", "stitch", "tail"]


@dataclass(frozen=True, eq=False)
class PlanMemory:
    """The last plan: centre states ``x, y, yaw, v, steer [S']`` at dt from ``time`` (s), the state
    indices where its primitives end ``boundary [D]``, their primitive indices ``prims [D]``, and whether
    its last state reaches the goal (``goal``)."""

    time: float
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    steer: np.ndarray
    boundary: np.ndarray
    prims: np.ndarray
    goal: bool = False

    def __len__(self) -> int:
        return len(self.x)


def commitment(memory: PlanMemory | None, view, *, dt: float, pos_tol: float = 0.5, speed_tol: float = 0.5,
               yaw_tol: float = 0.1) -> tuple[int, int, int] | None:
    """``(i, end, prim)``: the ego is at state ``i`` of ``memory`` and primitive ``prim`` ends at state
    ``end >= i`` within the plan (``end == i``: exactly at a primitive junction); None when there is no
    such primitive or the ego left the plan."""
    if memory is None:
        return None
    i = int(round((view.time - memory.time) / dt))
    if i <= 0 or i >= len(memory):
        return None
    ego = view.ego
    dyaw = abs((float(ego.yaw) - memory.yaw[i] + np.pi) % (2 * np.pi) - np.pi)
    if np.hypot(ego.x - memory.x[i], ego.y - memory.y[i]) > pos_tol or abs(ego.v - memory.v[i]) > speed_tol \
            or dyaw > yaw_tol:
        return None
    later = np.flatnonzero((memory.boundary >= i) & (memory.boundary < len(memory)) & (memory.prims >= 0))
    if len(later) == 0:
        return None
    k = int(later[0])
    return i, int(memory.boundary[k]), int(memory.prims[k])


def tail(memory: PlanMemory, i: int, time: float) -> PlanMemory:
    """The part of ``memory`` from its state ``i`` on, as a plan starting at ``time`` (s)."""
    later = memory.boundary > i
    return PlanMemory(time, *(a[i:] for a in (memory.x, memory.y, memory.yaw, memory.v, memory.steer)),
                      boundary=memory.boundary[later] - i, prims=memory.prims[later], goal=memory.goal)


def kept_goal_plan(memory: PlanMemory | None, view, obstacles, *, dt: float) -> PlanMemory | None:
    """The rest of the remembered goal plan from the ego's state on, when the ego is on it (``commitment``)
    and its remaining states are free of ``obstacles`` (an ``ObstacleChecker`` of the new prediction, or
    None): one vectorised check of all of them (the road boundary is static, checked when planned).
    None otherwise: the planner then searches again."""
    if memory is None or not memory.goal:
        return None
    hit = commitment(memory, view, dt=dt)
    if hit is None:
        return None
    rest = tail(memory, hit[0], view.time)
    if obstacles is not None and len(rest) > 1 and \
            not obstacles.free(rest.x[None, 1:], rest.y[None, 1:], rest.yaw[None, 1:], 1)[0]:
        return None
    return rest


def stitch(result, prefix: np.ndarray | None = None, prefix_prim: int = -1) -> tuple[tuple, np.ndarray, np.ndarray]:
    """A search result behind an optional committed prefix (``[5,c+1]`` centre states of primitive
    ``prefix_prim``, ending at the result's start).

    Returns:
        (states x, y, yaw, v, steer ``[S']``, primitive indices ``[D]``, the state index where each ends ``[D]``).
    """
    states = (result.x, result.y, result.yaw, result.v, result.steer)
    prims = np.asarray(result.primitives, dtype=np.int64)
    offset = 0 if prefix is None else prefix.shape[1] - 1
    ends = offset + (STATES_PER_PRIMITIVE - 1) * (1 + np.arange(len(prims)))
    if prefix is not None and offset > 0:
        states = tuple(np.concatenate([prefix[j][:-1], states[j]]) for j in range(5))
        ends = np.concatenate([[offset], ends])
        prims = np.concatenate([[prefix_prim], prims])
    # a goal plan's last primitive is trimmed at its first goal state: it ends at the plan's last state
    return states, prims, np.minimum(ends, len(states[0]) - 1)
