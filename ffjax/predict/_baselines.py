"""The predictor interface and the kinematic / ground-truth baselines.

Every predictor answers on the grid t_k = k·dt, k = 0..num_steps−1, where
t = 0 is the history's last step (now). Obstacles not observed at now keep
their row (M is fixed for the planner) and *hold their last valid state*
(standing still, one mode); obstacles never observed stand still at the
origin of their history arrays. An observed step whose state is NaN/inf counts as
unobserved (``checked_history`` warns naming the agent), so it never reaches the others.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from ffjax.world import MapFeatures, ObstacleHistory, ObstacleTrack

from ._grid import CurrentState, checked_history, current_state, time_grid
from ._prediction import Prediction

__all__ = ["Predictor", "ConstantVelocityPredictor", "ConstantAccelerationPredictor", "GroundTruthPredictor"]


class Predictor(Protocol):
    """Anything that turns an obstacle history (and optionally a map) into a ``Prediction``."""

    def predict(self, history: ObstacleHistory, map_features: MapFeatures | None, *, dt: float,
                num_steps: int) -> Prediction:
        """``Prediction`` of every history row on t_k = k·dt, k < num_steps (t = 0 = now)."""
        ...


def single_mode(history: ObstacleHistory, t: np.ndarray, xy: np.ndarray, yaw: np.ndarray) -> Prediction:
    """One-mode ``Prediction`` from ``xy [M,S,2]``, ``yaw [M,S]``."""
    m = xy.shape[0]
    return Prediction(t, xy[:, None], yaw[:, None], np.ones((m, 1)), np.asarray(history.length),
                      np.asarray(history.width), np.asarray(history.ids))


def _rollout(state: CurrentState, t: np.ndarray, accel: np.ndarray, turn_rate: np.ndarray,
             *, substep: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    """Integrate v(t) = max(v0 + a·t, 0), yaw(t) = yaw0 + ω·t; returns ``xy [M,S,2]``, ``yaw [M,S]``."""
    n = int(np.ceil(t[-1] / substep)) if t[-1] > 0 else 0
    tau = np.linspace(0.0, t[-1], n + 1) if n else np.zeros(1)
    h = tau[1] - tau[0] if n else 0.0
    v = np.maximum(state.v[:, None] + accel[:, None] * tau[None], 0.0)
    yaw = state.yaw[:, None] + turn_rate[:, None] * tau[None]
    # trapezoidal integration of the velocity vector
    vel = np.stack([v * np.cos(yaw), v * np.sin(yaw)], axis=-1)
    pos = np.concatenate([np.zeros_like(vel[:, :1]), np.cumsum(0.5 * h * (vel[:, 1:] + vel[:, :-1]), axis=1)], 1)
    f = t / h if n else np.zeros_like(t)
    lo = np.minimum(np.floor(f).astype(int), n)
    hi = np.minimum(lo + 1, n)
    w = (f - lo)[None, :, None]
    xy = state.xy[:, None] + pos[:, lo] + w * (pos[:, hi] - pos[:, lo])
    yaw_t = state.yaw[:, None] + turn_rate[:, None] * t[None]
    return xy, yaw_t


class ConstantVelocityPredictor:
    """Each observed obstacle keeps its current speed and heading: x(t) = x0 + v·t·(cos ψ, sin ψ)."""

    def predict(self, history: ObstacleHistory, map_features: MapFeatures | None = None, *, dt: float,
                num_steps: int) -> Prediction:
        history = checked_history(history)
        t = time_grid(dt, num_steps)
        st = current_state(history)
        direction = np.stack([np.cos(st.yaw), np.sin(st.yaw)], axis=-1)
        xy = st.xy[:, None] + st.v[:, None, None] * t[None, :, None] * direction[:, None]
        return single_mode(history, t, xy, np.repeat(st.yaw[:, None], len(t), axis=1))


def _slope(history: ObstacleHistory, values: np.ndarray, st: CurrentState, window: float) -> np.ndarray:
    """Least-squares rate of change of ``values [M,H]`` over the last ``window`` s of contiguous valid steps."""
    t = np.asarray(history.t, dtype=np.float64)
    valid = np.asarray(history.valid, dtype=bool)
    out = np.zeros(len(values))
    for i in np.flatnonzero(st.valid_now):
        j = st.last[i]
        k = j
        while k > 0 and valid[i, k - 1] and t[j] - t[k - 1] <= window + 1e-9:
            k -= 1
        if j - k >= 2:
            out[i] = np.polyfit(t[k:j + 1] - t[j], values[i, k:j + 1], 1)[0]
    return out


class ConstantAccelerationPredictor:
    """Constant longitudinal acceleration and turn rate, both fitted over the last ``window`` s.

    The speed never goes negative (the obstacle stops instead); the fitted
    acceleration is clipped to ``accel_limits`` (m/s²) and the turn rate to
    ±``max_turn_rate`` (rad/s) so one noisy recorded step cannot swing it far.
    """

    def __init__(self, *, window: float = 1.0, accel_limits: tuple[float, float] = (-8.0, 4.0),
                 max_turn_rate: float = 0.5):
        if window <= 0:
            raise ValueError(f"window must be positive, got {window}")
        self.window, self.accel_limits, self.max_turn_rate = window, accel_limits, max_turn_rate

    def predict(self, history: ObstacleHistory, map_features: MapFeatures | None = None, *, dt: float,
                num_steps: int) -> Prediction:
        history = checked_history(history)
        t = time_grid(dt, num_steps)
        st = current_state(history)
        accel = np.clip(_slope(history, np.asarray(history.v, np.float64), st, self.window), *self.accel_limits)
        omega = np.clip(_slope(history, np.unwrap(np.asarray(history.yaw, np.float64), axis=1), st, self.window),
                        -self.max_turn_rate, self.max_turn_rate)
        xy, yaw = _rollout(st, t, accel, omega)
        return single_mode(history, t, xy, yaw)


class GroundTruthPredictor:
    """The recorded future as one mode (for ablations).

    Beyond a track's last state the obstacle continues at constant velocity
    (its last speed and heading); an obstacle without a track falls back to
    constant velocity from its history.
    """

    def __init__(self, tracks: list[ObstacleTrack]):
        self.tracks = {tr.obstacle_id: tr for tr in tracks}

    def predict(self, history: ObstacleHistory, map_features: MapFeatures | None = None, *, dt: float,
                num_steps: int) -> Prediction:
        history = checked_history(history)
        fallback = ConstantVelocityPredictor().predict(history, None, dt=dt, num_steps=num_steps)
        t = fallback.t
        xy, yaw = fallback.xy[:, 0].astype(np.float64), fallback.yaw[:, 0].astype(np.float64)
        now = float(np.asarray(history.t)[-1])
        valid_now = current_state(history).valid_now
        for i, oid in enumerate(np.asarray(history.ids)):
            tr = self.tracks.get(int(oid))
            if tr is None or not valid_now[i]:
                continue
            ta = np.clip(now + t, tr.t[0], tr.t[-1])
            extra = np.maximum(now + t - tr.t[-1], 0.0)
            xy[i, :, 0] = np.interp(ta, tr.t, tr.x) + extra * tr.v[-1] * np.cos(tr.yaw[-1])
            xy[i, :, 1] = np.interp(ta, tr.t, tr.y) + extra * tr.v[-1] * np.sin(tr.yaw[-1])
            yaw[i] = np.interp(ta, tr.t, tr.yaw)
        return single_mode(history, t, xy, yaw)

