"""Braking leaders: a vehicle ahead that is braking is expected to go on braking.

A constant-velocity prediction holds a braking leader at its present speed, so every cycle it sees the
leader a little slower than the cycle before and plans a little too late: CHN_Tianjin-12_28's leader
brakes at 5.9 m/s² from 32 m/s, the ego at 0.75 s headway yields at 1 m/s² while the gap closes and
falls back when a full brake no longer stops it; OSC_CutIn-1_2's cut-in brakes at 5 m/s² to a stop
right after it is in. A driver sees the brake lights and brakes with it.

The planner keeps, per obstacle id, the speeds along the route its cycles saw (``SpeedTracker``). An
obstacle ahead in one of the ego's lanes, moving along it and slowing at more than ``braking_decel``
(the least-squares slope over the last ``TRACK_WINDOW`` s, at least ``MIN_SPAN`` s of samples, and
``MIN_T_STAT`` standard errors from 0), is a braking leader: each of its checked modes is re-timed along
its own path so that it covers no more than the distance of braking on at that rate to a stop
(``with_braking_leaders``), and the yield streams aim behind where it will stand. It is never
further ahead than its prediction says, so for the ego behind it the check only gets stricter.
Only leaders are re-timed: a crossing or oncoming vehicle that brakes may not stop where braking on
would stop it, and holding it back there would clear its path too early.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ffjax.predict import Prediction

__all__ = ["MIN_SPAN", "MIN_T_STAT", "TRACK_WINDOW", "SpeedTracker", "braking_leaders", "with_braking_leaders"]

#: s: the tracker fits each obstacle's deceleration over the speeds of this long a past
TRACK_WINDOW = 1.0
#: s: an obstacle needs speeds spanning at least this long (four 0.2 s cycles) for a deceleration estimate
MIN_SPAN = 0.55
#: the estimate counts only where the fitted slope is this many standard errors from 0 (the speeds lie close to a
#: line). Recorded speeds are noisy: USA_US101-10_1's leaders jump by 1.5 m/s between cycles (10.8, 9.2, 9.8 m/s)
#: and USA_US101-12_3's by 1 m/s, and a plain slope over a few cycles read that as braking at 3-5 m/s²: the ego
#: yielded at 3-4 m/s² for one cycle, took it back the next, and was rear-ended. A leader that really brakes
#: (CHN_Tianjin-12_28: 5.9 m/s² throughout) fits its line within centimetres per second.
MIN_T_STAT = 4.0


class SpeedTracker:
    """Speeds along the route per obstacle id over the last ``TRACK_WINDOW`` s of planning cycles."""

    def __init__(self, window: float = TRACK_WINDOW):
        self.window = window
        self._samples: dict[int, deque] = {}
        self._last = -np.inf          # s: the latest time a sample was recorded at

    def update(self, time: float, ids: np.ndarray, speed: np.ndarray) -> None:
        """Record ``speed [M]`` (m/s) of obstacles ``ids [M]`` at ``time`` (s); forget ids not seen for a window.
        A time at or before the last one recorded (a repeated or restarted cycle) starts every track afresh."""
        if time <= self._last:
            self.clear()
        for oid, v in zip(np.asarray(ids).tolist(), np.asarray(speed, float).tolist()):
            self._samples.setdefault(int(oid), deque()).append((float(time), v))
            self._last = float(time)
        for oid in list(self._samples):
            track = self._samples[oid]
            while track and track[0][0] < time - self.window - 1e-9:
                track.popleft()
            if not track:
                del self._samples[oid]

    def acceleration(self, ids: np.ndarray) -> np.ndarray:
        """``[M]`` least-squares slope of each id's recorded speeds (m/s²); NaN with less than ``MIN_SPAN`` s, 0
        where the slope is within ``MIN_T_STAT`` standard errors of 0 (noise, not a steady change of speed)."""
        out = np.full(len(ids), np.nan)
        for i, oid in enumerate(np.asarray(ids).tolist()):
            track = self._samples.get(int(oid))
            if not track or track[-1][0] - track[0][0] < MIN_SPAN - 1e-9:
                continue
            t, v = np.array(track).T
            out[i] = _significant_slope(t - t[-1], v)
        return out

    def clear(self) -> None:
        self._samples.clear()
        self._last = -np.inf


def _significant_slope(t: np.ndarray, v: np.ndarray) -> float:
    """The least-squares slope of ``v`` over ``t`` ([n >= 3]), or 0 where it is within ``MIN_T_STAT`` standard
    errors of 0."""
    centred = t - t.mean()
    spread = float(centred @ centred)
    slope = float(centred @ (v - v.mean())) / spread
    residual = v - v.mean() - slope * centred
    stderr = np.sqrt(float(residual @ residual) / (len(t) - 2) / spread)
    return slope if abs(slope) >= MIN_T_STAT * stderr else 0.0


def braking_leaders(scene, accel: np.ndarray, braking_decel: float) -> np.ndarray:
    """``[M]`` bool: obstacles of ``scene`` (a ``Scene``) ahead of the ego's centre in one of its lanes, moving
    along the route, whose ``accel [M]`` (m/s², NaN = unknown) is below -``braking_decel``."""
    m = len(scene.obstacle_s)
    in_lane = np.array([lane != "off" for lane in scene.obstacle_lane], bool).reshape(m)
    ahead = np.asarray(scene.obstacle_s) > float(scene.start.s)
    moving = np.asarray(scene.obstacle_v) > 0.0
    with np.errstate(invalid="ignore"):
        braking = np.nan_to_num(accel, nan=0.0) < -braking_decel
    return in_lane & ahead & moving & braking


def with_braking_leaders(prediction: Prediction, rows: np.ndarray, accel: np.ndarray) -> Prediction:
    """``prediction`` with the modes of the obstacles ``rows [M]`` (bool) re-timed: along each mode's own path
    an obstacle covers min(its predicted distance, the distance of braking at ``accel [M]`` m/s² (< 0) from the
    mode's first-step speed to a stop) by each time step. Positions and headings are interpolated along the path."""
    if not np.any(rows):
        return prediction
    xy = np.array(prediction.xy, np.float64)                                  # [M,K,S,2]
    yaw = np.unwrap(np.array(prediction.yaw, np.float64), axis=-1)            # [M,K,S]
    idx = np.flatnonzero(rows)
    t = np.asarray(prediction.t, np.float64)
    path = xy[idx]                                                            # [R,K,S,2]
    step = np.linalg.norm(np.diff(path, axis=2), axis=-1)                     # [R,K,S-1]
    covered = np.concatenate([np.zeros(step.shape[:2] + (1,)), np.cumsum(step, axis=2)], axis=2)   # [R,K,S]
    v0 = step[..., 0] / (t[1] - t[0])                                          # [R,K]
    decel = -np.asarray(accel, np.float64)[idx][:, None]                      # [R,1] > 0
    t_stop = v0 / decel
    tau = np.minimum(t[None, None], t_stop[..., None])
    braked = v0[..., None] * tau - 0.5 * decel[..., None] * tau ** 2           # [R,K,S]
    target = np.minimum(covered, braked)
    # The segment of the path each target distance falls in, and how far into it.
    seg = np.clip((covered[..., None, :] <= target[..., :, None]).sum(-1) - 1, 0, covered.shape[-1] - 2)
    lo = np.take_along_axis(covered, seg, -1)
    length = np.take_along_axis(step, seg, -1)
    w = np.where(length > 1e-9, np.clip((target - lo) / np.maximum(length, 1e-9), 0.0, 1.0), 0.0)
    p0 = np.take_along_axis(path, seg[..., None], 2)
    p1 = np.take_along_axis(path, seg[..., None] + 1, 2)
    y0 = np.take_along_axis(yaw[idx], seg, -1)
    y1 = np.take_along_axis(yaw[idx], seg + 1, -1)
    xy[idx] = p0 + w[..., None] * (p1 - p0)
    yaw[idx] = y0 + w * (y1 - y0)
    return Prediction(prediction.t, xy.astype(np.float32), yaw.astype(np.float32), prediction.prob,
                      prediction.length, prediction.width, prediction.ids)
