"""Hand-off helpers: the planner's time grid, current states, yaw from trajectories."""
from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from ffjax.world import HistoryError, HistoryWarning, ObstacleHistory

__all__ = ["time_grid", "CurrentState", "current_state", "checked_history", "trajectory_yaw", "resample_modes"]

# Below this step length (m) a trajectory is treated as standing still and keeps its previous yaw.
STANDSTILL_STEP = 0.05


def time_grid(dt: float, num_steps: int) -> np.ndarray:
    """``[S]`` t_k = k·dt, k = 0..num_steps−1, s (t = 0 is now)."""
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt}")
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}")
    return dt * np.arange(num_steps, dtype=np.float64)


@dataclass(frozen=True, eq=False)
class CurrentState:
    """Last valid state of M obstacles.

    ``xy [M,2]`` m, ``yaw [M]`` rad, ``v [M]`` m/s, ``valid_now [M]`` bool (observed at the
    history's last step), ``last [M]`` index of the last valid history step (0 if never valid).
    """

    xy: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    valid_now: np.ndarray
    last: np.ndarray


def check_history(history: ObstacleHistory) -> None:
    """Raise ``HistoryError`` (a ``ValueError``) naming the field when ``history`` arrays disagree in shape,
    its time grid is not finite, or an agent's size is not finite and positive."""
    m, h = np.shape(history.valid)
    expected = {"ids": (m,), "t": (h,), "xy": (m, h, 2), "yaw": (m, h), "v": (m, h), "length": (m,), "width": (m,)}
    for name, shape in expected.items():
        if np.shape(getattr(history, name)) != shape:
            raise HistoryError("history", name, f"expected shape {shape} ([M,H]=[{m},{h}]), "
                                                f"got {np.shape(getattr(history, name))}")
    t = np.asarray(history.t, dtype=np.float64)
    if not np.isfinite(t).all():
        step = int(np.argmin(np.isfinite(t)))
        raise HistoryError("history", f"t[{step}]", "must be finite", float(t[step]))
    for name in ("length", "width"):
        size = np.asarray(getattr(history, name), dtype=np.float64)
        ok = np.isfinite(size) & (size > 0)
        if not ok.all():
            row = int(np.argmin(ok))
            raise HistoryError("history", f"{name}[{row}]", f"agent id {history.ids[row]}: must be finite and > 0 m",
                               float(size[row]))


def checked_history(history: ObstacleHistory) -> ObstacleHistory:
    """``history`` with every observed step whose state (xy, yaw or v) is NaN/inf treated as unobserved.

    Each such agent gets a ``HistoryWarning`` naming its id and the bad steps; its state values at
    unobserved steps are zeroed so that no model arithmetic can carry them into other agents. The other
    agents are untouched, and a clean history is returned as is (the same object). Shape, time-grid and
    size problems raise ``HistoryError`` (see ``check_history``).
    """
    check_history(history)
    xy, yaw, v = (np.asarray(getattr(history, k), dtype=np.float64) for k in ("xy", "yaw", "v"))
    finite = np.isfinite(xy).all(axis=-1) & np.isfinite(yaw) & np.isfinite(v)            # [M,H]
    if finite.all():
        return history
    valid = np.asarray(history.valid, dtype=bool)
    bad = valid & ~finite
    for row in np.flatnonzero(bad.any(axis=1)):
        steps = np.flatnonzero(bad[row])
        fields = [k for k, values in (("xy", xy[row, steps]), ("yaw", yaw[row, steps]), ("v", v[row, steps]))
                  if not np.isfinite(values).all()]
        warnings.warn(HistoryWarning(
            f"history agent id {history.ids[row]} (row {row}): NaN/inf {'/'.join(fields)} at steps "
            f"{steps.tolist()} (t = {np.round(np.asarray(history.t)[steps], 3).tolist()} s); treated as "
            "unobserved (the agent holds its last finite observed state)"), stacklevel=3)
    return replace(history, xy=np.where(finite[..., None], xy, 0.0), yaw=np.where(finite, yaw, 0.0),
                   v=np.where(finite, v, 0.0), valid=valid & finite)


def current_state(history: ObstacleHistory) -> CurrentState:
    """Last valid state of every obstacle in ``history`` (not-yet-seen ones: zeros, v = 0); non-finite
    observed steps count as unobserved (``checked_history``)."""
    history = checked_history(history)
    valid = np.asarray(history.valid, dtype=bool)
    m, h = valid.shape
    last = np.where(valid.any(axis=1), h - 1 - np.argmax(valid[:, ::-1], axis=1), 0) if h else np.zeros(m, int)
    rows = np.arange(m)
    # asarray: numpy's stub types a reduction along an axis as "scalar or array"; over [M,H] it is [M]
    ever = np.asarray(valid.any(axis=1)) if h else np.zeros(m, bool)
    xy = np.where(ever[:, None], np.asarray(history.xy, np.float64)[rows, last], 0.0) if h else np.zeros((m, 2))
    yaw = np.where(ever, np.asarray(history.yaw, np.float64)[rows, last], 0.0) if h else np.zeros(m)
    v = np.where(ever, np.asarray(history.v, np.float64)[rows, last], 0.0) if h else np.zeros(m)
    valid_now = valid[:, -1] if h else np.zeros(m, bool)
    return CurrentState(xy, yaw, np.where(valid_now, v, 0.0), valid_now, last)


def trajectory_yaw(xy: np.ndarray, yaw0: np.ndarray) -> np.ndarray:
    """Heading along trajectories ``xy [...,S,2]`` starting at heading ``yaw0 [...]``, rad ``[...,S]``.

    Central differences inside, one-sided at the end; a step shorter than
    ``STANDSTILL_STEP`` keeps the previous heading. Unwrapped, continuous from ``yaw0``.
    """
    xy = np.asarray(xy, dtype=np.float64)
    s = xy.shape[-2]
    yaw0 = np.broadcast_to(np.asarray(yaw0, dtype=np.float64), xy.shape[:-2])
    if s < 2:
        return np.array(yaw0[..., None][..., :s])
    # step k = 1..S−1: the difference xy[min(k+1, S−1)] − xy[k−1] and whether it counts as moving
    d = xy[..., np.minimum(np.arange(2, s + 1), s - 1), :] - xy[..., :-1, :]
    threshold = np.where(np.arange(2, s + 1) < s, 2 * STANDSTILL_STEP, STANDSTILL_STEP)
    moving = np.linalg.norm(d, axis=-1) >= threshold
    # the heading each step holds (a standing step keeps the last moving one; step 0: yaw0), then
    # unwrapped as a running sum of the wrapped changes (a held step adds exactly 0)
    held = np.concatenate([yaw0[..., None], np.arctan2(d[..., 1], d[..., 0])], axis=-1)
    last = np.maximum.accumulate(np.where(np.concatenate([np.ones_like(moving[..., :1]), moving], axis=-1),
                                          np.arange(s), 0), axis=-1)
    held = np.take_along_axis(held, last, axis=-1)
    step = (np.diff(held, axis=-1) + np.pi) % (2 * np.pi) - np.pi
    return np.concatenate([yaw0[..., None], yaw0[..., None] + np.cumsum(step, axis=-1)], axis=-1)


def resample_modes(xy_native: np.ndarray, xy0: np.ndarray, native_dt: float, t: np.ndarray) -> np.ndarray:
    """Modes ``xy_native [M,K,Sn,2]`` at times native_dt·(1..Sn) → ``[M,K,S,2]`` at times ``t [S]``.

    ``xy0 [M,2]`` is the position at t = 0. Linear interpolation; beyond the
    native horizon every mode continues with its final velocity.
    """
    m, k, sn, _ = xy_native.shape
    full = np.concatenate([np.broadcast_to(xy0[:, None, None, :], (m, k, 1, 2)), xy_native], axis=2)
    tn = native_dt * np.arange(sn + 1)
    idx = np.clip(np.searchsorted(tn, t, side="right") - 1, 0, sn - 1)
    w = ((t - tn[idx]) / native_dt)[None, None, :, None]
    return full[:, :, idx] + w * (full[:, :, idx + 1] - full[:, :, idx])
