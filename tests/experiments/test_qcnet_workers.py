"""Thread discipline with QCNet: two workers predicting at the same time take at most 2x as long per
prediction as one worker alone (issue 17: unpinned thread pools made that 3.2 s instead of 20 ms).

A ratio of medians measured in one run, not a clock. One pool of two workers (threads pinned to 1 each, as
every executor does) runs three tasks: "solo" times ``N_PREDICTIONS`` predictions of an 8-agent scene while
the other worker waits; then the two "pair" tasks wait at a file barrier until both are loaded and warm, and
time the same predictions at the same time. The machine is shared, so a run whose ratio exceeds the bound
is measured once more; oversubscription (tens of times slower) fails every run.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

import ffjax.experiment as experiment  # (spawned workers import this module for timed_predictions)

N_PREDICTIONS = 25
MAX_RATIO = 2.0
HASH, VERSION = "0123456789abcdef", "0123456789ab"          # fake tasks have no real config to hash


def _scene():
    """8 vehicles on two parallel lanes at 8-15 m/s, 2 s of history at 0.1 s (no map)."""
    from ffjax.world import ObstacleHistory
    t = np.round(np.arange(-2.0, 1e-9, 0.1), 6)
    m = 8
    v = 8.0 + np.arange(m)
    x0 = 12.0 * np.arange(m)
    xy = np.stack([x0[:, None] + v[:, None] * t[None], np.broadcast_to((3.5 * (np.arange(m) % 2))[:, None],
                                                                        (m, len(t)))], -1)
    return ObstacleHistory(np.arange(m), t, xy, np.zeros((m, len(t))), np.repeat(v[:, None], len(t), 1),
                           np.ones((m, len(t)), bool), np.full(m, 4.5), np.full(m, 1.8))


def _wait_for(marks: Path, pattern: str, count: int) -> None:
    deadline = time.monotonic() + 600
    while len(list(marks.glob(pattern))) < count:
        if time.monotonic() > deadline:
            raise TimeoutError(f"waited 600 s for {count} x {pattern} in {marks}")
        time.sleep(0.005)


def timed_predictions(task: experiment.Task) -> dict:
    """Worker body: load and warm up, wait for its turn (see the module doc), time, write the times."""
    from ffjax.predict import QCNetPredictor
    params = dict(task.params)
    marks, role, run = Path(params["marks"]), params["role"], params["run"]
    predictor, history = QCNetPredictor.from_checkpoint(), _scene()
    for _ in range(3):                                          # warm-up: the trace, the caches
        predictor.predict(history, None, dt=0.2, num_steps=26)
    if role == "pair":
        _wait_for(marks, f"done_solo_{run}", 1)
        (marks / f"ready_pair_{run}_{task.seed}").touch()
        _wait_for(marks, f"ready_pair_{run}_*", 2)
    times = []
    for _ in range(N_PREDICTIONS):
        t0 = time.perf_counter()
        predictor.predict(history, None, dt=0.2, num_steps=26)
        times.append(time.perf_counter() - t0)
    (marks / f"times_{role}_{run}_{task.seed}.txt").write_text(repr(times))
    if role == "solo":
        (marks / f"done_solo_{run}").touch()
    return dict(planner=task.planner, predictor=task.predictor, map=task.map, scenario=task.scenario,
                point=task.point, seed=task.seed, config_hash=task.config_hash, code_version=task.code_version,
                outcome="success", success=1, time=10.0, opm_class="normal", max_acc=1.0, max_dec=1.0,
                max_lat_acc=1.0, max_lon_jerk=1.0, max_lat_jerk=1.0, jerk_integral=1.0, cycles=50,
                latency_mean_ms=1.0, latency_p95_ms=1.0, fallback_cycles=0, max_level=1, overtook="",
                waited_for_obstacle2="", collided_with="", ego_speed=10.0)


def _ratio(tmp_path: Path, run: int) -> float:
    """Median prediction time of the two concurrent workers over that of the solo worker."""
    marks = tmp_path / "marks"
    marks.mkdir(exist_ok=True)
    table = experiment.ResultsStore(tmp_path / f"rows_{run}.sqlite")
    tasks = [experiment.Task("ffstreams", "qcnet", "builtin", "straight", "p", seed,
                             (("marks", str(marks)), ("role", role), ("run", run)),
                             config_hash=HASH, code_version=VERSION)
             for seed, role in enumerate(("solo", "pair", "pair"))]
    report = experiment.make_executor("local", 2, fn=timed_predictions, threads=1).run(tasks, table)
    assert report.written == 3 and not report.failed, report.failed
    solo = eval((marks / f"times_solo_{run}_0.txt").read_text())
    pair = [t for seed in (1, 2) for t in eval((marks / f"times_pair_{run}_{seed}.txt").read_text())]
    assert len(solo) == N_PREDICTIONS and len(pair) == 2 * N_PREDICTIONS
    return float(np.median(pair) / np.median(solo))


@pytest.mark.slow
def test_two_qcnet_workers_predict_within_twice_one_workers_time(tmp_path):
    ratios = []
    for run in range(2):
        ratios.append(_ratio(tmp_path, run))
        if ratios[-1] <= MAX_RATIO:
            break
    assert min(ratios) <= MAX_RATIO, (f"two concurrent QCNet workers: per-prediction median {ratios} x one "
                                      f"worker's (bound {MAX_RATIO}x): thread pools oversubscribe the cores")
