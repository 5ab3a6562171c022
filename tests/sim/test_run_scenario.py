"""run_scenario on real CommonRoad files: goal + checked solution, obstacle time spans, 0.2 / 0.04 s steps,
files without a planning problem or unreadable, the ego's own recorded vehicle, a resumed benchmark."""
from __future__ import annotations

import copy
import shutil

import numpy as np
import pytest

from ffjax.experiment import BenchmarkStore, run_benchmark, scenario_family
from ffjax.planner import FFStreamsPlanner
from ffjax.predict import ConstantVelocityPredictor, GroundTruthPredictor
from ffjax.sim import SCENARIO_OUTCOMES, run_scenario
from ffjax.world import load_scenario, obstacle_tracks

GOAL_FILE = "USA_US101-9_3_T-1.xml"                     # 0.1 s, goal at step 80, free lane ahead
SPANS_FILE = "DEU_LocationALower43-1_430_T-75.cr.xml"   # highD window: vehicles enter and leave within 7.5 s
FILE_02 = "DEU_LocationALower-36_263_T-15.xml"          # 0.2 s
FILE_004 = "DEU_AAH-3_33000_T-1.xml"                    # 0.04 s
NO_PROBLEM = "T_intersection.xml"


@pytest.fixture(scope="module")
def planner():
    return FFStreamsPlanner()


class RecordingPredictor(ConstantVelocityPredictor):
    """Constant velocity, remembering (time, obstacle ids, last history time) of every call."""

    def __init__(self):
        super().__init__()
        self.calls = []

    def predict(self, history, map_features=None, *, dt, num_steps):
        self.calls.append((float(history.t[-1]), set(int(i) for i in history.ids), history))
        return super().predict(history, map_features, dt=dt, num_steps=num_steps)


def test_a_real_scenario_reaches_its_goal_with_a_solution_the_checker_accepts(planner, shared_scenario, tmp_path):
    from commonroad.common.solution import CommonRoadSolutionReader

    from ffjax.sim._solution import check_solution

    path = shared_scenario(GOAL_FILE)
    episode = run_scenario(path, planner, ConstantVelocityPredictor(), solution_dir=tmp_path)
    assert episode.outcome == "goal", episode.reason
    assert episode.solution_valid, episode.solution_check
    assert episode.success
    loaded = load_scenario(path)
    problem = loaded.planning_problem()
    # The driven states start at the initial state and the last one is in the goal.
    first = episode.states[0]
    assert np.allclose([first["x"], first["y"]], problem.initial_state.position)
    assert np.allclose(np.diff([s["t"] for s in episode.states]), loaded.dt)
    assert episode.goal_time == pytest.approx(episode.states[-1]["t"] - first["t"])
    assert episode.min_distance > 0.0
    # The written solution file round-trips and passes the checker again.
    solution = CommonRoadSolutionReader.open(episode.solution_path)
    assert solution.planning_problem_solutions[0].planning_problem_id == problem.planning_problem_id
    assert check_solution(loaded.scenario, problem, solution).valid


def test_obstacles_appear_and_vanish_with_their_recorded_spans_and_predictors_see_only_the_past(planner,
                                                                                                 shared_scenario):
    path = shared_scenario(SPANS_FILE)
    loaded = load_scenario(path)
    spans = {tr.obstacle_id: (tr.t[0], tr.t[-1]) for tr in obstacle_tracks(loaded.scenario)}
    late = {i for i, (t0, t1) in spans.items() if t0 > 0.3}
    gone = {i for i, (t0, t1) in spans.items() if t1 < 6.0}
    assert late and gone, "the file should hold obstacles that enter and leave"
    predictor = RecordingPredictor()
    episode = run_scenario(loaded, planner, predictor, check=False)
    assert episode.outcome in SCENARIO_OUTCOMES and episode.outcome != "error", episode.reason
    seen_late = set()
    for now, ids, history in predictor.calls:
        assert history.t[-1] == pytest.approx(now) and (history.t <= now + 1e-9).all()   # the past only
        for i in ids:
            assert spans[i][0] <= now + 1e-9 <= spans[i][1] + 1e-6, f"obstacle {i} handed over outside its span"
        seen_late |= ids & late
    assert seen_late, "an obstacle entering after the start was never handed to the predictor"


class RecordingTruth(GroundTruthPredictor):
    """The recorded future, remembering (time, prediction) of every call (run_scenario makes the instance)."""

    calls: list = []

    def predict(self, history, map_features=None, *, dt, num_steps):
        prediction = super().predict(history, map_features, dt=dt, num_steps=num_steps)
        type(self).calls.append((float(history.t[-1]), prediction))
        return prediction


def test_a_predictor_class_is_bound_to_the_files_tracks_and_predicts_their_recorded_future(planner,
                                                                                            shared_scenario):
    path = shared_scenario(GOAL_FILE)
    loaded = load_scenario(path)
    RecordingTruth.calls = []
    episode = run_scenario(loaded, planner, RecordingTruth, check=False)
    assert episode.outcome != "error", episode.reason
    assert RecordingTruth.calls, "the bound predictor was never asked"
    compared = 0
    for now, prediction in RecordingTruth.calls:
        for i, oid in enumerate(prediction.ids):
            obstacle = loaded.scenario.obstacle_by_id(int(oid))
            for k in range(0, len(prediction.t), 5):
                step = round((now + float(prediction.t[k])) / loaded.dt)
                state = obstacle.state_at_time(step)      # CommonRoad's own record, not ours
                if state is None or abs(step * loaded.dt - now - prediction.t[k]) > 1e-6:
                    continue
                assert np.allclose(prediction.xy[i, 0, k], state.position, atol=1e-6), (oid, now, k)
                compared += 1
    assert compared > 50


@pytest.mark.parametrize("name, dt, replan", [(FILE_02, 0.2, 1), (FILE_004, 0.04, 5)])
def test_time_steps_of_02_and_004_s_run_at_the_file_step_and_replan_every_02_s(planner, shared_scenario, name, dt,
                                                                               replan):
    episode = run_scenario(shared_scenario(name), planner, ConstantVelocityPredictor())
    assert episode.outcome not in ("error", "skipped"), episode.reason
    assert episode.dt == pytest.approx(dt) and episode.replan_steps == replan
    t = np.array([s["t"] for s in episode.states])
    assert np.allclose(np.diff(t), dt)
    assert episode.cycles == int(np.ceil((len(t) - 1) / replan))
    assert episode.solution_valid is not None


def test_a_file_without_a_planning_problem_is_skipped_and_an_unreadable_one_is_an_error(planner, shared_scenario,
                                                                                      tmp_path):
    skipped = run_scenario(shared_scenario(NO_PROBLEM), planner, ConstantVelocityPredictor())
    assert skipped.outcome == "skipped" and skipped.reason == "no planning problem"
    bad = tmp_path / "broken.xml"
    bad.write_text("<commonRoad><lanelet id='1'>")
    error = run_scenario(bad, planner, ConstantVelocityPredictor())
    assert error.outcome == "error" and "broken.xml" in error.reason


def test_an_obstacle_on_the_ego_start_is_dropped_and_reported(planner, shared_scenario):
    from commonroad.geometry.shape import Rectangle
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import InitialState

    loaded = load_scenario(shared_scenario(GOAL_FILE))
    loaded = copy.deepcopy(loaded)
    init = loaded.planning_problem().initial_state
    twin = DynamicObstacle(999999, ObstacleType.CAR, Rectangle(4.5, 1.8),
                           InitialState(position=np.array(init.position), orientation=init.orientation,
                                        velocity=init.velocity, time_step=init.time_step))
    loaded.scenario.add_objects(twin)
    episode = run_scenario(loaded, planner, ConstantVelocityPredictor(), check=False)
    assert episode.dropped_obstacles == [999999]
    assert episode.outcome == "goal", episode.reason


def test_a_resumed_benchmark_adds_no_duplicate_rows(shared_scenario, tmp_path):
    folder = tmp_path / "scenarios"
    folder.mkdir()
    shutil.copy(shared_scenario(NO_PROBLEM), folder / NO_PROBLEM)
    (folder / "broken.xml").write_text("not xml")
    out = tmp_path / "out"
    args = ["--scenarios", str(folder), "--out", str(out)]
    assert run_benchmark([*args, "--limit", "1"]) == 0            # interrupted after the first file
    assert run_benchmark(args) == 0
    assert run_benchmark(args) == 0                               # nothing left: no new rows
    rows = BenchmarkStore(out / "scenario_runs.sqlite").rows()
    assert sorted(r["scenario"] for r in rows) == ["T_intersection.xml", "broken.xml"]
    assert {r["scenario"]: r["outcome"] for r in rows} == {"T_intersection.xml": "skipped", "broken.xml": "error"}


def test_families_come_from_the_file_names():
    assert scenario_family("USA_US101-22_3_T-1.xml") == "NGSIM US-101"
    assert scenario_family("USA_Lanker-2_16_T-1.xml") == "NGSIM Lankershim"
    assert scenario_family("DEU_LocationALower30-1_300_T-99.xml") == "highD"
    assert scenario_family("DEU_AachenBrand-1_431052_T-1127.cr.xml") == "exiD"
    assert scenario_family("DEU_AAH-3_33000_T-1.xml") == "inD"
    assert scenario_family("CHN_SIND-834_1052_T-1127.cr.xml") == "SinD"
    assert scenario_family("DEU_MONAEast-2_4316_T-4341.xml") == "MONA"
    assert scenario_family("ZAM_Over-1_1.xml") == "planner maps"


def test_the_ks_follower_keeps_the_steering_rate_and_speed_within_the_model_limits():
    from ffjax.interface import PlannedTrajectory
    from ffjax.sim._ks_follow import follow_plan
    from ffjax.vehicle import bmw320i

    KS_WHEELBASE, STEERING_RATE = bmw320i().wheelbase, bmw320i().steer_rate_max

    t = np.arange(0.0, 3.01, 0.1)
    kappa = np.full_like(t, 0.08)          # a curvature jump at t = 0 no KS vehicle can follow at once
    v = np.maximum(8.0 - 4.0 * t, 0.0)     # braking to a stop, which must not turn into reversing
    yaw = np.concatenate([[0.0], np.cumsum(v[:-1] * kappa[:-1] * 0.1)])
    x = np.concatenate([[0.0], np.cumsum(v[:-1] * np.cos(yaw[:-1]) * 0.1)])
    y = np.concatenate([[0.0], np.cumsum(v[:-1] * np.sin(yaw[:-1]) * 0.1)])
    nan = np.full_like(t, np.nan)
    plan = PlannedTrajectory(t, x, y, yaw, v, np.gradient(v, t), kappa, nan, nan, nan, nan, nan, nan)
    ego = dict(x=0.0, y=0.0, yaw=0.0, v=8.0, a=0.0, kappa=0.0)
    states = follow_plan(ego, plan, 0.1, 30)
    delta = np.arctan(np.array([0.0] + [s["kappa"] for s in states]) * KS_WHEELBASE)
    assert np.abs(np.diff(delta) / 0.1).max() <= STEERING_RATE + 1e-9
    assert np.abs([s["steering_rate"] for s in states]).max() <= STEERING_RATE
    assert min(s["v"] for s in states) >= 0.0 and states[-1]["v"] < 0.5
    assert delta[-1] > 0.1                  # it did steer into the curve, within the rate limit
