"""OPM classes at every threshold, on hand-made profiles."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.sim import OPM_CLASSES, OPM_THRESHOLDS, ComfortMaxima, comfort_maxima, opm_class


def _expected(value: float, column: int) -> str:
    """Independent reading of the table: the first class whose threshold is strictly above the value."""
    for name in OPM_CLASSES[:-1]:
        if value < OPM_THRESHOLDS[name][column]:
            return name
    return "abnormal"


@pytest.mark.parametrize("column", range(5))
def test_each_class_boundary_on_each_value(column):
    for name in OPM_CLASSES[:-1]:
        limit = OPM_THRESHOLDS[name][column]
        for value in (limit - 1e-6, limit, limit + 1e-6):   # just below, at (strict <: next class), above
            maxima = [0.0] * 5
            maxima[column] = value
            assert opm_class(ComfortMaxima(*maxima)) == _expected(value, column)
        below = [0.0] * 5
        below[column] = limit - 1e-6
        assert OPM_CLASSES.index(opm_class(ComfortMaxima(*below))) <= OPM_CLASSES.index(name)
    beyond = [0.0] * 5
    beyond[column] = 100.0
    assert opm_class(ComfortMaxima(*beyond)) == "abnormal"


def test_worst_value_wins():
    assert opm_class(ComfortMaxima(0.5, 0.5, 0.5, 0.5, 0.5)) == "public_transport"
    assert opm_class(ComfortMaxima(0.5, 0.5, 0.5, 0.5, 0.95)) == "aggressive"    # lat jerk 0.95 >= 0.9
    assert opm_class(ComfortMaxima(1.0, 0.5, 0.5, 0.5, 0.5)) == "normal"
    assert opm_class(ComfortMaxima(0.5, 6.0, 0.5, 0.5, 0.5)) == "extremely_aggressive"
    assert opm_class(ComfortMaxima(0.5, 0.5, 0.5, 2.0, 0.5)) == "abnormal"      # jerk 2.0 is not < 2.0


def test_maxima_from_profiles():
    t = np.arange(0, 10.01, 0.2)
    a = np.where(t < 5, 1.0, -1.5)                # a step: jerk 2.5/0.4 = 6.25 by central differences
    v = 10 + np.cumsum(a) * 0.2
    kappa = np.full_like(t, 0.01)
    m = comfort_maxima(t, v, a, kappa)
    assert m.acc == pytest.approx(1.0) and m.dec == pytest.approx(1.5)
    assert m.lon_jerk == pytest.approx(2.5 / 0.4)
    assert m.lat_acc == pytest.approx((v ** 2 * 0.01).max())
    smooth = comfort_maxima(t, np.full_like(t, 10.0), np.zeros_like(t), np.zeros_like(t))
    assert opm_class(smooth) == "public_transport"
    with pytest.raises(ValueError, match="equal-length"):
        comfort_maxima(t, v[:-1], a, kappa)
