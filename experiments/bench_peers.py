"""ffjax's planning cycle against CommonRoad's reactive planner on the same scenario states, in one run.

    python experiments/bench_peers.py [--scenario overtake] [--map auto|builtin|real] [--seed 0]
        [--states 12] [--every 4] [--rp-levels 1 2] [--dense-scale 10] [--repeats 3] [--csv PATH] [--json PATH]

Needs the peers extra: ``pip install commonroad-reactive-planner==2025.1`` (it keeps the pinned
commonroad-io / drivability-checker versions).

States: one closed-loop ffjax episode (constant-velocity prediction) of ``--scenario``; every ``--every``
cycles (0.2 s each) from cycle ``--every`` on, the ego state and the prediction are kept, up to ``--states``
of them. At each state, timed after warm-up and in the same process:

- ``ffjax``: the default planner's cycle (all levels it needs, FF search included), the median of
  ``--repeats`` calls; its evaluated trajectories are the candidates of every level sampled that cycle;
- ``ffjax_dense``: the same with every level's end-speed count times ``--dense-scale`` (level 1 then has
  > 5000 candidates), to compare a cycle of thousands of candidates with the reactive planner's level 1;
- ``rp_L<i>``: ``ReactivePlanner.plan(i)`` for each ``--rp-levels`` (default settings, single process:
  360 / 1710 / 8874 trajectories at levels 1-3), one call. It sees the same obstacles: each one's most
  probable predicted mode, resampled to its 0.1 s grid, as a CommonRoad trajectory prediction. Its
  reference path is the ego's lane path extended 200 m straight past its end (the planner raises when a
  sample leaves the curvilinear domain).

Per state and pair, ratios are taken pair by pair, then their median over the states: time per evaluated
trajectory (``rp_L<i>`` / ``ffjax``), cycle time (``rp_L1`` / ``ffjax_dense``), and collision checking per
checked trajectory (the reactive planner's loop of one ``pycrcc`` OBB query per step over the trajectories
it checks, against ffjax's batched checker per candidate; the planner runs it fused with sampling in one jit
per level, so ffjax's number is sampling + collision, an upper bound). Timings on a shared CPU are noisy.

JSON keys (flat): ``states``; ``<p>_cycle_ms_median``, ``<p>_traj_per_cycle_median``,
``<p>_us_per_traj_median`` for p in ffjax, ffjax_dense, rp_L<i>; ``ratio_us_per_traj_rp_L<i>_vs_ffjax``,
``ratio_us_per_traj_rp_L<i>_vs_ffjax_dense``, ``ratio_cycle_rp_L1_vs_ffjax_dense``,
``ratio_cycle_rp_L1_vs_ffjax``, ``ffjax_collision_us_per_traj_median``, ``rp_collision_us_per_checked_median``
(over the rp_L1 calls), ``ratio_collision_per_traj``.
"""
from __future__ import annotations

import argparse
import logging
import os
import statistics
import time
from pathlib import Path

import numpy as np

from ffjax.experiment import default_scenarios_dir, make_planner, make_predictor, resolve_map, write_csv, write_json
from ffjax.sim import make_episode, run_episode
from ffjax.world import SETUP_NAMES, paper_setup

RP_DT, RP_STEPS, EXTEND_M = 0.1, 70, 200.0


def import_rp():
    """The reactive planner's modules, or an ImportError naming the extra."""
    try:
        from commonroad_rp.reactive_planner import ReactivePlanner
        from commonroad_rp.utility.config import ReactivePlannerConfiguration
        from commonroad_rp.utility.utils_coordinate_system import create_coordinate_system
    except ImportError as exc:
        raise ImportError("bench_peers needs the peers extra: pip install commonroad-reactive-planner==2025.1") \
            from exc
    return ReactivePlanner, ReactivePlannerConfiguration, create_coordinate_system


class _Recorder:
    """Wraps a planner in ``run_episode``: keeps (view, prediction) every ``every`` cycles."""

    def __init__(self, planner, every: int, limit: int):
        self.planner, self.every, self.limit, self.k, self.states = planner, every, limit, 0, []

    def warmup(self, view, prediction, **kwargs):
        self.planner.warmup(view, prediction, **kwargs)

    def plan(self, view, prediction):
        if self.k and self.k % self.every == 0 and len(self.states) < self.limit:
            self.states.append((view, prediction))
        self.k += 1
        return self.planner.plan(view, prediction)


def collect_states(setup, seed: int, *, every: int, limit: int) -> list:
    """(view, prediction) pairs of one closed-loop ffjax episode with constant-velocity prediction."""
    episode = make_episode(setup, seed)
    recorder = _Recorder(make_planner("ffstreams"), every, limit)
    run_episode(episode, recorder, make_predictor("cv", episode))
    return episode, recorder.states


def time_ffjax(planner, states, repeats: int) -> list[dict]:
    """Per state: median cycle time (ms), candidates evaluated, collision time (ms)."""
    planner.warmup(*states[0])
    planner.plan(*states[0])
    out = []
    for view, prediction in states:
        times, plan = [], None
        for _ in range(repeats):
            t0 = time.perf_counter()
            plan = planner.plan(view, prediction)
            times.append(time.perf_counter() - t0)
        d = plan.diagnostics
        n = sum(v for k, v in d.items() if k.startswith("candidates_"))
        # the collision test runs fused with sampling in one jit per level: their joint time bounds it
        t_coll = d["t_collision"] if "t_collision" in d else d.get("t_sampling_collision", float("nan"))
        out.append(dict(cycle_ms=1e3 * statistics.median(times), traj=n, collision_ms=1e3 * t_coll))
    return out


def _rp_scenario(net, view, prediction):
    """A CommonRoad scenario at the state: the network and each obstacle's most probable mode at 0.1 s."""
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.scenario import Scenario
    from commonroad.scenario.state import CustomState, InitialState
    from commonroad.scenario.trajectory import Trajectory
    scenario = Scenario(dt=RP_DT)
    scenario.add_objects(net)
    t = RP_DT * np.arange(RP_STEPS + 1)
    for m in range(prediction.xy.shape[0]):
        k = int(np.argmax(prediction.prob[m]))
        x = np.interp(t, prediction.t, prediction.xy[m, k, :, 0])
        y = np.interp(t, prediction.t, prediction.xy[m, k, :, 1])
        yaw = np.interp(t, prediction.t, np.unwrap(prediction.yaw[m, k]))
        v = np.hypot(np.gradient(x, RP_DT), np.gradient(y, RP_DT))
        shape = Rectangle(float(prediction.length[m]), float(prediction.width[m]))
        states = [CustomState(time_step=i, position=np.array([x[i], y[i]]), orientation=float(yaw[i]),
                                  velocity=float(v[i])) for i in range(1, RP_STEPS + 1)]
        init = InitialState(time_step=0, position=np.array([x[0], y[0]]), orientation=float(yaw[0]),
                            velocity=float(v[0]), acceleration=0.0, yaw_rate=0.0, slip_angle=0.0)
        scenario.add_objects(DynamicObstacle(scenario.generate_object_id(), ObstacleType.CAR, shape, init,
                                             TrajectoryPrediction(Trajectory(1, states), shape)))
    return scenario


def _rp_problem(view):
    from commonroad.common.util import Interval
    from commonroad.planning.goal import GoalRegion
    from commonroad.planning.planning_problem import PlanningProblem
    from commonroad.scenario.state import CustomState, InitialState
    ego = view.ego
    init = InitialState(time_step=0, position=np.array([ego.x, ego.y]), orientation=float(ego.yaw),
                        velocity=float(ego.v), acceleration=float(ego.a), yaw_rate=0.0, slip_angle=0.0)
    return PlanningProblem(1, init, GoalRegion([CustomState(time_step=Interval(0, 1000))]))


def _extended_path(path) -> np.ndarray:
    xy = np.stack([path.x, path.y], 1)
    extra = np.arange(1.0, EXTEND_M + 1.0, 1.0)
    tail = xy[-1] + extra[:, None] * np.array([np.cos(path.theta[-1]), np.sin(path.theta[-1])])
    return np.concatenate([xy, tail])


def time_rp(episode, states, levels) -> list[dict]:
    """Per state and level: cycle time (ms), trajectories, collision-check time (ms) and checked count."""
    ReactivePlanner, Config, create_cs = import_rp()
    net = episode.setup.loaded.scenario.lanelet_network
    cs = create_cs(_extended_path(episode.lanes.path))
    out = []
    for view, prediction in states:
        row = {}
        for level in levels:
            config = Config()
            config.debug.multiproc = False
            config.debug.logging_level = "ERROR"
            config.update(_rp_scenario(net, view, prediction), _rp_problem(view))
            planner = ReactivePlanner(config)
            planner.set_reference_path(coordinate_system=cs)
            planner.reset(initial_state_cart=planner.x_0)     # curvilinear start on the new path
            planner.set_desired_velocity(desired_velocity=episode.v_desired, current_speed=float(view.ego.v))
            coll0 = planner.journal["collision_check"]     # a module-level dict in commonroad_rp: use deltas
            t0 = time.perf_counter()
            planner.plan(level)
            cycle = time.perf_counter() - t0
            row[f"rp_L{level}"] = dict(cycle_ms=1e3 * cycle, traj=planner.total_count_samples,
                                       collision_ms=1e3 * (planner.journal["collision_check"] - coll0),
                                       checked=planner.infeasible_count_collision + 1)
        out.append(row)
    return out


def _median(values):
    values = [v for v in values if v == v]
    return statistics.median(values) if values else float("nan")


def summarize(ff, dense, rp, levels) -> tuple[dict, list[dict]]:
    """Flat summary keys and one CSV row per state."""
    per = {"ffjax": ff, "ffjax_dense": dense, **{f"rp_L{lv}": [r[f"rp_L{lv}"] for r in rp] for lv in levels}}
    us = {p: [1e3 * x["cycle_ms"] / max(x["traj"], 1) for x in rows] for p, rows in per.items()}
    out = {"states": len(ff)}
    for p, rows in per.items():
        out[f"{p}_cycle_ms_median"] = _median([x["cycle_ms"] for x in rows])
        out[f"{p}_traj_per_cycle_median"] = _median([x["traj"] for x in rows])
        out[f"{p}_us_per_traj_median"] = _median(us[p])
    for lv in levels:
        for base in ("ffjax", "ffjax_dense"):
            out[f"ratio_us_per_traj_rp_L{lv}_vs_{base}"] = _median([a / b for a, b in zip(us[f"rp_L{lv}"], us[base])])
    if 1 in levels:
        for base in ("ffjax_dense", "ffjax"):
            out[f"ratio_cycle_rp_L1_vs_{base}"] = _median([r["rp_L1"]["cycle_ms"] / x["cycle_ms"]
                                                           for r, x in zip(rp, per[base])])
        ff_coll = [1e3 * x["collision_ms"] / max(x["traj"], 1) for x in ff]
        rp_coll = [1e3 * r["rp_L1"]["collision_ms"] / r["rp_L1"]["checked"] for r in rp]
        out["ffjax_collision_us_per_traj_median"] = _median(ff_coll)
        out["rp_collision_us_per_checked_median"] = _median(rp_coll)
        out["ratio_collision_per_traj"] = _median([a / b for a, b in zip(rp_coll, ff_coll)])
    rows = []
    for i in range(len(ff)):
        row = {"state": i}
        for p, items in per.items():
            row.update({f"{p}_cycle_ms": round(items[i]["cycle_ms"], 3), f"{p}_traj": items[i]["traj"],
                        f"{p}_us_per_traj": round(us[p][i], 3)})
        rows.append(row)
    return out, rows


def table(summary: dict, levels) -> str:
    lines = [f"{'planner':12s} {'traj/cycle':>10s} {'ms/cycle':>10s} {'us/traj':>9s}"]
    for p in ["ffjax", "ffjax_dense"] + [f"rp_L{lv}" for lv in levels]:
        lines.append(f"{p:12s} {summary[f'{p}_traj_per_cycle_median']:10.0f} {summary[f'{p}_cycle_ms_median']:10.1f} "
                     f"{summary[f'{p}_us_per_traj_median']:9.2f}")
    lines.append("")
    lines += [f"{k:44s} {v:10.1f}" for k, v in summary.items() if k.startswith("ratio_")]
    if "rp_collision_us_per_checked_median" in summary:
        lines.append(f"{'collision us/traj: ffjax (fused w/ sampling)':44s} "
                     f"{summary['ffjax_collision_us_per_traj_median']:10.2f}")
        lines.append(f"{'collision us/checked traj: rp pycrcc loop':44s} "
                     f"{summary['rp_collision_us_per_checked_median']:10.1f}")
    return "\n".join(lines)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", default="overtake", choices=SETUP_NAMES)
    parser.add_argument("--map", default="auto", choices=("auto", "builtin", "real"))
    parser.add_argument("--scenarios-dir", type=Path, default=default_scenarios_dir())
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--states", type=int, default=12)
    parser.add_argument("--every", type=int, default=4, help="cycles between kept states")
    parser.add_argument("--rp-levels", type=int, nargs="+", default=[1, 2], choices=(1, 2, 3))
    parser.add_argument("--dense-scale", type=float, default=10.0)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--csv", type=Path, default=None)
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    logging.getLogger("commonroad_rp").setLevel(logging.ERROR)
    import_rp()
    load = {"loadavg_1min": os.getloadavg()[0], "cpu_count": os.cpu_count()}
    map_kind = resolve_map(args.map, args.scenarios_dir)
    setup = paper_setup(args.scenario, map_kind=map_kind, scenarios_dir=args.scenarios_dir)
    episode, states = collect_states(setup, args.seed, every=args.every, limit=args.states)
    if not states:
        raise SystemExit("the episode ended before the first kept state; lower --every")
    ff = time_ffjax(make_planner("ffstreams"), states, args.repeats)
    dense = time_ffjax(make_planner("ffstreams", {"n_speeds_scale": args.dense_scale}), states, args.repeats)
    rp = time_rp(episode, states, args.rp_levels)
    summary, rows = summarize(ff, dense, rp, args.rp_levels)
    print(f"\nffjax vs CommonRoad reactive planner: {len(states)} states of {args.scenario} ({map_kind} map, "
          f"seed {args.seed}); medians over states, ratios pair by pair; shared CPU, noisy; load average "
          f"{load['loadavg_1min']:.1f} -> {os.getloadavg()[0]:.1f} on {load['cpu_count']} cores\n")
    summary.update(load, loadavg_1min_end=os.getloadavg()[0])
    print(table(summary, args.rp_levels))
    if args.csv:
        write_csv(args.csv, rows)
    if args.json:
        write_json(args.json, summary)
    return summary


if __name__ == "__main__":
    main()
