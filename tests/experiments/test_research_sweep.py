"""Sweeps end to end: a 2x2 grid on 2 episodes writes the expected rows, resumes after an interruption,
and gives the same rows on a local Ray instance as on the local process pool; plus the pure helpers."""
from __future__ import annotations

import csv
import json

import pytest

import ffjax.experiment as experiment
from ffjax.experiment import parse_grid, run_sweep, wilson
from ffjax.planner import DEFAULT_LEVELS

GRID = ["--param", "sampling.w_jerk=0.1,0.5", "--param", "sampling.w_time=0.1,0.3"]
POINTS = {f"sampling.w_jerk={j};sampling.w_time={t}" for j in ("0.1", "0.5") for t in ("0.1", "0.3")}
VOLATILE = ("latency_mean_ms", "latency_p95_ms", "latency_max_ms")      # wall-clock: differs between runs


def _args(out, cache, *extra):
    return GRID + ["--n", "2", "--scenario", "straight", "--map", "builtin", "--out", str(out),
                   "--jax-cache", str(cache), "--json", str(out / "summary.json"), *extra]


def _stable(rows):
    return sorted((tuple((k, str(r[k] if r[k] is not None else "")) for k in experiment.RESULT_FIELDS
                         if k not in VOLATILE) for r in rows))


def _rows(out):
    return experiment.ResultsStore(out / "results.sqlite").rows


@pytest.fixture(scope="module")
def local_sweep(tmp_path_factory, jax_cache_dir):
    out = tmp_path_factory.mktemp("sweep_local")
    run_sweep(_args(out, jax_cache_dir, "--executor", "local", "--workers", "1"))
    return out


def test_2x2_sweep_writes_one_row_per_point_and_episode(local_sweep):
    rows = _rows(local_sweep)
    assert len(rows) == 8
    assert {r["point"] for r in rows} == POINTS
    assert sorted((r["point"], r["seed"]) for r in rows) == sorted((p, s) for p in POINTS for s in (0, 1))
    assert len({r["config_hash"] for r in rows}) == 4 and {r["code_version"] for r in rows} == {
        experiment.code_version()}
    assert all(r["planner"] == "ffstreams" and r["map"] == "builtin" and r["scenario"] == "straight" for r in rows)
    assert all(r["outcome"] in ("success", "collision", "offroad", "timeout") and r["opm_class"] for r in rows)
    summary = json.loads((local_sweep / "summary.json").read_text())
    assert summary["rows_written"] == 8 and summary["failed_tasks"] == 0
    assert {summary[f"point_{i}"] for i in range(4)} == POINTS
    assert all(0 <= summary[f"success_ci_lo_{i}"] <= summary[f"success_rate_{i}"] <= summary[f"success_ci_hi_{i}"]
               for i in range(4))
    assert (local_sweep / "sweep_sampling_w_jerk.png").stat().st_size > 0
    assert (local_sweep / "sweep_sampling_w_time.png").stat().st_size > 0


def test_interrupted_sweep_resumes(local_sweep, tmp_path, jax_cache_dir):
    out = tmp_path / "resumed"
    out.mkdir()
    lines = (local_sweep / "episodes.csv").read_text().splitlines(keepends=True)
    # killed after 5 of 8 rows, in the middle of writing the 6th: an exported CSV brought into a fresh folder
    # is imported once (the cut line reported and skipped), its 5 whole rows count as done
    (out / "episodes.csv").write_text("".join(lines[:6]) + lines[6][: len(lines[6]) // 2])
    # run in a worker like the first run's (threads pinned the same way), not in this unpinned test process
    run_sweep(_args(out, jax_cache_dir, "--executor", "local", "--workers", "1", "--no-plots"))
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rows_written"] == 3
    with open(out / "episodes.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8
    assert _stable(rows) == _stable(_rows(local_sweep))
    assert (out / "episodes.csv.imported").exists()


def test_ray_executor_gives_the_local_rows(local_sweep, tmp_path, jax_cache_dir):
    ray = pytest.importorskip("ray", reason="ray is not installed (pip install 'ray>=2.9', the [ray] extra)")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        args = _args(tmp_path, jax_cache_dir, "--executor", "ray", "--workers", "2", "--no-plots")
        args[args.index("--n") + 1] = "1"                                  # seed 0 of each point
        run_sweep(args)
    finally:
        ray.shutdown()
    rows = _rows(tmp_path)
    assert len(rows) == 4
    local = [r for r in _rows(local_sweep) if r["seed"] == 0]
    assert _stable(rows) == _stable(local)


def test_parse_grid_is_the_ordered_product():
    points = parse_grid(["horizon=3,5", "sampling.w_jerk=0.1,x", "flag=true"])
    assert [p for p, _ in points] == [f"horizon={h};sampling.w_jerk={j};flag=true"
                                      for h in (3, 5) for j in ("0.1", "x")]
    assert points[0][1] == {"horizon": 3, "sampling.w_jerk": 0.1, "flag": True}
    assert parse_grid([]) == [("default", {})]
    for bad in (["horizon"], ["=1"], ["a=1", "a=2"]):
        with pytest.raises(ValueError, match="--param"):
            parse_grid(bad)


def test_wilson_interval():
    lo, hi = wilson(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    assert wilson(0, 0) == (0.0, 1.0)
    assert wilson(10, 10)[1] == 1.0 and wilson(0, 10)[0] == 0.0


@pytest.mark.parametrize("horizon", [3, 4, 5, 6, 7])
def test_horizon_sets_steps_and_level_horizons(horizon):
    config = experiment.planner_config({"horizon": horizon})
    assert config.sampling.num_steps == round(horizon / 0.2) + 1
    assert config.sampling.grid_horizon == pytest.approx(horizon)
    for level, default in zip(config.levels, DEFAULT_LEVELS):
        assert max(level.horizons) == pytest.approx(horizon)
        assert len(level.horizons) <= len(default.horizons)
        assert all(abs(T / 0.2 - round(T / 0.2)) < 1e-6 for T in level.horizons)
    assert experiment.planner_config({"horizon": 5}).levels == DEFAULT_LEVELS


def test_pseudo_parameters_and_their_errors():
    assert experiment.planner_config({"max_level": 1}).levels == DEFAULT_LEVELS[:1]
    assert [g.n_speeds for g in experiment.planner_config({"n_speeds_scale": 2}).levels] == \
        [2 * g.n_speeds for g in DEFAULT_LEVELS]
    with pytest.raises(ValueError, match="horizon"):
        experiment.planner_config({"horizon": 3.1})
    with pytest.raises(ValueError, match="max_level"):
        experiment.planner_config({"max_level": 4})
    with pytest.raises(ValueError, match="streams_off"):
        experiment.planner_config({"streams_off": "overtake+fly"})
    assert experiment.planner_config({"streams_off": "overtake+yield"}).streams == ("follow", "left", "right", "stop")
