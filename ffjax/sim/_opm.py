"""Occupant's Preference Metric (OPM, Bellem et al.): comfort class of a driven trajectory.

The five maxima — longitudinal acceleration, deceleration, |lateral acceleration|,
|longitudinal jerk|, |lateral jerk| — are compared with each class's thresholds
in order, strictly (<); a value beyond every class is "abnormal", and the worst
class over the five values is the trajectory's class.

Jerk (one method for every planner): the driven states are sampled every cycle
(0.2 s); longitudinal acceleration is the logged tangential acceleration a,
lateral acceleration is v²·κ, and each jerk is the central finite difference
(``numpy.gradient``) of its acceleration over time. No smoothing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["OPM_CLASSES", "OPM_THRESHOLDS", "ComfortMaxima", "comfort_maxima", "opm_class"]

OPM_CLASSES = ("public_transport", "normal", "aggressive", "extremely_aggressive", "abnormal")
#: class -> (acc, dec, lat acc, long jerk, lat jerk), m/s² and m/s³
OPM_THRESHOLDS = {
    "public_transport": (0.93, 0.93, 0.93, 0.6, 0.6),
    "normal": (1.47, 2.0, 4.0, 0.9, 0.9),
    "aggressive": (3.07, 5.08, 5.6, 2.0, 2.0),
    "extremely_aggressive": (7.6, 7.6, 7.6, 2.0, 2.0),
}


@dataclass(frozen=True)
class ComfortMaxima:
    """The five OPM inputs of one trajectory (all ≥ 0)."""

    acc: float
    dec: float
    lat_acc: float
    lon_jerk: float
    lat_jerk: float

    def as_tuple(self) -> tuple[float, ...]:
        return (self.acc, self.dec, self.lat_acc, self.lon_jerk, self.lat_jerk)


def comfort_maxima(t, v, a, kappa) -> ComfortMaxima:
    """OPM inputs from driven states ``t, v, a, kappa`` (``[T]``, s, m/s, m/s², 1/m); see module doc."""
    t, v, a, kappa = (np.asarray(x, dtype=np.float64) for x in (t, v, a, kappa))
    if not (t.shape == v.shape == a.shape == kappa.shape) or t.ndim != 1:
        raise ValueError(f"comfort_maxima: t, v, a, kappa must be equal-length 1-D arrays, got "
                         f"{t.shape}, {v.shape}, {a.shape}, {kappa.shape}")
    if len(t) < 2:
        return ComfortMaxima(0.0, 0.0, 0.0, 0.0, 0.0)
    lat = v ** 2 * kappa
    lon_jerk, lat_jerk = np.gradient(a, t), np.gradient(lat, t)
    return ComfortMaxima(acc=float(max(a.max(), 0.0)), dec=float(max(-a.min(), 0.0)),
                         lat_acc=float(np.abs(lat).max()), lon_jerk=float(np.abs(lon_jerk).max()),
                         lat_jerk=float(np.abs(lat_jerk).max()))


def opm_class(maxima: ComfortMaxima) -> str:
    """The worst class over the five values (strict < against each class's thresholds)."""
    worst = 0
    for value, column in zip(maxima.as_tuple(), range(5)):
        rank = next((i for i, name in enumerate(OPM_CLASSES[:-1]) if value < OPM_THRESHOLDS[name][column]),
                    len(OPM_CLASSES) - 1)
        worst = max(worst, rank)
    return OPM_CLASSES[worst]
