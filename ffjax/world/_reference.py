"""Reference paths: smooth centre lines resampled at a uniform arclength step.

A ``ReferencePath`` is the array contract of DESIGN.md (``s, x, y, theta,
kappa``, each ``[P]``, uniform ``ds``) so that downstream interpolation is an
index computation. Curvature comes from a smoothed polyline, so lanelet joints
(duplicated or kinked vertices) do not produce spikes.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["ReferencePath", "reference_path_from_polyline"]


@dataclass(frozen=True, eq=False)
class ReferencePath:
    """A centre line on a uniform arclength grid.

    Attributes:
        s: ``[P]`` arclength, m, ``s[i] = s[0] + i*ds``.
        x, y: ``[P]`` position, m.
        theta: ``[P]`` heading, rad (unwrapped, continuous).
        kappa: ``[P]`` curvature, 1/m (positive = turning left).
        lanelet_ids: ``[P]`` the lanelet each point came from (-1 if unknown).
        segments: the lanelets along the path with their arclength extents.
    """

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    lanelet_ids: np.ndarray = field(default=None)  # type: ignore[assignment]
    segments: tuple = ()  # ((lanelet_id, s_start, s_end), ...) in path order

    def __post_init__(self):
        n = len(self.s)
        if self.lanelet_ids is None:
            object.__setattr__(self, "lanelet_ids", np.full(n, -1, dtype=np.int64))
        for name in ("s", "x", "y", "theta", "kappa", "lanelet_ids"):
            arr = getattr(self, name)
            if np.shape(arr) != (n,):
                raise ValueError(f"ReferencePath.{name}: expected shape [P]=({n},), got {np.shape(arr)}")
        if n < 2:
            raise ValueError(f"ReferencePath needs at least 2 points, got {n}")

    @property
    def ds(self) -> float:
        return float(self.s[1] - self.s[0])

    @property
    def length(self) -> float:
        return float(self.s[-1] - self.s[0])

    @property
    def dkappa(self) -> np.ndarray:
        """``[P]`` d kappa / ds, 1/m², by central differences."""
        return np.gradient(self.kappa, self.ds)

    def _index(self, s: np.ndarray):
        u = (np.asarray(s, dtype=np.float64) - self.s[0]) / self.ds
        i = np.clip(np.floor(u).astype(np.int64), 0, len(self.s) - 2)
        return i, u - i

    def interpolate(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Point on the path at arclength ``s`` (any shape): x, y, theta, kappa, dkappa.

        Position and heading are linear in each cell; beyond either end the
        path continues straight along its end heading.
        """
        i, w = self._index(s)
        s = np.asarray(s, dtype=np.float64)
        theta = self.theta[i] + w * (self.theta[i + 1] - self.theta[i])
        x = self.x[i] + w * (self.x[i + 1] - self.x[i])
        y = self.y[i] + w * (self.y[i + 1] - self.y[i])
        beyond = np.where(s > self.s[-1], s - self.s[-1], np.where(s < self.s[0], s - self.s[0], 0.0))
        outside = beyond != 0.0
        kappa = np.where(outside, 0.0, self.kappa[i] + w * (self.kappa[i + 1] - self.kappa[i]))
        dk = self.dkappa
        dkappa = np.where(outside, 0.0, dk[i] + w * (dk[i + 1] - dk[i]))
        return x, y, theta, kappa, dkappa

    def lanelet_at(self, s: float) -> int:
        """Lanelet id at arclength ``s`` (-1 if the path has no lanelet information)."""
        for lanelet_id, _, end in self.segments:
            if s < end:
                return lanelet_id
        return self.segments[-1][0] if self.segments else -1


def _arclength(xy: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(xy, axis=0), axis=1))])


def _resample(xy: np.ndarray, step: float) -> tuple[np.ndarray, np.ndarray]:
    s = _arclength(xy)
    n = max(int(np.floor(s[-1] / step)) + 1, 2)
    s_new = np.linspace(0.0, (n - 1) * step, n)  # uniform; drops a last partial step
    return s_new, np.stack([np.interp(s_new, s, xy[:, 0]), np.interp(s_new, s, xy[:, 1])], axis=1)


def _smooth(xy: np.ndarray, sigma_pts: float) -> np.ndarray:
    """Gaussian smoothing with point-reflection padding (keeps end points and end tangents)."""
    if sigma_pts <= 0 or len(xy) < 3:
        return xy
    half = int(np.ceil(3 * sigma_pts))
    k = np.exp(-0.5 * (np.arange(-half, half + 1) / sigma_pts) ** 2)
    k /= k.sum()
    pad = min(half, len(xy) - 1)
    head = 2 * xy[0] - xy[pad:0:-1]
    tail = 2 * xy[-1] - xy[-2:-pad - 2:-1]
    padded = np.concatenate([head, xy, tail])
    if pad < half:  # very short path: extend the padding linearly
        extra = half - pad
        padded = np.concatenate([np.repeat(padded[:1], extra, 0), padded, np.repeat(padded[-1:], extra, 0)])
    out = np.stack([np.convolve(padded[:, j], k, mode="valid") for j in range(2)], axis=1)
    out[0], out[-1] = xy[0], xy[-1]
    return out


def reference_path_from_polyline(xy, *, ds: float = 0.5, smoothing: float = 2.0,
                                 lanelet_ids=None) -> ReferencePath:
    """Build a ``ReferencePath`` from a polyline.

    Args:
        xy: ``[Q,2]`` vertices, m (duplicates are dropped).
        ds: resampling step, m.
        smoothing: standard deviation of the Gaussian smoothing, m (0 = none).
        lanelet_ids: optional ``[Q]`` lanelet id of each vertex.
    """
    xy = np.asarray(xy, dtype=np.float64)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"polyline: expected shape [Q,2], got {xy.shape}")
    if not np.all(np.isfinite(xy)):
        raise ValueError("polyline: contains NaN or inf")
    if ds <= 0:
        raise ValueError(f"ds must be positive, got {ds}")
    # Of two coincident vertices keep the later one, so a joint belongs to the lanelet that starts there.
    keep = np.concatenate([np.linalg.norm(np.diff(xy, axis=0), axis=1) > 1e-6, [True]])
    xy = xy[keep]
    ids = None if lanelet_ids is None else np.asarray(lanelet_ids)[keep]
    if len(xy) < 2:
        raise ValueError("polyline: needs at least two distinct vertices")
    fine = min(0.25, ds)
    s_fine, pts = _resample(xy, fine)
    pts = _smooth(pts, smoothing / fine)
    s, pts = _resample(pts, ds)
    d = np.gradient(pts, ds, axis=0)
    theta = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))
    kappa = np.gradient(theta, ds)
    segments: tuple = ()
    point_ids = np.full(len(s), -1, dtype=np.int64)   # -1: unknown lanelet
    if ids is not None:
        # Lanelet extents measured on the raw polyline, scaled to the smoothed length.
        s_vert = _arclength(xy) * (s[-1] / max(_arclength(xy)[-1], 1e-9))
        idx = np.clip(np.searchsorted(s_vert, s, side="right") - 1, 0, len(ids) - 1)
        starts = np.flatnonzero(np.concatenate([[True], ids[1:] != ids[:-1]]))
        bounds = np.append(s_vert[starts], s[-1])
        segments = tuple((int(ids[k]), float(bounds[j]), float(bounds[j + 1])) for j, k in enumerate(starts))
        point_ids = ids[idx].astype(np.int64)
    return ReferencePath(s=s, x=pts[:, 0], y=pts[:, 1], theta=theta, kappa=kappa, lanelet_ids=point_ids,
                         segments=segments)
