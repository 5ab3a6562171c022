"""Fixtures of the sampling tests: reference paths (float64 geometry, then a PathTable)."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.sampling import PathTable


def make_curved_path(*, length: float = 160.0, ds: float = 0.5) -> PathTable:
    """Straight 20 m → clothoid to κ = 1/25 → arc → clothoid back to straight → straight.

    Positions and headings are integrated from κ(s) on a fine grid, so the
    table's x, y, theta, kappa are mutually consistent.
    """
    fine = np.linspace(0.0, length, int(length / 0.01) + 1)
    kappa = np.interp(fine, [0, 20, 50, 90, 120, length], [0, 0, 1 / 25, 1 / 25, 0, 0])
    theta = 0.3 + np.concatenate([[0], np.cumsum(0.5 * (kappa[1:] + kappa[:-1]) * np.diff(fine))])
    step = np.diff(fine)
    x = np.concatenate([[0], np.cumsum(0.5 * (np.cos(theta[1:]) + np.cos(theta[:-1])) * step)])
    y = np.concatenate([[0], np.cumsum(0.5 * (np.sin(theta[1:]) + np.sin(theta[:-1])) * step)])
    s = np.arange(0.0, length + 1e-9, ds)
    return PathTable.from_arrays(s, *(np.interp(s, fine, f) for f in (x, y, theta, kappa)))


def make_straight_path(*, length: float = 400.0, ds: float = 1.0) -> PathTable:
    """Straight along +x from the origin."""
    s = np.arange(0.0, length + 1e-9, ds)
    zero = np.zeros_like(s)
    return PathTable.from_arrays(s, s, zero, zero, zero)


@pytest.fixture(scope="session")
def curved_path() -> PathTable:
    return make_curved_path()


@pytest.fixture(scope="session")
def straight_path() -> PathTable:
    return make_straight_path()
