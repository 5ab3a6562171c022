"""Obstacle tracks, histories and resampling; the paper's set-ups."""
from __future__ import annotations

import numpy as np
import pytest

from ffjax.world import (
    SETUP_NAMES,
    ScenarioError,
    histories,
    load_profile_csv,
    load_scenario,
    obstacle_tracks,
    paper_setup,
)


def test_tracks_match_the_scenario(scenarios_dir):
    loaded = load_scenario(scenarios_dir / "DEU_Nuremberg-39_5_T-1.xml")
    tracks = {tr.obstacle_id: tr for tr in obstacle_tracks(loaded.scenario)}
    tr = tracks[30605]
    obstacle = loaded.scenario.obstacle_by_id(30605)
    assert len(tr.t) == 1 + len(obstacle.prediction.trajectory.state_list)
    assert tr.dt == pytest.approx(0.1)
    np.testing.assert_allclose([tr.x[0], tr.y[0]], obstacle.initial_state.position)
    assert (tr.length, tr.width) == (5.0, 2.0)


def test_resampling_keeps_positions(scenarios_dir):
    loaded = load_scenario(scenarios_dir / "DEU_LocationALower-11_2_T-1.xml")   # dt 0.04
    tr = obstacle_tracks(loaded.scenario)[0]
    res = tr.resample(0.1)
    assert res.dt == pytest.approx(0.1)
    np.testing.assert_allclose(res.x, np.interp(res.t, tr.t, tr.x))
    assert res.t[-1] <= tr.t[-1] + 1e-9


def test_histories_only_use_the_past(scenarios_dir):
    loaded = load_scenario(scenarios_dir / "USA_US101-22_3_T-1.xml")
    tracks = obstacle_tracks(loaded.scenario)
    hist = histories(tracks, now=1.0, duration=2.0, dt=0.1)
    assert hist.xy.shape == (len(tracks), 21, 2) and hist.t[-1] == pytest.approx(1.0)
    assert not hist.valid[:, hist.t < -1e-9].any()     # nothing before the recording starts
    first = tracks[0]
    k = np.flatnonzero(hist.valid[0])[-1]
    np.testing.assert_allclose(hist.xy[0, k], [np.interp(hist.t[k], first.t, first.x),
                                               np.interp(hist.t[k], first.t, first.y)])


def test_profile_csvs_cross_check_recordings(scenarios_dir):
    """data_obstacle_1 follows recorded 30605 for its first 131 rows (README); 3_highway is recorded 689."""
    profiles = scenarios_dir / "obstacle_profiles"
    loaded = load_scenario(scenarios_dir / "DEU_Nuremberg-39_5_T-1.xml")
    rec = {tr.obstacle_id: tr for tr in obstacle_tracks(loaded.scenario)}[30605]
    csv = load_profile_csv(profiles / "data_obstacle_1.csv")
    np.testing.assert_allclose(csv.v[:120], rec.v[:120], atol=0.5)
    hw = load_scenario(scenarios_dir / "USA_US101-22_3_T-1.xml")
    rec689 = {tr.obstacle_id: tr for tr in obstacle_tracks(hw.scenario)}[689]
    v689 = load_profile_csv(profiles / "data_obstacle_3_highway.csv").v
    np.testing.assert_allclose(v689, rec689.v[: len(v689)], atol=1e-3)
    front = load_profile_csv(profiles / "data_obstacle_2_highway.csv")
    assert front.v[0] == pytest.approx(3.96, abs=0.01)


@pytest.mark.parametrize("name", SETUP_NAMES)
def test_paper_setups_on_both_maps(scenarios_dir, name):
    for map_kind in ("builtin", "real"):
        setup = paper_setup(name, map_kind=map_kind, scenarios_dir=scenarios_dir)
        rng = np.random.default_rng(0)
        speeds = [setup.draw_ego_speed(rng) for _ in range(200)]
        lo, hi = (12.0, 14.0) if name == "overtake" else (3.5, 11.5)
        assert lo <= min(speeds) and max(speeds) <= hi
        net = setup.loaded.scenario.lanelet_network
        start_lanelets = net.find_lanelet_by_position([np.array(setup.ego_start[:2])])[0]
        assert setup.route[0] in start_lanelets
        assert setup.goal.state_list[0].position is not None


def test_real_setup_needs_the_folder():
    with pytest.raises(ScenarioError, match="scenarios_dir"):
        paper_setup("overtake", map_kind="real")


def test_a_trajectory_that_repeats_the_initial_step_loads(scenarios_dir):
    """OSC_CutIn-1_2 starts each trajectory at the initial state's own time step (the same pose): the repeat is
    dropped, so the track has one state per step."""
    loaded = load_scenario(scenarios_dir / "OSC_CutIn-1_2_T-1.xml")
    for tr in obstacle_tracks(loaded.scenario):
        obstacle = loaded.scenario.obstacle_by_id(tr.obstacle_id)
        assert len(tr.t) == len(obstacle.prediction.trajectory.state_list)      # 1 + states - the repeat
        np.testing.assert_allclose(np.diff(tr.t), loaded.dt)
        np.testing.assert_allclose([tr.x[1], tr.y[1]], obstacle.prediction.trajectory.state_list[1].position)


def _obstacle_with_steps(steps, xs):
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import InitialState, KSState
    from commonroad.scenario.trajectory import Trajectory

    def state(cls, step, x):
        return cls(time_step=step, position=np.array([x, 0.0]), orientation=0.0, velocity=10.0)
    shape = Rectangle(4.5, 1.8)
    trajectory = Trajectory(steps[1], [state(KSState, k, x) for k, x in zip(steps[1:], xs[1:])])
    return DynamicObstacle(7, ObstacleType.CAR, shape, InitialState(time_step=steps[0], position=np.array([xs[0], 0.0]),
                           orientation=0.0, velocity=10.0, yaw_rate=0.0, slip_angle=0.0, acceleration=0.0),
                           TrajectoryPrediction(trajectory, shape))


def test_a_repeated_step_at_another_pose_names_the_obstacle():
    from ffjax.world._obstacles import _track
    ok = _track(_obstacle_with_steps([0, 0, 1, 2], [0.0, 0.0, 1.0, 2.0]), 0.1)
    np.testing.assert_allclose(ok.t, [0.0, 0.1, 0.2])
    with pytest.raises(ScenarioError, match="obstacle 7.*time step 0 is given twice"):
        _track(_obstacle_with_steps([0, 0, 1, 2], [0.0, 0.5, 1.0, 2.0]), 0.1)
    with pytest.raises(ScenarioError, match="obstacle 7.*not consecutive"):
        _track(_obstacle_with_steps([0, 1, 3, 4], [0.0, 1.0, 3.0, 4.0]), 0.1)
