"""Cartesian <-> Frenet state conversion on a ``ReferencePath``.

Frenet states are time derivatives (``s, ds, dds, l, dl, ddl``), as the
sampling streams use them. The formulas are the standard ones of Werling et
al. (2010), written with the arclength derivatives l' = dl/ds and l'' of the
lateral offset; they need the reference curvature and its derivative and the
vehicle's path curvature. Projection is exact for the piecewise-linear path
(a few Newton steps on the foot point), so a round trip is exact to rounding.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._reference import ReferencePath

__all__ = ["CartesianState", "FrenetState", "project", "to_frenet", "to_cartesian"]


@dataclass(frozen=True)
class CartesianState:
    """x, y (m), yaw (rad), v (m/s), a (m/s², along the path), kappa (1/m): scalars or same-shape arrays."""

    x: float | np.ndarray
    y: float | np.ndarray
    yaw: float | np.ndarray
    v: float | np.ndarray
    a: float | np.ndarray = 0.0
    kappa: float | np.ndarray = 0.0


@dataclass(frozen=True)
class FrenetState:
    """s, ds, dds (m, m/s, m/s²) and l, dl, ddl (time derivatives): scalars or same-shape arrays."""

    s: float | np.ndarray
    ds: float | np.ndarray
    dds: float | np.ndarray
    l: float | np.ndarray
    dl: float | np.ndarray
    ddl: float | np.ndarray


def project(path: ReferencePath, x, y, *, iterations: int = 3):
    """Foot point of (x, y) on ``path``: returns (s, l), l positive to the left.

    Starts from the nearest vertex and refines s with Newton steps on
    (p - r(s)) . t(s) = 0 using the interpolated heading.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    flat = np.stack([x.ravel(), y.ravel()], axis=1)
    if not np.all(np.isfinite(flat)):
        raise ValueError("project: x, y contain NaN or inf")
    pts = np.stack([path.x, path.y], axis=1)
    nearest = np.empty(len(flat), dtype=np.int64)
    for start in range(0, len(flat), 256):  # bounded memory for large queries
        chunk = flat[start:start + 256]
        nearest[start:start + 256] = np.argmin(((chunk[:, None, :] - pts[None]) ** 2).sum(-1), axis=1)
    s = path.s[nearest]
    for _ in range(iterations):
        rx, ry, th, kappa, _ = path.interpolate(s)
        dx, dy = flat[:, 0] - rx, flat[:, 1] - ry
        along = dx * np.cos(th) + dy * np.sin(th)
        lat = -dx * np.sin(th) + dy * np.cos(th)
        s = s + along / np.maximum(1.0 - kappa * lat, 0.1)
    rx, ry, th, _, _ = path.interpolate(s)
    l = -(flat[:, 0] - rx) * np.sin(th) + (flat[:, 1] - ry) * np.cos(th)
    return s.reshape(x.shape), l.reshape(x.shape)


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def to_frenet(path: ReferencePath, state: CartesianState) -> FrenetState:
    """Cartesian state -> Frenet state (time derivatives)."""
    s, l = project(path, state.x, state.y)
    _, _, th_r, k_r, dk_r = path.interpolate(s)
    dtheta = _wrap(np.asarray(state.yaw) - th_r)
    one_kl = 1.0 - k_r * l
    if np.any(one_kl <= 0):
        raise ValueError("to_frenet: state lies beyond the reference path's centre of curvature (1 - kappa*l <= 0)")
    cos_d, tan_d = np.cos(dtheta), np.tan(dtheta)
    v, a, k_x = np.asarray(state.v, float), np.asarray(state.a, float), np.asarray(state.kappa, float)
    l1 = one_kl * tan_d
    curv_term = k_x * one_kl / cos_d - k_r
    l2 = -(dk_r * l + k_r * l1) * tan_d + one_kl / cos_d ** 2 * curv_term
    ds = v * cos_d / one_kl
    dds = (a - ds ** 2 / cos_d * (l1 * curv_term - (dk_r * l + k_r * l1))) * cos_d / one_kl
    return FrenetState(s=s, ds=ds, dds=dds, l=l, dl=l1 * ds, ddl=l2 * ds ** 2 + l1 * dds)


def to_cartesian(path: ReferencePath, state: FrenetState) -> CartesianState:
    """Frenet state -> Cartesian state. At standstill (ds = 0) l' is taken as 0."""
    s, l = np.asarray(state.s, float), np.asarray(state.l, float)
    ds, dds = np.asarray(state.ds, float), np.asarray(state.dds, float)
    rx, ry, th_r, k_r, dk_r = path.interpolate(s)
    moving = np.abs(ds) > 1e-9
    safe_ds = np.where(moving, ds, 1.0)
    l1 = np.where(moving, np.asarray(state.dl) / safe_ds, 0.0)
    l2 = np.where(moving, (np.asarray(state.ddl) - l1 * dds) / safe_ds ** 2, 0.0)
    one_kl = 1.0 - k_r * l
    dtheta = np.arctan2(l1, one_kl)
    cos_d, tan_d = np.cos(dtheta), np.tan(dtheta)
    x = rx - l * np.sin(th_r)
    y = ry + l * np.cos(th_r)
    v = ds * one_kl / cos_d
    k_x = ((l2 + (dk_r * l + k_r * l1) * tan_d) * cos_d ** 2 / one_kl + k_r) * cos_d / one_kl
    a = dds * one_kl / cos_d + ds ** 2 / cos_d * (l1 * (k_x * one_kl / cos_d - k_r) - (dk_r * l + k_r * l1))
    return CartesianState(x=x, y=y, yaw=th_r + dtheta, v=v, a=a, kappa=k_x)
