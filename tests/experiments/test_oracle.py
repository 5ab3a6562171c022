"""The comfort oracle: its profiles pass the episode's own judges, a blocked route is unsolvable, the blocked
mask agrees with the drivability checker, a finer grid changes no answer, a time gap holds against the
drivability checker with the obstacles shifted in time."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ffjax.collision import boxes_collide_dc
from ffjax.experiment import COMFORT_BOUNDS, OracleGrid, blocked_mask, box_gap, dilate_in_time, solve_oracle
from ffjax.sim import comfort_maxima, make_episode, opm_class
from ffjax.sim._episode import _in_goal, _obstacle_poses
from ffjax.vehicle import EGO_VEHICLE
from ffjax.world import ObstacleTrack, paper_setup, project

SCENARIOS = Path(__file__).resolve().parents[2].parent / "shared" / "scenarios"
needs_real = pytest.mark.skipif(not (SCENARIOS / "DEU_Nuremberg-39_5_T-1.xml").is_file(),
                                reason="real maps not available")


@pytest.fixture(scope="module")
def straight():
    return paper_setup("straight", map_kind="real", scenarios_dir=SCENARIOS)


def _judge(episode, profile):
    """The episode's OPM class of the logged samples (all but the goal state) and its collision check."""
    n = len(profile.t) - 1
    maxima = comfort_maxima(profile.t[:n], profile.v[:n], profile.a[:n], profile.kappa[:n])
    lengths = np.array([tr.length for tr in episode.tracks])
    widths = np.array([tr.width for tr in episode.tracks])
    hit = boxes_collide_dc(profile.judge_pose, _obstacle_poses(episode, profile.judge_t), lengths, widths,
                           ego_length=EGO_VEHICLE.length, ego_width=EGO_VEHICLE.width)
    return opm_class(maxima), hit


@needs_real
@pytest.mark.parametrize("seed", [0, 2])
def test_profile_passes_the_episode_judges(straight, seed):
    episode = make_episode(straight, seed)
    result = solve_oracle(episode)
    assert result.solvable and result.profile is not None
    cls, hit = _judge(episode, result.profile)
    assert cls in ("public_transport", "normal")
    assert hit is None
    end = result.profile.judge_pose[-1]
    assert _in_goal(episode, end[0], end[1])
    assert np.isclose(result.profile.t[-1], result.goal_time)


@needs_real
def test_obstacle_parked_on_the_route_makes_it_unsolvable(straight):
    episode = make_episode(straight, 0)
    path = episode.lanes.path
    s_goal = float(path.s[np.argmax([_in_goal(episode, x, y) for x, y in zip(path.x, path.y)])])
    x, y, yaw, _, _ = path.interpolate(np.array([s_goal - 10.0]))
    t = np.arange(-2.0, 40.0, 0.1)
    ones = np.ones_like(t)
    parked = ObstacleTrack(99, t, x[0] * ones, y[0] * ones, yaw[0] * ones, 0 * ones, 0 * ones, 4.5, 2.0)
    blocked = dataclasses.replace(episode, tracks=[parked], names=["parked"])
    assert not solve_oracle(blocked).solvable
    assert solve_oracle(dataclasses.replace(episode, tracks=[], names=[])).solvable   # the block is the reason


@needs_real
def test_blocked_mask_agrees_with_the_drivability_checker(straight):
    episode = make_episode(straight, 1)
    rng = np.random.default_rng(0)
    path = episode.lanes.path
    times = np.round(np.arange(0, 80) * 0.1, 6)
    s_grid = np.arange(20.0, 90.0, 0.05)
    exact = blocked_mask(episode, s_grid, times, inflate=0.0)
    inflated = blocked_mask(episode, s_grid, times)
    assert exact.any() and (~exact).any()          # the sample sees both answers
    assert not (exact & ~inflated).any()           # inflating only adds blocked cells
    # sample around the blocked cells (where the answer changes) and elsewhere
    hits = np.argwhere(exact)
    near = hits[rng.integers(0, len(hits), 150)] + rng.integers(-40, 41, (150, 2)) * [0, 1]
    far = np.stack([rng.integers(0, len(times), 150), rng.integers(0, len(s_grid), 150)], 1)
    samples = np.clip(np.concatenate([near, far]), 0, [len(times) - 1, len(s_grid) - 1])
    lengths = np.array([tr.length for tr in episode.tracks])
    widths = np.array([tr.width for tr in episode.tracks])
    agree = 0
    for ti, si in samples:
        x, y, yaw, _, _ = path.interpolate(np.array([s_grid[si]]))
        pose = np.stack([x, y, yaw], 1)
        dc = boxes_collide_dc(pose, _obstacle_poses(episode, [times[ti]]), lengths, widths,
                              ego_length=EGO_VEHICLE.length, ego_width=EGO_VEHICLE.width) is not None
        obs = _obstacle_poses(episode, [times[ti]])[0, 0]
        gap = box_gap(x[0], y[0], yaw[0], EGO_VEHICLE.length / 2, EGO_VEHICLE.width / 2, obs[0], obs[1], obs[2],
                      lengths[0] / 2, widths[0] / 2)
        if abs(gap) > 1e-3:                         # away from touching, the answers must be equal
            assert dc == bool(exact[ti, si]), (times[ti], s_grid[si], gap)
            agree += 1
        if dc:
            assert inflated[ti, si]
    assert agree > 250


@needs_real
@pytest.mark.slow
def test_finer_grid_same_answer():
    """Halving the s and speed bins changes no answer (left-turn seed 2 is the case 5 jerk choices missed)."""
    for name, seed in (("left_turn", 2), ("left_turn", 1)):
        episode = make_episode(paper_setup(name, map_kind="real", scenarios_dir=SCENARIOS), seed)
        coarse = solve_oracle(episode, COMFORT_BOUNDS)
        fine = solve_oracle(episode, COMFORT_BOUNDS, OracleGrid(s_bin=0.125, v_bin=0.05))
        assert coarse.solvable == fine.solvable, (name, seed)
        if coarse.solvable:
            assert fine.goal_time <= coarse.goal_time + 0.4, (name, seed)


@needs_real
@pytest.mark.slow
def test_overtake_profile_passes_the_episode_judges():
    episode = make_episode(paper_setup("overtake", map_kind="real", scenarios_dir=SCENARIOS), 0)
    result = solve_oracle(episode)
    assert result.solvable and result.profile is not None
    cls, hit = _judge(episode, result.profile)
    assert cls in ("public_transport", "normal")
    assert hit is None
    width = episode.lanes.width
    assert result.profile.l.max() > 0.8 * width and abs(result.profile.l[-1]) < 1e-9   # out and back
    end = result.profile.judge_pose[-1]
    assert _in_goal(episode, end[0], end[1])
    front = episode.tracks[episode.names.index("front")]
    s_front = project(episode.lanes.path, np.interp(result.goal_time, front.t, front.x),
                      np.interp(result.goal_time, front.t, front.y))[0]
    assert result.profile.s[-1] - EGO_VEHICLE.length / 2 > s_front + front.length / 2


@pytest.mark.parametrize("steps", [0, 1, 3, 12])
def test_dilate_in_time_matches_a_loop(steps):
    blocked = np.random.default_rng(steps).random((40, 7)) < 0.08
    expected = np.array([[blocked[max(i - steps, 0): i + steps + 1, j].any() for j in range(7)] for i in range(40)])
    assert np.array_equal(dilate_in_time(blocked, steps), expected)
    with pytest.raises(ValueError, match="steps"):
        dilate_in_time(blocked, -1)


@needs_real
def test_a_time_gap_profile_stays_clear_of_the_obstacles_shifted_by_up_to_the_gap(straight):
    """The profile found with a 1 s gap is collision free (drivability checker) against every obstacle moved
    anywhere from 1 s earlier to 1 s later along its true track, where the profile without the gap is not
    (seed 8 passes the crossing car ~1 s ahead of it); the gap can only delay the goal."""
    episode = make_episode(straight, 8)
    free, gapped = solve_oracle(episode), solve_oracle(episode, time_gap=1.0)
    assert free.solvable and gapped.solvable and free.profile is not None and gapped.profile is not None
    assert gapped.goal_time > free.goal_time
    lengths = np.array([tr.length for tr in episode.tracks])
    widths = np.array([tr.width for tr in episode.tracks])

    def hit_at(profile, shift):
        poses = _obstacle_poses(episode, profile.judge_t + shift)
        return boxes_collide_dc(profile.judge_pose, poses, lengths, widths, ego_length=EGO_VEHICLE.length,
                                ego_width=EGO_VEHICLE.width) is not None
    shifts = np.arange(-1.0, 1.0001, 0.1)
    assert not any(hit_at(gapped.profile, shift) for shift in shifts)
    assert any(hit_at(free.profile, shift) for shift in shifts)
    with pytest.raises(ValueError, match="time_gap"):
        solve_oracle(episode, time_gap=-0.5)
