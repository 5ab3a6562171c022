"""Frenet projection: analytic straight and arc cases, round trips on all four maps, CLCS consistency."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.world import (
    CartesianState,
    FrenetState,
    builtin_highway,
    builtin_intersection,
    load_scenario,
    project,
    reference_path,
    reference_path_from_polyline,
    to_cartesian,
    to_frenet,
)


def test_straight_path_is_exact():
    ref = reference_path_from_polyline([[0, 0], [100, 0]], ds=0.5)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(1, 99, 200), rng.uniform(-5, 5, 200)
    s, l = project(ref, x, y)
    np.testing.assert_allclose(s, x, atol=1e-9)
    np.testing.assert_allclose(l, y, atol=1e-9)
    fr = to_frenet(ref, CartesianState(x=x, y=y, yaw=0.1, v=10.0, a=1.0, kappa=0.0))
    np.testing.assert_allclose(fr.ds, 10 * np.cos(0.1), rtol=1e-12)
    np.testing.assert_allclose(fr.dl, 10 * np.sin(0.1), rtol=1e-12)


def test_circular_arc_is_exact_to_a_centimetre():
    radius = 30.0
    ang = np.linspace(0, np.pi / 2, 400)
    ref = reference_path_from_polyline(np.stack([radius * np.cos(ang), radius * np.sin(ang)], 1), ds=0.5, smoothing=0)
    rng = np.random.default_rng(1)
    phi = rng.uniform(0.1, np.pi / 2 - 0.1, 200)
    lat = rng.uniform(-3, 3, 200)
    r = radius - lat                     # left of a counter-clockwise arc is towards the centre
    s, l = project(ref, r * np.cos(phi), r * np.sin(phi))
    np.testing.assert_allclose(s, radius * phi, atol=0.01)
    np.testing.assert_allclose(l, lat, atol=0.01)
    np.testing.assert_allclose(ref.kappa[5:-5], 1 / radius, rtol=0.01)
    # A vehicle driving a concentric circle at constant speed: ds = v*R/r, dl = 0, ddl = 0, dds = 0.
    v = 8.0
    fr = to_frenet(ref, CartesianState(x=r * np.cos(phi), y=r * np.sin(phi), yaw=phi + np.pi / 2, v=v, a=0.0,
                                       kappa=1 / r))
    np.testing.assert_allclose(fr.ds, v * radius / r, rtol=0.01)
    np.testing.assert_allclose(fr.dl, 0.0, atol=1e-3)   # chord vs arc heading: < 1e-4 rad
    np.testing.assert_allclose(fr.ddl, 0.0, atol=0.05)
    np.testing.assert_allclose(fr.dds, 0.0, atol=0.05)


def _paths(scenarios_dir):
    hw, ix = builtin_highway().scenario.lanelet_network, builtin_intersection().scenario.lanelet_network
    nb = load_scenario(scenarios_dir / "DEU_Nuremberg-39_5_T-1.xml").scenario.lanelet_network
    us = load_scenario(scenarios_dir / "USA_US101-22_3_T-1.xml").scenario.lanelet_network
    return {"builtin_highway": reference_path(hw, [200, 201, 202, 203]),
            "builtin_intersection": reference_path(ix, [475, 1802, 459]),
            "nuremberg": reference_path(nb, [475, 1802, 459]),
            "us101": reference_path(us, [20, 19])}


def test_round_trip_on_all_four_maps(scenarios_dir):
    rng = np.random.default_rng(2)
    for name, ref in _paths(scenarios_dir).items():
        n = 200
        s = rng.uniform(ref.s[0] + 2, ref.s[-1] - 2, n)
        max_l = np.minimum(1.5, 0.5 / np.maximum(np.abs(np.interp(s, ref.s, ref.kappa)), 1e-3))
        state = FrenetState(s=s, ds=rng.uniform(1, 15, n), dds=rng.uniform(-2, 2, n), l=rng.uniform(-1, 1, n) * max_l,
                            dl=rng.uniform(-1, 1, n), ddl=rng.uniform(-0.5, 0.5, n))
        cart = to_cartesian(ref, state)
        back = to_frenet(ref, cart)
        for field in ("s", "l"):
            err = np.abs(getattr(back, field) - getattr(state, field))
            assert err.max() < 0.01, f"{name}: {field} round-trip error {err.max():.4f} m"
        for field in ("ds", "dds", "dl", "ddl"):
            np.testing.assert_allclose(getattr(back, field), getattr(state, field), atol=1e-3,
                                       err_msg=f"{name} {field}")


def test_consistent_with_commonroad_clcs(scenarios_dir):
    clcs = pytest.importorskip("commonroad_clcs.pycrccosy")
    ref = _paths(scenarios_dir)["us101"]
    cs = clcs.CurvilinearCoordinateSystem(np.stack([ref.x, ref.y], 1), 25.0, 0.1)
    rng = np.random.default_rng(3)
    idx = rng.integers(40, len(ref.s) - 40, 100)
    lat = rng.uniform(-1.5, 1.5, 100)
    x = ref.x[idx] - lat * np.sin(ref.theta[idx])
    y = ref.y[idx] + lat * np.cos(ref.theta[idx])
    s, l = project(ref, x, y)
    theirs = np.array([cs.convert_to_curvilinear_coords(xi, yi) for xi, yi in zip(x, y)])
    np.testing.assert_allclose(s - s[0], theirs[:, 0] - theirs[0, 0], atol=0.02)
    np.testing.assert_allclose(l, theirs[:, 1], atol=0.02)
