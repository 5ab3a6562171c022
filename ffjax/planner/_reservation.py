"""Conflict-zone reservation: a predictor-agnostic safety layer at intersections.

Where the ego's route crosses another lane (``WorldView.conflict_s``), every
predicted mode that comes near the conflict zone *reserves* the whole zone for
the time it is near, widened by a margin. The reservation is a virtual obstacle
row (a box covering the zone on the ego path) present only while reserved. It
makes the planner wait for a gap even when the predicted path only grazes the
zone: a constant-velocity prediction of a turning vehicle goes straight on, past
the point where it really crosses. Once the ego is inside the zone it is
committed, and the reservation is dropped (the real predictions still count).
"""
from __future__ import annotations

import numpy as np

from ffjax.predict import Prediction

__all__ = ["with_conflict_reservation"]

_FAR = 1e5


def with_conflict_reservation(prediction: Prediction, path, zone, ego_s: float, ego_half: float, *,
                              lane_width: float, extra_radius: float, margin_steps: int) -> Prediction:
    """``prediction`` plus one virtual row per obstacle (``ids`` = -1 - obstacle row) reserving ``zone``.

    Args:
        path: the ego's route (``ReferencePath``); zone: (s_start, s_end) on it, m.
        ego_s, ego_half: the ego's arclength and half length, m.
        lane_width: width of the reserved box, m.
        extra_radius: a mode reserves the zone while its centre is within half the zone length + its half
            length + this distance of the zone centre, m.
        margin_steps: the reservation starts and ends this many grid steps earlier / later.
    """
    m = prediction.num_obstacles
    if zone is None or m == 0 or ego_s + ego_half > zone[0]:
        return prediction
    s_mid, half_len = 0.5 * (zone[0] + zone[1]), 0.5 * (zone[1] - zone[0])
    x, y, theta, _, _ = path.interpolate(s_mid)
    d = np.hypot(prediction.xy[..., 0] - x, prediction.xy[..., 1] - y)              # [M,K,S]
    near = d < (half_len + 0.5 * prediction.length[:, None, None] + extra_radius)
    if margin_steps:
        padded = np.pad(near, ((0, 0), (0, 0), (margin_steps, margin_steps)))
        windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * margin_steps + 1, axis=2)
        near = np.asarray(windows.any(axis=-1))
    xy = np.where(near[..., None], np.array([x, y], np.float32), np.float32(_FAR))
    yaw = np.full(near.shape, theta, np.float32)
    return Prediction(prediction.t, np.concatenate([prediction.xy, xy]), np.concatenate([prediction.yaw, yaw]),
                      np.concatenate([prediction.prob, prediction.prob]),
                      np.concatenate([prediction.length, np.full(m, 2 * half_len, np.float32)]),
                      np.concatenate([prediction.width, np.full(m, lane_width, np.float32)]),
                      np.concatenate([prediction.ids, -1 - np.arange(m)]))
