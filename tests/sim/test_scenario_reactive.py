"""The reactive-planner peer (``ffjax.baselines.ReactivePeer``) through the scenario runner: it plans one real
shared scenario closed loop to an outcome, its benchmark row is judged by the runner's own judge (goal by
``GoalRegion.is_reached``, the solution checker), its trajectories are the footprint centre's and clear what
it was told is there, and without the ``peers`` extra it fails with a message naming it."""
from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from ffjax.baselines import REACTIVE_TIMING, ReactiveConfig, ReactivePeer
from ffjax.collision import boxes_collide_dc
from ffjax.interface import Decision
from ffjax.predict import ConstantVelocityPredictor, Prediction
from ffjax.sim import SCENARIO_OUTCOMES, run_scenario
from ffjax.vehicle import EGO_VEHICLE
from ffjax.world import load_scenario

FILE = "USA_US101-9_3_T-1.xml"          # 0.1 s, goal at step 80, free lane ahead (the ffjax goal test's file)


def _needs_rp():
    try:
        import commonroad_rp.reactive_planner  # noqa: F401
    except ImportError:
        pytest.skip("commonroad_rp (the peers extra: commonroad-reactive-planner==2025.1) is not installed")


class _FirstView:
    """A Planner that records the runner's first view and prediction, then stops the run."""

    timing = REACTIVE_TIMING

    def __init__(self):
        self.seen = None

    def warmup(self, view, prediction, **kwargs):
        pass

    def reset(self):
        pass

    def plan(self, view, prediction):
        self.seen = (view, prediction)
        raise RuntimeError("recorded")


def _first_view(path):
    recorder = _FirstView()
    run_scenario(path, recorder, ConstantVelocityPredictor(), check=False)
    assert recorder.seen is not None
    return recorder.seen


def test_without_the_peers_extra_the_peer_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "commonroad_rp.reactive_planner", None)
    with pytest.raises(ImportError, match="peers"):
        ReactivePeer()


def test_the_peer_runs_a_real_scenario_closed_loop_and_is_judged_like_ffjax(shared_scenario, tmp_path):
    from commonroad.common.solution import CommonRoadSolutionReader
    from commonroad.scenario.state import KSState

    from ffjax.experiment import benchmark_row
    from ffjax.sim._solution import check_solution

    _needs_rp()
    path = shared_scenario(FILE)
    episode = run_scenario(path, ReactivePeer(), ConstantVelocityPredictor(), solution_dir=tmp_path)
    assert episode.outcome in SCENARIO_OUTCOMES and episode.outcome not in ("error", "skipped"), episode.reason
    assert episode.replan_steps == 2 and episode.cycles > 1       # every 0.2 s on the file's 0.1 s steps
    loaded = load_scenario(path)
    problem = loaded.planning_problem()
    assert episode.states[0]["x"] == pytest.approx(float(problem.initial_state.position[0]))
    # The runner's goal test on the driven states: reached exactly at the last one when the outcome is goal.
    step0 = int(problem.initial_state.time_step)
    reached = [problem.goal.is_reached(KSState(time_step=step0 + k, position=np.array([st["x"], st["y"]]),
                                               velocity=st["v"], orientation=st["yaw"], steering_angle=0.0))
               for k, st in enumerate(episode.states)]
    assert reached[-1] == (episode.outcome == "goal")
    assert not any(reached[:-1])
    # The solution checker's verdict on the written file is the episode's.
    solution = CommonRoadSolutionReader.open(episode.solution_path)
    assert check_solution(loaded.scenario, problem, solution, dropped=episode.dropped_obstacles).valid \
        == episode.solution_valid
    row = benchmark_row(episode, planner="reactive", predictor="cv", config_hash="h", code_version="v", wall_s=1.0)
    assert row["success"] == int(episode.outcome == "goal" and bool(episode.solution_valid))


def test_benchmark_takes_the_reactive_planner(shared_scenario, tmp_path):
    from ffjax.experiment import BenchmarkStore, run_benchmark

    _needs_rp()
    folder = tmp_path / "scenarios"
    folder.mkdir()
    (folder / "T_intersection.xml").symlink_to(shared_scenario("T_intersection.xml"))   # no planning problem
    out = tmp_path / "out"
    assert run_benchmark(["--scenarios", str(folder), "--planner", "reactive", "--out", str(out)]) == 0
    store = BenchmarkStore(out / "scenario_runs.sqlite")
    rows = store.rows()
    store.close()
    assert [(r["planner"], r["outcome"], r["reason"]) for r in rows] == [("reactive", "skipped", "no planning problem")]


def test_a_plan_starts_at_the_ego_centre_and_clears_a_car_stopped_ahead(shared_scenario):
    _needs_rp()
    view, _ = _first_view(shared_scenario(FILE))
    peer = ReactivePeer(ReactiveConfig())
    peer.warmup(view, None)
    free = peer.plan(view, None)
    traj = free.trajectory
    assert traj.t[1] - traj.t[0] == pytest.approx(REACTIVE_TIMING.prediction_dt)
    assert (traj.x[0], traj.y[0], traj.v[0]) == pytest.approx((view.ego.x, view.ego.y, view.ego.v))
    # Centre positions (not the rear axle's): the heading between samples is the trajectory's yaw.
    moving = np.hypot(np.diff(traj.x), np.diff(traj.y)) > 0.5
    assert moving.sum() > 10
    heading = np.arctan2(np.diff(traj.y), np.diff(traj.x))[moving]
    mid_yaw = 0.5 * (traj.yaw[:-1] + traj.yaw[1:])[moving]
    assert np.max(np.abs((heading - mid_yaw + math.pi) % (2 * math.pi) - math.pi)) < 0.05
    assert free.decision is not Decision.FALLBACK
    # A car standing in the ego's path 25 m ahead: the plan keeps clear of it over the whole horizon.
    ego = view.ego
    ahead = 25.0 + 0.5 * EGO_VEHICLE.length
    t = REACTIVE_TIMING.prediction_dt * np.arange(REACTIVE_TIMING.prediction_steps)
    xy = np.broadcast_to(np.array([ego.x + ahead * math.cos(ego.yaw), ego.y + ahead * math.sin(ego.yaw)]),
                         (1, 1, len(t), 2)).astype(np.float32)
    blocked = Prediction(t=t, xy=xy, yaw=np.full((1, 1, len(t)), ego.yaw, np.float32), prob=np.ones((1, 1), np.float32),
                         length=np.array([4.5], np.float32), width=np.array([1.8], np.float32), ids=np.array([7]))
    plan = peer.plan(view, blocked)
    traj = plan.trajectory
    pose = np.stack([traj.x, traj.y, traj.yaw], -1)
    true = np.stack([np.interp(traj.t, t, xy[0, 0, :, 0]), np.interp(traj.t, t, xy[0, 0, :, 1]),
                     np.full(len(traj.t), ego.yaw)], -1)[None]
    hit = boxes_collide_dc(pose, true, np.array([4.5]), np.array([1.8]), ego_length=EGO_VEHICLE.length,
                           ego_width=EGO_VEHICLE.width)
    assert hit is None, (plan.decision, plan.diagnostics)
    # ... whereas the free plan drives through where that car stands.
    free_pose = np.stack([free.trajectory.x, free.trajectory.y, free.trajectory.yaw], -1)
    assert boxes_collide_dc(free_pose, true[:, :len(free_pose)], np.array([4.5]), np.array([1.8]),
                            ego_length=EGO_VEHICLE.length, ego_width=EGO_VEHICLE.width) is not None
