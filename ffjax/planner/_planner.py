"""The FFStreams++ planning cycle: streams -> certified facts -> FF search -> plan.

One call of ``FFStreamsPlanner.plan(view, prediction)``:

1. project the ego onto the route path (Frenet start) and read the scene (lanes, leader, targets); a leader
   whose tracked speed falls fast is checked as braking on to a stop (``_braking.py``);
2. level 1: sample all the registry's streams from the start in one jit call, mask infeasible candidates, test
   every candidate (plus a braking continuation) against every obstacle's two most probable modes;
3. certify per stream the cheapest collision-free candidates as configurations (and, where a later
   level chains, the cheapest ones that are clear but not yet a safe end), write the PDDL problem
   and solve it with the FF search (weighted A*, h_FF): reach ``done`` = a safe end configuration;
4. no plan -> next level: denser/wider grids from the start, and the streams applied again from the
   previous level's end configurations (time-consistent: checked against predictions from their
   time on); after the last level, the fallback (strongest braking within limits), flagged.

Plan cost = Σ over its actions of (maneuver constant + trajectory J) (see the driving domain).
"""
from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import jax
import numpy as np

from ffjax._compiled import release_compiled_kernels
from ffjax.collision import ObstacleWindow
from ffjax.interface import Action, Decision, Plan, PlannedTrajectory, WorldView, check_heading_along_route
from ffjax.predict import Prediction
from ffjax.sampling import FrenetStart, PathTable
from ffjax.search import ground, solve, write_problem
from ffjax.world import FrenetState, PredictionError, to_cartesian

from ._braking import SpeedTracker, braking_leaders, with_braking_leaders
from ._config import LevelGrid, PlannerConfig
from ._fallback import (
    FallbackLimits,
    choose_candidate,
    fallback_candidates,
    first_collision,
    first_overdriven,
    with_overdriven,
)
from ._graph import Conf, ConfGraph, Edge
from ._kernels import (
    HEADWAY_LANE_HALF,
    TRAJECTORY_FIELDS,
    LevelParams,
    LevelResult,
    evaluate_level,
    resample_picks,
    stopping_distance,
)
from ._reservation import with_conflict_reservation
from ._scene import Scene, analyse_scene, lane_of, stream_context
from ._stats import CycleStats
from ._streams import applicable, stream_of_action
from ._warmup import obstacle_bucket, placeholder_prediction, warm_levels, warm_shapes

log = logging.getLogger(__name__)

__all__ = ["FFStreamsPlanner", "prediction_window"]

PATH_BUCKET = 512          # path points (256 m at ds = 0.5 m)
_FAR = 1e5                 # where padding obstacles stand, m
STOPPED_SPEED = 0.5        # m/s: a plan ending slower than this brings the ego to rest
RAMP_ROOM = 1.5            # a start too fast for the gentle stop may brake this much harder than it now must


def prediction_window(prediction: Prediction, start: int, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """``xy [M,K,steps,2]`` and ``yaw [M,K,steps]`` from grid index ``start`` on; beyond the end of the
    prediction each mode continues at its last velocity (constant-velocity extrapolation)."""
    xy, yaw = prediction.xy, prediction.yaw
    have = xy.shape[2]
    idx = np.arange(start, start + steps)
    inside = np.minimum(idx, have - 1)
    out_xy, out_yaw = xy[:, :, inside], yaw[:, :, inside]
    beyond = idx - (have - 1)
    if have >= 2 and (beyond > 0).any():
        vel = xy[:, :, -1] - xy[:, :, -2]                              # per step, [M,K,2]
        out_xy = out_xy + np.maximum(beyond, 0)[None, None, :, None] * vel[:, :, None, :]
    return out_xy.astype(np.float32), out_yaw.astype(np.float32)


def _obstacle_window(pred: Prediction, start: int, steps: int) -> ObstacleWindow:
    """The prediction over ``steps`` steps from grid index ``start`` (see ``prediction_window``), M padded
    to its ``obstacle_bucket`` with point obstacles far away (never colliding)."""
    xy, yaw = prediction_window(pred, start, steps)
    prob, length, width = pred.prob, pred.length, pred.width
    m = xy.shape[0]
    pad = obstacle_bucket(m) - m
    if not pad:
        return ObstacleWindow(xy, yaw, prob, length, width)
    k, s = xy.shape[1], xy.shape[2]
    far_xy = np.full((pad, k, s, 2), _FAR, np.float32)
    far_prob = np.zeros((pad, k), np.float32)
    far_prob[:, 0] = 1.0
    return ObstacleWindow(np.concatenate([xy, far_xy]), np.concatenate([yaw, np.zeros((pad, k, s), np.float32)]),
                          np.concatenate([prob, far_prob]), np.concatenate([length, np.zeros(pad, np.float32)]),
                          np.concatenate([width, np.zeros(pad, np.float32)]))


def _reserved_span(pred: Prediction, dt: float) -> tuple[float, float]:
    """The first and last time (s) at which a conflict-zone reservation row (``ids`` < 0) of ``pred`` is
    active ((inf, -inf) where none is)."""
    rows = pred.ids < 0
    active = (np.abs(pred.xy[rows, 0, :, 0]) < 0.5 * _FAR).any(axis=0) if rows.any() else np.zeros(1, bool)
    if not active.any():
        return np.inf, -np.inf
    steps = np.flatnonzero(active)
    return float(steps[0] * dt), float(steps[-1] * dt)


class FFStreamsPlanner:
    """FFStreams++ with JAX streams and the compact FF search. ``plan(view, prediction) -> Plan``."""

    def __init__(self, config: PlannerConfig | None = None):
        self.config = config or PlannerConfig()
        self._path_memo: tuple | None = None
        self._stream_of_action = stream_of_action(self.config.registry, self.config.domain)
        self._last_stream: str | None = None      # the first maneuver of the last cycle's plan (switch_cost)
        self._speeds = SpeedTracker()             # obstacle speeds of the last cycles (braking_leaders)
        self._hurry = False                       # a cycle of this episode was in a hurry (Scene.hurry)

    # -- helpers ---------------------------------------------------------------------------------
    def _path_table(self, path) -> PathTable:
        """The route as a ``PathTable``, padded with its straight extension to a multiple of
        ``PATH_BUCKET`` points so that maps of similar size share compiled kernels."""
        if self._path_memo is None or self._path_memo[0] is not path:
            n = len(path.s)
            pad = -n % PATH_BUCKET
            extra = path.ds * np.arange(1, pad + 1)
            s = np.concatenate([path.s, path.s[-1] + extra])
            x = np.concatenate([path.x, path.x[-1] + extra * np.cos(path.theta[-1])])
            y = np.concatenate([path.y, path.y[-1] + extra * np.sin(path.theta[-1])])
            theta = np.concatenate([path.theta, np.full(pad, path.theta[-1])])
            kappa = np.concatenate([path.kappa, np.zeros(pad)])
            self._path_memo = (path, PathTable.from_arrays(s, x, y, theta, kappa))
        return self._path_memo[1]

    def _check_prediction(self, prediction: Prediction) -> Prediction:
        """The prediction on the planner's grid, its top modes. ``Prediction`` validates itself on
        construction (finite, sizes > 0, uniform t from 0, S >= 2 with obstacles); here only the grid step
        must match the planner's."""
        dt = self.config.sampling.dt
        if prediction.num_obstacles and prediction.xy.shape[2] > 1 and abs(prediction.dt - dt) > 1e-6:
            raise PredictionError("Prediction", "t", f"time step {prediction.dt} s differs from the planner "
                                  f"grid's {dt} s (convert it with the predictor's hand-off)")
        return prediction.top_modes(min(self.config.collision.num_modes, prediction.num_modes))

    # -- one level -------------------------------------------------------------------------------
    def _level(self, index: int, level: LevelGrid, graph: ConfGraph, scene: Scene, pred: Prediction,
               path: PathTable, chain: list[Conf], stats: CycleStats, *, sampling=None, only=None,
               warm: bool = False) -> list[Conf]:
        """Sample, check and certify one level; returns the configurations later levels may chain from.

        ``sampling`` overrides the sampling config (the emergency level's a_max), ``only`` restricts the
        streams that may be certified; ``warm`` (warm-up only) runs the re-sampling even with no picks, so
        that it compiles for this level's shapes whatever the scene."""
        cfg = self.config
        streams = cfg.registry
        dt, steps = cfg.sampling.dt, cfg.sampling.num_steps
        # Two static batch sizes B per level: the root alone where nothing chains (most level-2/3 calls: every
        # one on the highway, two in three at the intersections), else the root and ``chain_starts`` chained
        # starts, padded with the root (padding ignored). Padding every call to the full B sampled and checked
        # 4-5x the candidates a chainless call needs.
        starts = [graph.root] + chain
        if chain:
            starts = starts + [graph.root] * (1 + level.chain_starts - len(starts))
        t0 = time.perf_counter()
        contexts = [stream_context(scene, q.frenet[0], q.frenet[1], q.frenet[3], q.t, a0=q.frenet[2]) for q in starts]
        allowed = [s for s in cfg.streams if not only or s in only]
        usable = [applicable(c, streams) & np.isin([s.name for s in streams], allowed) for c in contexts]
        stack = lambda items: jax.tree.map(lambda *x: np.stack(x), *items)  # noqa: E731
        batch_start = stack([FrenetStart(*(np.float32(v) for v in q.frenet)) for q in starts])
        batch_ctx = stack(contexts)
        # Chained starts all begin at the grid horizon: they are checked against the prediction from then on.
        n_window = steps + cfg.brake_steps
        root = _obstacle_window(pred, 0, n_window)
        chained = root if not level.chain_starts else _obstacle_window(   # unused without chained starts
            pred, round(cfg.sampling.grid_horizon / dt), n_window)
        zone = np.asarray(scene.conflict if scene.conflict is not None else (np.inf, np.inf), np.float32)
        # The stopping invariant before a reserved zone, per start: its line is the zone's entry less the
        # collision margin (the stop targets keep stop_margin); a start already past it is committed, and one
        # too fast for the gentle deceleration may brake as hard as it now must, with room to ramp up to it.
        since, until = _reserved_span(pred, dt)
        stop_line = zone[0] - float(cfg.collision.margin_lon) if np.isfinite(zone[0]) else np.inf
        gaps = np.array([stop_line - (q.frenet[0] + scene.ego_half_length) for q in starts])
        t_start = np.array([q.t for q in starts])
        reserved_until = np.where(gaps > 0, until - t_start, -np.inf).astype(np.float32)
        reserved_from = (since - cfg.go_first_margin - t_start).astype(np.float32)
        needed = RAMP_ROOM * _needed_decel(np.array([q.frenet[1] for q in starts]),
                                           np.array([q.frenet[2] for q in starts]), gaps, cfg.reservation_stop_jerk)
        stop_decel = np.maximum(cfg.reservation_stop_decel, needed).astype(np.float32)
        params = LevelParams.of(cfg, scene.ego_half_length, len(starts), zone=zone, stop_line=stop_line,
                                stop_decel=stop_decel, reserved_from=reserved_from, reserved_until=reserved_until)
        out = evaluate_level(sampling or cfg.nominal_sampling, cfg.collision, path, batch_start, batch_ctx, root,
                             chained, params, level=level, streams=streams, brake_steps=cfg.brake_steps)
        out = jax.tree.map(np.asarray, out)
        out = out.replace(first=out.first[:, : pred.num_obstacles])
        behind = np.zeros(len(out.cost), bool)
        if cfg.followers_yield:
            out, behind = _followers_yield(out, scene, [float(c.lane_l) for c in contexts], n_window)
        off_goal_lane, into_goal_lane = _goal_lane_moves(out, scene, [q.frenet[3] for q in starts],
                                                        cfg.goal_lane_cost > 0)
        comfort_waived = into_goal_lane | scene.hurry
        stats.t_sampling_collision += time.perf_counter() - t0
        stats.count_level(np.asarray(out.feasible), np.asarray((np.asarray(out.first) >= steps).all(axis=1)),
                          np.asarray(out.rejected), len(starts))
        return self._certify(index, graph, starts, (path, batch_start, batch_ctx), np.array(usable), out, sampling,
                             stats, warm=warm, hit_from_behind=behind,
                             off_goal_lane=off_goal_lane, comfort_waived=comfort_waived)

    def _certify(self, index, graph, starts, batch, applicable, out: LevelResult, sampling,
                 stats: CycleStats, *, hit_from_behind: np.ndarray, off_goal_lane: np.ndarray,
                 comfort_waived: np.ndarray, warm: bool = False) -> list[Conf]:
        """Certify per stream the cheapest candidates; ``batch`` = (path, starts, contexts) of the level's call.
        ``warm``: re-sample even when nothing is picked (an all-zero pick buffer), to compile it;
        ``hit_from_behind`` ``[B·N]``: a follower is predicted to run into the candidate (``follower_penalty``);
        ``off_goal_lane`` ``[B·N]``: near the goal it stays out of the goal's lane (``goal_lane_cost``);
        ``comfort_waived`` ``[B·N]``: it pays no comfort penalty (it moves into the goal's lane near the goal,
        or ``Scene.hurry``)."""
        cfg, level = self.config, self.config.levels[index]
        streams = cfg.registry
        steps, horizon = cfg.sampling.num_steps, cfg.sampling.grid_horizon
        chains_later = index + 1 < cfg.max_level and cfg.levels[index + 1].chain_starts > 0
        feasible, first, T = out.feasible, out.first, out.T
        # An uncomfortable candidate certifies at a penalty: comfortable plans win where they exist. A first
        # trajectory of another maneuver than the last cycle's pays switch_cost (no flicker between near ties).
        comfort = cfg.comfort
        extra = 0.0 if comfort is None else comfort.penalty + comfort.penalty_per_excess * out.discomfort
        cost = out.cost + np.where((out.discomfort > 0) & ~comfort_waived, extra, 0.0) \
            + cfg.headway_penalty * out.headway \
            + np.where(hit_from_behind, cfg.follower_penalty, 0.0) + np.where(off_goal_lane, cfg.goal_lane_cost, 0.0)
        clear = (first >= steps).all(axis=1)
        safe = (first >= steps + cfg.brake_steps).all(axis=1) & out.zone_ok
        n_s = level.size
        if self._last_stream is not None and cfg.switch_cost:
            stream_of = np.repeat(np.tile(np.arange(len(streams)), len(starts)), n_s)
            from_root = np.repeat(np.array([q is graph.root for q in starts]), len(streams) * n_s)
            last = [s.name for s in streams].index(self._last_stream)
            cost = cost + np.where(from_root & (stream_of != last), cfg.switch_cost, 0.0)
        picks: list[tuple[int, int, str, bool]] = []       # (start b, flat index, stream, is chain candidate)
        seen_starts = set()
        for b, q in enumerate(starts):
            if q.name in seen_starts:
                continue
            seen_starts.add(q.name)
            for j, name in enumerate(s.name for s in streams):
                if not applicable[b][j]:
                    continue
                base = (b * len(streams) + j) * n_s
                seg = slice(base, base + n_s)
                ok = feasible[seg] & clear[seg]
                groups = [(ok & safe[seg], level.top_k, False)]
                if chains_later and b == 0:       # chain from the root only: all chain starts share t = horizon
                    groups.append((ok & ~safe[seg] & (np.abs(T[seg] - horizon) < 1e-6), level.top_k, True))
                groups.append((feasible[seg] & ~clear[seg], 1, False))        # shows why a maneuver fails
                for mask, k, is_chain in groups:
                    idx = np.flatnonzero(mask)
                    for i in idx[np.argsort(cost[seg][idx], kind="stable")[:k]]:
                        picks.append((b, base + i, name, is_chain))
        if not picks and not warm:
            return []
        flat = np.array([p[1] for p in picks], dtype=np.int32)
        cap = max(1, len(starts) * len(streams) * (2 * level.top_k + 1))
        padded = np.zeros(cap, np.int32)
        padded[: len(flat)] = flat
        t0 = time.perf_counter()
        samples = resample_picks(sampling or cfg.nominal_sampling, *batch, padded, level=level, streams=streams)
        samples = {k: np.asarray(v)[: len(flat)] for k, v in samples.items()}
        stats.t_certify += time.perf_counter() - t0
        chain_confs = []
        t_grid = cfg.sampling.times()
        for p, (b, i, name, is_chain) in enumerate(picks):
            q_from = starts[b]
            conf = Conf(name=f"q{len(graph.confs)}", t=q_from.t + float(samples["T"][p]),
                        frenet=tuple(float(samples[f"end_{k}"][p]) for k in ("s", "ds", "dds", "l", "dl", "ddl")),
                        x=float(samples["end_x"][p]), y=float(samples["end_y"][p]), yaw=float(samples["end_yaw"][p]),
                        safe_end=bool(safe[i]))
            cleared = tuple(int(m) for m in np.flatnonzero(first[i] >= steps))
            extra = float(cost[i] - out.cost[i])
            edge = Edge(q_from.name, conf.name, name, float(samples["T"][p]), float(samples["cost"][p]) + extra,
                        cleared, {"t": t_grid, **{k: samples[k][p] for k in TRAJECTORY_FIELDS}}, index + 1,
                        discomfort=float(out.discomfort[i]))
            graph.add(conf, edge)
            if is_chain:
                chain_confs.append((edge.cost, conf))
        chain_confs.sort(key=lambda c: c[0])
        return [c for _, c in chain_confs]

    # -- search ------------------------------------------------------------------------------------
    def _search(self, graph: ConfGraph, scene: Scene, pred: Prediction, view: WorldView, level: int,
                stats: CycleStats):
        cfg = self.config
        t0 = time.perf_counter()
        facts = [("on_init_lane",) if scene.on_init_lane else ("on_second_lane",)]
        if scene.there_is_front_obs:
            facts.append(("there_is_front_obs",))
        if scene.before_intersection:
            facts.append(("before_intersection",))
        names = [f"o{int(i)}" if i >= 0 else f"zone{-1 - int(i)}" for i in pred.ids]
        problem = graph.to_problem(names, pred.xy[:, 0, 0] if pred.num_obstacles else np.zeros((0, 2)), facts,
                                   cfg.registry, cfg.domain, name=f"t{view.time:.2f}_level{level}")
        task = ground(problem)
        stats.t_grounding += time.perf_counter() - t0
        result = solve(task, algorithm=cfg.search_algorithm, heuristic=cfg.search_heuristic,
                       weight=cfg.search_weight, max_expansions=cfg.max_expansions)
        stats.t_search += result.times.get("search", 0.0)
        stats.expansions += result.expansions
        if cfg.write_problems is not None:
            self._write(problem, result, Path(cfg.write_problems))
        return result

    @staticmethod
    def _write(problem, result, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{problem.name}.pddl").write_text(write_problem(problem))
        lines = [f"({name} {' '.join(args)})" for name, args in result.plan] or [f"; {result.status}"]
        (folder / f"{problem.name}.plan").write_text("\n".join(lines) + f"\n; cost = {result.cost:.6f}\n")

    # -- the cycle ---------------------------------------------------------------------------------
    def plan(self, view: WorldView, prediction: Prediction) -> Plan:
        """One planning cycle (see the module docstring). Never raises for "no plan": falls back.

        ``diagnostics["beyond_route_end"]`` flags a plan whose trajectory leaves the mapped route (it then
        runs along the path's straight extension)."""
        check_heading_along_route(view)
        return _flag_route_end(self._cycle(view, prediction, search=True), view.lanes.path)

    def warmup(self, view: WorldView, prediction: Prediction, *, max_obstacles: int | None = None) -> None:
        """Compile every kernel a cycle on this map can reach, so that no cycle compiles.

        Runs all levels on ``prediction`` (no search), then every level, the emergency level and the
        certification re-sampling once per obstacle bucket (``obstacle_bucket``) from the smallest up to
        the one holding ``max_obstacles`` predicted obstacles (default: the prediction's count) plus the
        reservation's ``RESERVATION_PIECES`` virtual rows where the view has a conflict zone, with the
        prediction's modes K and, for the bucket an empty prediction falls into, K = 1 as well. The
        path bucket is this view's route; a prediction with more obstacles or modes compiles again.
        First drops every compiled kernel of the process if it nears ``vm.max_map_count``
        (``ffjax._compiled``): a long sweep or scenario folder would otherwise abort inside XLA.
        """
        release_compiled_kernels()
        self._cycle(view, prediction, search=False)
        pred = self._check_prediction(prediction)
        for count, modes in warm_shapes(self.config, view, pred, max_obstacles):
            warm_levels(self, view, placeholder_prediction(prediction.t, count, modes, _FAR))

    def reset(self) -> None:
        """Forget the last cycle's maneuver (a new episode pays no switch cost on its first cycle) and the
        obstacles' tracked speeds and whether the episode is in a hurry."""
        self._last_stream = None
        self._speeds.clear()
        self._hurry = False

    @property
    def timing(self):
        """``PlannerConfig.timing``: how the simulator drives this planner (an ``ffjax.interface.PlannerTiming``)."""
        return self.config.timing

    def _cycle(self, view: WorldView, prediction: Prediction, *, search: bool) -> Plan:
        stats = CycleStats(tuple(s.name for s in self.config.registry))
        t_start = time.perf_counter()
        pred = self._check_prediction(prediction)
        stats.t_prediction = time.perf_counter() - t_start
        path = self._path_table(view.lanes.path)
        scene = analyse_scene(view, pred, self.config, hurry=self._hurry)
        stats.hurry = scene.hurry
        if search:
            self._hurry = scene.hurry
        if search and self.config.braking_leaders and pred.num_obstacles:
            self._speeds.update(view.time, pred.ids, scene.obstacle_v)
            accel = np.clip(self._speeds.acceleration(pred.ids), -self.config.fallback_full_decel, 0.0)
            braking = braking_leaders(scene, accel, self.config.braking_decel)
            stats.braking_leaders = int(braking.sum())
            pred = with_braking_leaders(pred, braking, accel)
            scene = dataclasses.replace(scene, obstacle_decel=np.where(braking, -accel, 0.0))
        if self.config.conflict_reservation:
            pred = with_conflict_reservation(
                pred, view.lanes.path, view.conflict_s, float(scene.start.s), scene.ego_half_length,
                lane_width=view.lanes.width, extra_radius=self.config.reservation_radius,
                margin_steps=int(round(self.config.reservation_margin / self.config.sampling.dt)),
                all_modes=prediction, ignore=scene.followers if self.config.followers_yield else None)
        # The lane's edges bound every candidate's l (traced: a new corridor each cycle compiles nothing).
        nominal = dataclasses.replace(self.config.nominal_sampling, l_min=float(max(scene.corridor[0], -1e3)),
                                      l_max=float(min(scene.corridor[1], 1e3)))
        graph, chain, result, level = ConfGraph(Conf.root(scene.start, view.ego)), [], None, 0
        for level in range(1, self.config.max_level + 1):
            grid = self.config.levels[level - 1]
            chain = self._level(level - 1, grid, graph, scene, pred, path, chain[: grid.chain_starts], stats,
                                sampling=nominal)
            if not search:
                continue
            result = self._search(graph, scene, pred, view, level, stats)
            if result.solved and (self._settled(graph, result) or level == self.config.max_level):
                break
        emergency = False
        if search and result is not None and not result.solved and \
                self.config.emergency_decel > self.config.sampling.a_max:
            # Emergency level: brake harder than comfortable (yield / stop only) rather than collide.
            emergency = True
            hard = dataclasses.replace(nominal, a_max=self.config.emergency_decel)
            self._level(0, self.config.levels[0], graph, scene, pred, path, [], stats, sampling=hard,
                        only=("yield", "stop"))
            result = self._search(graph, scene, pred, view, level + 1, stats)
        stats.emergency = emergency
        stats.t_total = time.perf_counter() - t_start
        if result is None or not result.solved:
            self._last_stream = None
            return self._fallback(view, scene, level, stats, pred)
        return self._to_plan(graph, result, level, stats)

    def _settled(self, graph: ConfGraph, result) -> bool:
        """Whether a solved plan ends the cycle before the last level: with comfort limits, only a plan whose
        trajectories are all comfortable and that does not bring the ego to rest (a denser level may find a
        comfortable way on, e.g. two chained segments across a conflict zone that one segment cannot clear
        comfortably from a standstill). Without comfort limits, any plan (the paper's rule)."""
        if self.config.comfort is None:
            return True
        edges = [graph.edge(*args) for name, args in result.plan if name in self._stream_of_action]
        return all(e.discomfort <= 0.0 for e in edges) and float(edges[-1].samples["v"][-1]) > STOPPED_SPEED

    def _to_plan(self, graph: ConfGraph, result, level: int, stats: CycleStats) -> Plan:
        moves = [(name, args) for name, args in result.plan if name in self._stream_of_action]
        actions = [Action(name, *args) for name, args in moves]
        edges = [graph.edge(*args) for _, args in moves]
        dt = self.config.sampling.dt
        parts, t_offset = [], 0.0
        for k, e in enumerate(edges):
            n = len(e.samples["t"]) if k == len(edges) - 1 else int(round(e.T / dt))
            parts.append({key: (e.samples[key][:n] if key != "t" else e.samples["t"][:n] + t_offset)
                          for key in ("t", *TRAJECTORY_FIELDS)})
            t_offset += e.T
        stitched = {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
        diagnostics = stats.diagnostics(level, fallback=False, cost=result.cost, maneuvers=[e.stream for e in edges])
        diagnostics["discomfort"] = max(e.discomfort for e in edges)
        self._last_stream = edges[0].stream
        return Plan(actions, PlannedTrajectory(**stitched), self._stream_of_action[moves[0][0]].decision, diagnostics)

    def _fallback(self, view: WorldView, scene: Scene, level: int, stats: CycleStats,
                  pred: Prediction | None = None) -> Plan:
        """Jerk-limited braking to a stop (cap ``emergency_decel``, jerk ``fallback_jerk``) while steering back
        to the nearest lane centre; the same stop at the grid's step jerk, or (where braking would stop inside
        the conflict zone) going on through the zone, where ``pred`` (the cycle's prediction, its reservation
        rows included) sees their first collision later (see ``_fallback.py``). Starts from the ego's state along
        the route (``WorldView`` refuses non-finite states, a reversing ego and a heading against the route,
        so ``ds`` is finite and, but for rounding, >= 0)."""
        cfg = self.config
        st = scene.start
        t = cfg.sampling.times().astype(np.float64)
        limits = FallbackLimits.of(cfg)
        candidates = fallback_candidates(t, st, scene.lanes, limits, scene.conflict, scene.ego_half_length,
                                         _curve_speed(view.lanes.path, scene.conflict, limits.lat_acc))
        carts = [to_cartesian(view.lanes.path, c.frenet) for c in candidates]
        firsts = [[len(t)] * len(candidates)] * 2          # first collision steps, with and without margins
        if len(candidates) > 1 and pred is not None and pred.num_obstacles:
            # The reservation rows count: a gentle stop that ends inside a reserved zone is the collision the
            # reservation exists to prevent (fast left-turn starts ran into the turning oncoming car that way).
            # A follower's collisions count only against motions that leave the ego's lane (followers_yield).
            xy, yaw = prediction_window(pred, 0, len(t))
            bare = (0.5 * cfg.collision.ego_length, 0.5 * cfg.collision.ego_width)
            half = (bare[0] + cfg.collision.margin_lon, bare[1] + cfg.collision.margin_lat)
            followers = scene.follower_rows(pred.num_obstacles) if cfg.followers_yield \
                else np.zeros(pred.num_obstacles, bool)
            lane_l = scene.lanes[scene.current]
            counted = [~followers if np.all(np.abs(np.asarray(c.frenet.l) - lane_l) < HEADWAY_LANE_HALF)
                       else np.ones_like(followers) for c in candidates]
            length, width = np.asarray(pred.length), np.asarray(pred.width)
            firsts = [[first_collision(np.stack([c.x, c.y], -1), np.asarray(c.yaw), h, xy[k], yaw[k], length[k],
                                       width[k]) for c, k in zip(carts, counted)]
                      for h in (half, bare)]
        # A motion faster through a bend than the car can take it is lost from there on, as if it collided.
        overdriven = [first_overdriven(np.asarray(c.v), np.asarray(c.kappa), limits.bend_acc) for c in carts]
        firsts = [with_overdriven(f, overdriven, len(t)) for f in firsts]
        choice = choose_candidate([c.name for c in candidates], firsts[0], len(t), firsts[1])
        fr, cart = candidates[choice].frenet, carts[choice]
        arrays = {k: np.asarray(getattr(cart, k)) for k in ("x", "y", "yaw", "v", "a", "kappa")}
        traj = PlannedTrajectory(t=t, **arrays, s=np.asarray(fr.s), ds=np.asarray(fr.ds), dds=np.asarray(fr.dds),
                                 l=np.asarray(fr.l), dl=np.asarray(fr.dl), ddl=np.asarray(fr.ddl))
        _require_finite(traj, st)
        log.info("no plan up to level %d at t=%.2f: fallback (%s)", level, view.time, candidates[choice].name)
        diagnostics = stats.diagnostics(level, fallback=True, cost=np.inf, maneuvers=[])
        diagnostics["fallback_motion"] = candidates[choice].name
        return Plan([], traj, Decision.FALLBACK, diagnostics)


def _followers_yield(out: LevelResult, scene: Scene, lane_l: list[float], none: int) -> tuple[LevelResult, np.ndarray]:
    """``out`` with the followers' (``Scene.followers``) collisions removed (``first`` = ``none``, the window's
    length) from every candidate that keeps to the ego's lane from a start in it (``lane_l``: each start's lane
    centre), and ``[B·N]`` whether a follower was predicted to hit such a candidate. Only the ego's present lane
    counts: a candidate that changes lanes, or starts in another lane, still has to keep clear of them."""
    if not scene.followers.any():
        return out, np.zeros(len(out.cost), bool)
    per_start = len(out.cost) // len(lane_l)
    ego_lane = np.repeat(np.abs(np.asarray(lane_l) - scene.lanes[scene.current]) < 0.5, per_start)
    rows = scene.follower_rows(out.first.shape[1])
    ignore = (ego_lane & out.in_lane)[:, None] & rows[None, :]
    hit = np.asarray((ignore & (out.first < none)).any(axis=1))
    return dataclasses.replace(out, first=np.where(ignore, none, out.first)), hit


def _goal_lane_moves(out: LevelResult, scene: Scene, start_l: list[float],
                     enabled: bool) -> tuple[np.ndarray, np.ndarray]:
    """``[B·N]`` twice: whether a candidate that starts off the route lane (``start_l``: each start's offset,
    m) near the goal region (``Scene.near_goal``) stays off it, and whether it enters it close to the region
    (``Scene.goal_close``; by its grid's end offset ``LevelResult.l_end``); all False unless ``enabled``
    (``PlannerConfig.goal_lane_cost`` > 0)."""
    per_start = len(out.cost) // len(start_l)
    off_lane = np.repeat([lane_of(l, scene.lanes) != "init" for l in start_l], per_start)
    off_start = (scene.near_goal and enabled) & off_lane
    off_end = np.abs(np.asarray(out.l_end) - scene.lanes["init"]) > HEADWAY_LANE_HALF
    return off_start & off_end, off_start & ~off_end & scene.goal_close


#: m/s²: the decelerations ``_needed_decel`` chooses from (0.05 m/s² apart)
_DECEL_STEPS = np.arange(0.05, 30.0, 0.05)


def _needed_decel(speed: np.ndarray, acc: np.ndarray, gap: np.ndarray, jerk: float) -> np.ndarray:
    """``[B]`` the least deceleration (m/s², on a 0.05 grid, at most 30) whose ``stopping_distance`` from each
    start's speed and acceleration, ramped at ``jerk``, fits its ``gap`` (m; a gap ≤ 0 needs the most)."""
    distance = stopping_distance(speed[:, None], acc[:, None], jerk, _DECEL_STEPS[None, :], xp=np)
    fits = distance <= np.maximum(gap, 1e-3)[:, None]
    return np.where(fits.any(axis=1), _DECEL_STEPS[np.argmax(fits, axis=1)], _DECEL_STEPS[-1])


def _curve_speed(route, zone: tuple[float, float] | None, lat_acc: float) -> float:
    """The speed (m/s) at which the sharpest bend of ``route`` inside ``zone`` (s_start, s_end) reaches the
    lateral acceleration ``lat_acc`` (m/s²); inf where there is no zone or it is straight."""
    if zone is None:
        return np.inf
    inside = (np.asarray(route.s) >= zone[0]) & (np.asarray(route.s) <= zone[1])
    kappa = float(np.abs(np.asarray(route.kappa)[inside]).max()) if inside.any() else 0.0
    return float(np.sqrt(lat_acc / kappa)) if kappa > 1e-6 else np.inf


def _require_finite(traj: PlannedTrajectory, start: FrenetState) -> None:
    """A planner never returns a non-finite trajectory: refuse (naming the Frenet start) instead."""
    fields = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds")
    bad = [k for k in fields if not np.isfinite(getattr(traj, k)).all()]
    if bad:
        raise ValueError(f"fallback trajectory is not finite in {bad} (Frenet start s={float(start.s)}, "
                         f"ds={float(start.ds)}, l={float(start.l)}): the WorldView bypassed validation")


def _flag_route_end(plan: Plan, route) -> Plan:
    """Add ``beyond_route_end`` (the trajectory's s passes the route's last point) and ``route_remaining``
    (m from the plan's start to the route's end) to ``plan.diagnostics``."""
    route_end = float(route.s[-1])
    s = np.asarray(plan.trajectory.s, dtype=np.float64)
    plan.diagnostics["beyond_route_end"] = bool(len(s) and np.nanmax(s) > route_end)
    plan.diagnostics["route_remaining"] = route_end - float(s[0]) if len(s) else float("nan")
    return plan

