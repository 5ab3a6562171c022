"""Conflict-zone reservation: a predictor-agnostic safety layer at intersections.

Where the ego's route crosses another lane (``WorldView.conflict_s``), every
predicted mode that comes near the conflict zone *reserves* the whole zone for
the time it is near, widened by a margin. The reservation is a virtual obstacle
rows (boxes covering the zone along the ego path) present only while reserved. It
makes the planner wait for a gap even when the predicted path only grazes the
zone: a constant-velocity prediction of a turning vehicle goes straight on, past
the point where it really crosses. Once the ego is inside the zone it is
committed, and the reservation is dropped (the real predictions still count).
"""
from __future__ import annotations

import numpy as np

from ffjax.predict import Prediction

__all__ = ["RESERVATION_PIECES", "with_conflict_reservation"]

_FAR = 1e5
RESERVATION_PIECES = 4          # boxes covering a conflict zone
_OVERLAP = 0.5                  # m each box reaches past the next one's start (no gaps inside a curve)


def with_conflict_reservation(prediction: Prediction, path, zone, ego_s: float, ego_half: float, *,
                              lane_width: float, extra_radius: float, margin_steps: int,
                              pieces: int = RESERVATION_PIECES, all_modes: Prediction | None = None,
                              ignore: np.ndarray | None = None) -> Prediction:
    """``prediction`` plus ``pieces`` virtual rows (``ids`` = -1 - piece) that together reserve ``zone``
    while any mode of any obstacle is near it.

    The zone is covered by ``pieces`` boxes along the ego path, each square to the path where it starts:
    one box tangent at the zone's middle sticks out of a curved zone (a left turn's zone has R ≈ 5 m)
    towards the approaching ego and blocks the stop position before it. Every row's K modes are the same reservation.

    Args:
        path: the ego's route (``ReferencePath``); zone: (s_start, s_end) on it, m.
        ego_s, ego_half: the ego's arclength and half length, m.
        lane_width: width of the reserved boxes, m.
        extra_radius: a mode reserves the zone while its centre is within half the zone length + its half
            length + this distance of the zone centre, m.
        margin_steps: the reservation starts and ends this many grid steps earlier / later.
        pieces: boxes covering the zone (static: the row count).
        all_modes: the same prediction with every mode (``prediction`` may hold only the modes the planner checks):
            any of its modes near the zone reserves it. A reservation that only the two most probable modes set
            is as wrong as they are: a learned predictor's top modes miss often enough (issue 17: top-1 FDE
            above constant velocity) to send the ego into the zone when the oncoming car arrives.
        ignore: ``[M]`` bool, obstacles that reserve nothing: the followers behind the ego in its own lane
            (``Scene.followers``) cross the zone after it on its own path, and their collisions are the
            follower's to avoid (``PlannerConfig.followers_yield``). Without this mask a follower reserving the
            zone stopped the ego before it at 3.5 m/s² with that follower 13 m behind (BEL_Zwevegem-1_5).
    """
    m = prediction.num_obstacles
    if zone is None or m == 0 or ego_s + ego_half > zone[0]:
        return prediction
    s_mid, half_len = 0.5 * (zone[0] + zone[1]), 0.5 * (zone[1] - zone[0])
    x, y, _, _, _ = path.interpolate(s_mid)
    source = all_modes if all_modes is not None else prediction
    if source.xy.shape[0] != m or source.xy.shape[2] != prediction.xy.shape[2]:
        raise ValueError(f"with_conflict_reservation: all_modes has {source.xy.shape[0]} obstacles and "
                         f"{source.xy.shape[2]} steps, the prediction {m} and {prediction.xy.shape[2]}")
    d = np.hypot(source.xy[..., 0] - x, source.xy[..., 1] - y)                      # [M,K',S]
    near = d < (half_len + 0.5 * source.length[:, None, None] + extra_radius)         # [M,K',S]
    # A mode leaving the zone keeps it for the whole radius too: releasing it once a mode moves away (code
    # 22b4043) let the ego into CHN_SIND-834_1203's zone, where a car first seen 0.7 s before hit it (the
    # folder's at-fault collisions 3 -> 4, no success gained).
    if ignore is not None:
        if np.shape(ignore) != (m,):
            raise ValueError(f"with_conflict_reservation: ignore has shape {np.shape(ignore)}, expected ({m},)")
        near = near & ~np.asarray(ignore, bool)[:, None, None]
    near = near.any(axis=(0, 1))                                                       # [S]
    if margin_steps:
        padded = np.pad(near, (margin_steps, margin_steps))
        near = np.asarray(np.lib.stride_tricks.sliding_window_view(padded, 2 * margin_steps + 1).any(axis=-1))
    piece_len = (zone[1] - zone[0]) / pieces
    # Each box starts on the path at its piece's first point, square to the path there, and reaches a bit
    # beyond the next one: the first box's rear edge is the zone's entry line, which a stop before the
    # zone must not cross, with no corner sticking out towards the approaching ego.
    rx, ry, ptheta, _, _ = path.interpolate(zone[0] + piece_len * np.arange(pieces))
    length = np.full(pieces, piece_len + _OVERLAP, np.float32)
    k, steps = prediction.xy.shape[1], prediction.xy.shape[2]
    centres = np.stack([rx + 0.5 * length * np.cos(ptheta), ry + 0.5 * length * np.sin(ptheta)], -1)
    centres = centres.astype(np.float32)                                               # [P,2]
    xy = np.where(near[None, None, :, None], centres[:, None, None, :], np.float32(_FAR))
    xy = np.broadcast_to(xy, (pieces, k, steps, 2))
    yaw = np.broadcast_to(np.asarray(ptheta, np.float32)[:, None, None], (pieces, k, steps))
    return Prediction(prediction.t, np.concatenate([prediction.xy, xy]), np.concatenate([prediction.yaw, yaw]),
                      np.concatenate([prediction.prob, np.full((pieces, k), 1.0 / k, np.float32)]),
                      np.concatenate([prediction.length, length]),
                      np.concatenate([prediction.width, np.full(pieces, lane_width, np.float32)]),
                      np.concatenate([prediction.ids, -1 - np.arange(pieces)]))
