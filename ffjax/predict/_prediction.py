"""The array hand-off from every predictor to the planner (DESIGN.md ``Prediction``)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ffjax.world import PredictionError

__all__ = ["Prediction"]

# Tolerance on the time grid (t[0] = 0, uniform step), s: as the planner's dt check.
TIME_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class Prediction:
    """Predicted futures of M obstacles, K modes each, on a time grid of S steps.

    Attributes:
        t: ``[S]`` time relative to now, s (t[0] = 0, uniform step).
        xy: ``[M,K,S,2]`` footprint centre, m, scenario frame.
        yaw: ``[M,K,S]`` heading, rad.
        prob: ``[M,K]`` mode probabilities, each row sums to 1.
        length, width: ``[M]`` footprint, m.
        ids: ``[M]`` obstacle ids.
    All float arrays are float32 (t float64). Validated on construction (``PredictionError``, a
    ``ValueError``, naming the field): shapes, finite values, sizes > 0, probability rows, and a finite
    uniform time grid from t[0] = 0 with at least two steps when there are obstacles.
    """

    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    prob: np.ndarray
    length: np.ndarray
    width: np.ndarray
    ids: np.ndarray

    def __post_init__(self):
        xy = np.asarray(self.xy, dtype=np.float32)
        if xy.ndim != 4 or xy.shape[-1] != 2:
            raise PredictionError("Prediction", "xy", f"expected shape [M,K,S,2], got {xy.shape}")
        m, k, s, _ = xy.shape
        expected = {"t": (s,), "yaw": (m, k, s), "prob": (m, k), "length": (m,), "width": (m,), "ids": (m,)}
        for name, shape in expected.items():
            if np.shape(getattr(self, name)) != shape:
                raise PredictionError("Prediction", name, f"expected shape {shape} ([M,K,S]=[{m},{k},{s}]), "
                                                          f"got {np.shape(getattr(self, name))}")
        ids = np.asarray(self.ids)
        for name in ("xy", "yaw", "prob", "length", "width"):
            bad = ~np.isfinite(np.asarray(getattr(self, name), dtype=np.float64))
            if bad.any():
                row = int(np.argwhere(bad)[0][0])
                raise PredictionError("Prediction", name, f"NaN or inf for obstacle row {row} (id {ids[row]})")
        for name in ("length", "width"):
            size = np.asarray(getattr(self, name), dtype=np.float64)
            if m and not (size > 0).all():
                row = int(np.argmin(size > 0))
                raise PredictionError("Prediction", f"{name}[{row}]", f"must be > 0 m (obstacle id {ids[row]})",
                                      float(size[row]))
        prob = np.asarray(self.prob, dtype=np.float64)
        if m and (np.any(prob < 0) or not np.allclose(prob.sum(axis=1), 1.0, atol=1e-4)):
            raise PredictionError("Prediction", "prob", "rows must be non-negative and sum to 1")
        _check_time_grid(np.asarray(self.t, dtype=np.float64), m)
        object.__setattr__(self, "xy", xy)
        for name in ("yaw", "prob", "length", "width"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=np.float32))
        object.__setattr__(self, "t", np.asarray(self.t, dtype=np.float64))
        object.__setattr__(self, "ids", np.asarray(self.ids, dtype=np.int64))

    @property
    def num_obstacles(self) -> int:
        return self.xy.shape[0]

    @property
    def num_modes(self) -> int:
        return self.xy.shape[1]

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    def top_modes(self, k: int) -> "Prediction":
        """The ``k`` most probable modes of every obstacle, most probable first, renormalised."""
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        k = min(k, self.num_modes)
        order = np.argsort(-self.prob, axis=1, kind="stable")[:, :k]
        rows = np.arange(self.num_obstacles)[:, None]
        prob = self.prob[rows, order]
        prob = prob / np.maximum(prob.sum(axis=1, keepdims=True), 1e-12)
        return Prediction(self.t, self.xy[rows, order], self.yaw[rows, order], prob, self.length, self.width, self.ids)

    @staticmethod
    def empty(t) -> "Prediction":
        """No obstacles (M = 0, K = 1) on time grid ``t``."""
        s = len(t)
        return Prediction(np.asarray(t), np.zeros((0, 1, s, 2)), np.zeros((0, 1, s)), np.zeros((0, 1)),
                          np.zeros(0), np.zeros(0), np.zeros(0, dtype=np.int64))


def _check_time_grid(t: np.ndarray, num_obstacles: int) -> None:
    """``t [S]`` must be finite, start at 0 and be uniform with a positive step; S >= 2 when M > 0."""
    if not np.isfinite(t).all():
        step = int(np.argmin(np.isfinite(t)))
        raise PredictionError("Prediction", f"t[{step}]", "must be finite", float(t[step]))
    if num_obstacles and len(t) < 2:
        raise PredictionError("Prediction", "t", f"{num_obstacles} obstacles need at least 2 time steps, got {len(t)}")
    if len(t) and abs(t[0]) > TIME_TOL:
        raise PredictionError("Prediction", "t[0]", "must be 0 (t is relative to now)", float(t[0]))
    if len(t) >= 2:
        steps = np.diff(t)
        if not steps[0] > TIME_TOL:
            raise PredictionError("Prediction", "t[1] - t[0]", "time step must be positive", float(steps[0]))
        off = np.abs(steps - steps[0])
        if off.max() > TIME_TOL:
            k = int(np.argmax(off))
            raise PredictionError("Prediction", "t", f"not uniform: step {k} is {steps[k]:.6g} s, step 0 is "
                                                      f"{steps[0]:.6g} s")
