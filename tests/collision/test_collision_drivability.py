"""Drivability-checker adapter: single-trajectory checks, road boundary, quiet exit."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ffjax.collision import DCHit, RoadBoundaryChecker, boxes_collide_dc

SCENARIO = "DEU_A9-1_2_T-1.xml"


def _straight(num_steps: int, x0: float, speed: float, y: float = 0.0) -> np.ndarray:
    x = x0 + speed * np.arange(num_steps)
    return np.stack([x, np.full(num_steps, y), np.zeros(num_steps)], -1)


def test_boxes_collide_dc_first_step_and_obstacle():
    ego = _straight(20, 0.0, 1.0)
    obstacles = np.stack([_straight(20, 30.0, 0.0, y=5.0),  # beside the path: never
                          _straight(20, 14.0, 0.0),  # parked ahead: fronts meet at step 10
                          _straight(20, 12.0, 0.0)])  # parked closer: step 8
    hit = boxes_collide_dc(ego, obstacles, np.full(3, 4.0), np.full(3, 2.0), ego_length=4.0, ego_width=2.0)
    assert hit == DCHit(step=8, obstacle=2)
    assert boxes_collide_dc(ego, obstacles[:1], np.full(1, 4.0), np.full(1, 2.0)) is None


def test_boxes_collide_dc_absent_steps():
    """NaN rows: the obstacle only appears from step 12 on, when the ego has passed."""
    ego = _straight(20, 0.0, 1.0)
    obstacle = _straight(20, 5.0, 0.0)[None].copy()
    obstacle[0, :12] = np.nan
    assert boxes_collide_dc(ego, obstacle, np.array([4.0]), np.array([2.0])) is None
    obstacle[0, 12:] = _straight(8, 16.0, 0.0)
    assert boxes_collide_dc(ego, obstacle, np.array([4.0]), np.array([2.0])) == DCHit(12, 0)


def test_boxes_collide_dc_errors():
    with pytest.raises(ValueError, match="ego_pose"):
        boxes_collide_dc(np.zeros((5, 2)), np.zeros((1, 5, 3)), np.ones(1), np.ones(1))
    with pytest.raises(ValueError, match="obstacle_pose"):
        boxes_collide_dc(np.zeros((5, 3)), np.zeros((1, 4, 3)), np.ones(1), np.ones(1))


@pytest.fixture(scope="module")
def lanelet_network(scenarios_dir):
    from commonroad.common.file_reader import CommonRoadFileReader

    path = scenarios_dir / SCENARIO
    if not path.exists():
        pytest.skip(f"{SCENARIO} not in {scenarios_dir}")
    scenario, _ = CommonRoadFileReader(str(path)).open()
    return scenario.lanelet_network


def _on_road_pose(network) -> tuple[float, float, float]:
    centre = network.lanelets[0].center_vertices
    mid = len(centre) // 2
    direction = centre[mid + 1] - centre[mid]
    return float(centre[mid, 0]), float(centre[mid, 1]), float(np.arctan2(direction[1], direction[0]))


def test_road_boundary_obb_rectangles(lanelet_network):
    checker = RoadBoundaryChecker(lanelet_network)
    x, y, yaw = _on_road_pose(lanelet_network)
    assert checker.collides(x, y, yaw, 4.5, 1.8) is False
    assert checker.collides(x, y, yaw, 4.5, 200.0) is True  # sticks out across the road border
    out = checker.collides(np.array([x, x]), np.array([y, y]), yaw, 4.5, np.array([1.8, 200.0]))
    np.testing.assert_array_equal(out, [False, True])


def test_road_boundary_aligned_triangulation(lanelet_network):
    checker = RoadBoundaryChecker(lanelet_network, method="aligned_triangulation", axis="auto")
    x, y, yaw = _on_road_pose(lanelet_network)
    corners = np.concatenate([lanelet.polygon.vertices for lanelet in lanelet_network.lanelets])
    off_x, off_y = corners.min(0) - 10.0  # outside every lanelet, inside the 20 m margin
    assert not checker.collides(x, y, yaw, 4.5, 1.8)
    assert checker.collides(off_x, off_y, 0.0, 4.5, 1.8)
    checker.close()
    with pytest.raises(RuntimeError, match="closed"):
        checker.collides(x, y, yaw, 4.5, 1.8)


def test_road_boundary_bad_method(lanelet_network):
    with pytest.raises(ValueError, match="method"):
        RoadBoundaryChecker(lanelet_network, method="voxels")


def test_no_nanobind_leak_noise_at_exit(scenarios_dir):
    """Objects kept in globals until exit must not make nanobind print leak reports."""
    script = textwrap.dedent(f"""
        import numpy as np
        from commonroad.common.file_reader import CommonRoadFileReader
        from ffjax.collision import CollisionConfig, RoadBoundaryChecker, boxes_collide_dc, dc_collision_free
        rng = np.random.default_rng(0)
        free = dc_collision_free(CollisionConfig(), rng.normal(size=(4, 6)), rng.normal(size=(4, 6)),
                                 np.zeros((4, 6)), rng.normal(size=(2, 2, 6, 2)), np.zeros((2, 2, 6)),
                                 np.full((2, 2), 0.5), np.ones(2), np.ones(2))
        hit = boxes_collide_dc(np.zeros((6, 3)), np.zeros((1, 6, 3)), np.ones(1), np.ones(1))
        path = {str(scenarios_dir / SCENARIO)!r}
        import os
        if os.path.exists(path):
            checker = RoadBoundaryChecker(CommonRoadFileReader(path).open()[0].lanelet_network)
        print("ok", free.shape, hit)
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                          env={"JAX_PLATFORMS": "cpu", "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr
    assert "ok (4, 2)" in done.stdout
    assert "nanobind" not in done.stderr, done.stderr
