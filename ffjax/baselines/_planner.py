"""The closed-loop motion-primitive planner: ``plan(view, prediction) -> Plan``, like FFStreams++.

commonroad-search plans ONE-SHOT: it searches until it reaches the goal (30 s
batch timeout) and executes that plan open loop. The closed loop here keeps
that character (``keep_goal_plan``, default):

* without a goal plan, a full search to the goal (``search.max_expansions``,
  the budget that binds; ``search.time_budget`` is a wall-clock guard only);
* once a goal plan exists it is executed while the ego is on it and its
  remaining states stay collision-free against each new prediction (one
  vectorised check per cycle; the road boundary is static); only when a new
  prediction invalidates it is the goal searched again (from the end of the
  primitive being executed, see ``commit``);
* a full search that misses the goal is retried ``retry_interval`` s later
  (doubling per consecutive miss); the cycles in between search with
  ``cycle_expansions`` and execute their best branch (see ``accept_partial``).

Why (measured on the real maps, CV prediction, seeds >= 1000, never 0-99):
the former loop searched 250 expansions per 0.2 s cycle and executed the
lowest-h branch. With h = distance / v that is always the fastest straight-on
branch (the fastest successor of a primitive has steering 0: the friction
circle forbids steering at full acceleration), so the ego never turned left
(2 / 2 time-outs, 17-25 s wall each). A one-shot pure-tree search from the
start does not reach the goal in 50 000 expansions (47 s) either; with the
lattice pruning of ``_search.py`` it does in ~2000-9800. Now: left turn 14 /
20 (seeds 1003-1012, 1023-1032; the 6 failures are collisions with the car on
the curved cross road, whose constant-velocity prediction swings with the road
and invalidates the plan only ~0.5 s before the conflict), straight 15 / 15,
overtake 15 / 15; median wall per episode 7 s (left turn), 0.3 s (straight),
1.2 s (overtake), two episodes at a time on 2 shared cores (before: 12-30 s).

0.2 s replanning vs 0.5 s primitives (spec section 5). Replanning every 0.2 s
cuts a primitive in the middle, so the ego's speed and steering angle are
generally off the primitive grid at a cycle start. Two mechanisms, both on by
default:

* ``commit``: when the ego is still on the previous plan, the rest of the
  primitive being executed is kept (re-checked against the new prediction and
  the road boundary) and the search starts at its end, exactly on the grid,
  with that primitive's successors (see ``_commit.py``). Nothing is snapped.
* otherwise the start is snapped: the original snaps the speed to the nearest
  automaton speed and resets the steering angle to 0 (``snap="speed"``); the
  default ``snap="speed_steering"`` snaps (v, steering) jointly to the nearest
  initial state of the automaton (steering from the ego's path curvature).
  Position and heading are exact. The original's reset stalls lane changes
  under 0.2 s replanning (tested). The returned trajectory's t = 0 sample is the actual ego state.

No goal within the budget: with ``accept_partial`` (default) the most
promising collision-free branch of at least ``search.partial_depth``
primitives is returned (``diagnostics["status"] == "partial"``); otherwise,
or without such a branch, a braking fallback (``Decision.FALLBACK``).
"""
from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from ffjax.interface import Action, Decision, Plan, PlannedTrajectory, PlannerTiming, WorldView
from ffjax.predict import Prediction
from ffjax.vehicle import bmw320i

from ._checks import GoalTest, ObstacleChecker, boundary_free, road_boundary
from ._commit import PlanMemory, commitment
from ._commit import kept_goal_plan as _kept_goal_plan
from ._commit import stitch as _stitch
from ._generate import PrimitiveGrid, generate_primitives
from ._plans import braking_trajectory, frenet_fields, label_decision
from ._primitives import MotionPrimitives
from ._search import SearchConfig, SearchProblem, SearchResult, search

log = logging.getLogger(__name__)

__all__ = ["BaselineConfig", "MotionPrimitivePlanner"]

#: Closed-loop timing (``MotionPrimitivePlanner.timing``): replanning every 0.2 s (spec section 5) on the
#: prediction FFStreams++ reads with its default configuration, 12 s at 0.2 s, so that both planners see the
#: same futures; the search resamples it to the primitives' 0.1 s, and segments past its end count as free.
TIMING = PlannerTiming(cycle_dt=0.2, prediction_dt=0.2, prediction_steps=61)


@dataclass(frozen=True)
class BaselineConfig:
    """Configuration of :class:`MotionPrimitivePlanner` (override by keyword / ``dataclasses.replace``).

    Attributes:
        primitives: the automaton; None = the paper's set regenerated (``PrimitiveGrid.gsmp()``: 21 speeds x
            17 angles by the rules of the generator that made the paper's 2697 file; 2709 primitives, its 2697
            plus 12 borderline ones, see ``experiments/count_primitives.py``).
        search: algorithm, heuristic and budgets (default GBFS with the original time-to-go heuristic,
            10 000 expansions per full search (the budget that binds), a 30 s wall-clock guard,
            lattice duplicate pruning; see ``SearchConfig``).
        snap: how an off-grid start state maps onto the automaton (see module doc).
        commit: finish the primitive being executed and plan from its end (see module doc).
        keep_goal_plan: execute a found goal plan while the ego is on it and it stays collision-free
            against each new prediction; search (with ``search.max_expansions``) only without one
            (see module doc).
        cycle_expansions: the expansion budget of the cycles within the retry wait after a full
            search that missed the goal (they execute the best branch found).
        retry_interval: s after a missed full search until the next one (doubled per further miss).
        num_modes: prediction modes per obstacle that count (most probable first).
        collision_backend: "numpy" (vectorised separating axes, the fastest for one expansion's ~30
            segments), "batched" (``ffjax.collision``, jitted) or "dc" (drivability checker); all exact.
        use_road_boundary: reject footprints touching the road boundary.
        accept_partial: return the best branch when the goal is not reached within the budget.
        fallback_decel: braking of the fallback trajectory, m/s².
        fallback_horizon: its duration, s.
        decision_horizon: part of the plan the decision label looks at, s.
        lane_change_offset: lateral offset change (m) that labels a lane change; None = half the lane width.
        speed_drop: speed loss (m/s) that labels YIELD; stop_speed: min speed (m/s) that labels STOP.
    """

    primitives: MotionPrimitives | None = None
    search: SearchConfig = field(default_factory=SearchConfig)
    snap: Literal["speed", "speed_steering"] = "speed_steering"
    commit: bool = True
    keep_goal_plan: bool = True
    cycle_expansions: int = 250
    retry_interval: float = 1.0
    num_modes: int = 1
    collision_backend: Literal["numpy", "batched", "dc"] = "numpy"
    use_road_boundary: bool = True
    accept_partial: bool = True
    fallback_decel: float = 8.0
    fallback_horizon: float = 5.0
    decision_horizon: float = 5.0
    lane_change_offset: float | None = None
    speed_drop: float = 1.0
    stop_speed: float = 0.5

    def __post_init__(self):
        if self.snap not in ("speed", "speed_steering"):
            raise ValueError(f"BaselineConfig.snap: unknown {self.snap!r}")
        if self.collision_backend not in ("numpy", "batched", "dc"):
            raise ValueError(f"BaselineConfig.collision_backend: unknown {self.collision_backend!r}")
        if self.num_modes < 1 or self.fallback_decel <= 0 or self.fallback_horizon <= 0:
            raise ValueError("BaselineConfig: num_modes, fallback_decel and fallback_horizon must be positive")


def _snap(primitives: MotionPrimitives, v: float, steer: float, mode: str) -> tuple[float, float, np.ndarray]:
    grid = primitives.initial_grid()                                        # [G,2] (v, steer)
    if mode == "speed":
        grid = grid[np.abs(grid[:, 1]) < 1e-6] if np.any(np.abs(grid[:, 1]) < 1e-6) else grid
        i = int(np.argmin(np.abs(grid[:, 0] - v) + 1e3 * np.abs(grid[:, 1])))
    else:
        v_step = np.diff(np.unique(grid[:, 0])).min(initial=1.0)
        s_step = np.diff(np.unique(grid[:, 1])).min(initial=1.0)
        i = int(np.argmin(((grid[:, 0] - v) / v_step) ** 2 + ((grid[:, 1] - steer) / s_step) ** 2))
    v0, s0 = float(grid[i, 0]), float(grid[i, 1])
    return v0, s0, primitives.starting_with(v0, s0)


def _network_scenario(scenario):
    """The commonroad-io ``Scenario`` of a ``LoadedScenario`` (or the scenario itself), or None."""
    return getattr(scenario, "scenario", scenario)


def _trajectory(view: WorldView, states: tuple, dt: float) -> PlannedTrajectory:
    """Centre states (x, y, yaw, v, steer ``[S']``) as a ``PlannedTrajectory`` whose t = 0 sample is the ego state."""
    x, y, yaw, v = (np.asarray(a, dtype=np.float64).copy() for a in states[:4])
    steer = states[4]
    ego = view.ego
    x[0], y[0], yaw[0], v[0] = ego.x, ego.y, ego.yaw, ego.v
    a = np.append(np.diff(v) / dt, 0.0) if len(v) > 1 else np.zeros(1)
    if len(a) > 1:
        a[-1] = a[-2]
    kappa = np.tan(np.asarray(steer, dtype=np.float64)) / bmw320i().wheelbase
    kappa[0] = getattr(ego, "kappa", kappa[0])
    return PlannedTrajectory(t=np.arange(len(x)) * dt, x=x, y=y, yaw=yaw, v=v, a=a, kappa=kappa,
                             **frenet_fields(view, x, y, dt))


class MotionPrimitivePlanner:
    """commonroad-search's motion-primitive planner behind the project's ``Planner`` protocol.

    With ``config.commit`` the planner remembers its last plan (one ``PlanMemory``); use one
    planner per episode or call :meth:`reset` between episodes (a memory that does not match the
    current ego state is ignored anyway).
    """

    def __init__(self, config: BaselineConfig = BaselineConfig()):
        self.config = config
        self.primitives = config.primitives if config.primitives is not None else \
            generate_primitives(PrimitiveGrid.gsmp())
        self._memory: PlanMemory | None = None
        self._goal_search_failed_at: float | None = None   # time (s) of the last full search that missed the goal
        self._retry_wait = config.retry_interval           # s until the next full search after that miss

    def reset(self) -> None:
        """Forget the previous plan (start of a new episode)."""
        self._memory = None
        self._goal_search_failed_at = None
        self._retry_wait = self.config.retry_interval

    @property
    def timing(self) -> PlannerTiming:
        return TIMING

    def warmup(self, view: WorldView, prediction: Prediction | None, *, max_obstacles: int | None = None) -> None:
        """Nothing to prepare: the primitives are built in ``__init__``. (The batched checker still compiles
        in the first cycle of a process; warming it here would change that cycle's search budget.)"""

    def plan(self, view: WorldView, prediction: Prediction | None) -> Plan:
        """One planning cycle: search from ``view.ego`` to ``view.goal`` against ``prediction``.

        Args:
            view: the world view; needs ``ego`` (footprint centre), ``goal`` (CommonRoad
                ``GoalRegion``); uses ``scenario`` for the road boundary and ``lanes`` for the
                Frenet fields and the decision label.
            prediction: obstacle futures relative to ``view.time`` (None = no obstacles).

        Returns:
            ``Plan`` with the trajectory at dt = 0.1 s (t = 0 is the current state).

        Raises:
            ValueError: no goal in the view, or a prediction of the wrong type.
        """
        t_start = time.perf_counter()
        context = self._context(view, prediction)
        kept = _kept_goal_plan(self._memory, view, context["obstacles"], dt=self.primitives.dt) \
            if self.config.keep_goal_plan else None
        if kept is not None:
            self._memory = kept
            plan = self._plan_of(view, kept, self._kept_diagnostics(kept, context))
            plan.diagnostics["time_total"] = time.perf_counter() - t_start
            return plan
        search_config = self._budget(view)
        committed = self._committed_start(view, context) if self.config.commit else None
        found = None
        if committed is not None:    # a committed start counts only when it finds something usable
            found = self._solve(view, context, committed, search_config)
            if not self._usable(found[0]):
                found = None
        if found is None:            # the second search gets what is left of the cycle's budgets
            left = search_config.time_budget - (time.perf_counter() - t_start)
            found = self._solve(view, context, None,
                                dataclasses.replace(search_config, time_budget=max(left, 1e-3)))
        result, problem, prefix, prefix_prim = found
        if search_config.max_expansions > self.config.cycle_expansions:     # a full search: back off on a miss
            missed_before = self._goal_search_failed_at is not None
            self._goal_search_failed_at = None if result.reached_goal else view.time
            self._retry_wait = 2.0 * self._retry_wait if missed_before and not result.reached_goal \
                else self.config.retry_interval
        diag = self._diagnostics(result, problem)
        diag["committed_steps"] = prefix.shape[1] - 1 if prefix is not None else 0
        diag["committed"] = prefix is not None
        if not self._usable(result):
            self._memory = None
            log.debug("t=%.1f s: no plan (%s after %d expansions), braking", view.time, result.status,
                      result.expansions)
            plan = self.fallback(view, diag)
        else:
            states, prims, ends = _stitch(result, prefix, prefix_prim)
            self._memory = PlanMemory(view.time, *states, boundary=ends, prims=prims, goal=result.reached_goal)
            diag["status"] = "goal" if result.reached_goal else "partial"
            plan = self._plan_of(view, self._memory, diag)
        plan.diagnostics["time_total"] = time.perf_counter() - t_start
        return plan

    def _plan_of(self, view: WorldView, memory: PlanMemory, diag: dict) -> Plan:
        states = (memory.x, memory.y, memory.yaw, memory.v, memory.steer)
        traj = _trajectory(view, states, self.primitives.dt)
        actions = [Action(f"primitive_{int(p)}", f"q{i}", f"q{i + 1}") for i, p in enumerate(memory.prims)]
        return Plan(actions, traj, self.decision(view, traj), diag)

    def _budget(self, view: WorldView) -> SearchConfig:
        """The full search budget, except within the retry wait after a full search that missed the goal
        (``retry_interval``, doubled after each further miss): then the cycle budget (``cycle_expansions``),
        whose best branch is executed meanwhile."""
        cfg = self.config
        failed = self._goal_search_failed_at
        if not cfg.keep_goal_plan or failed is None or view.time - failed >= self._retry_wait - 1e-9:
            return cfg.search
        return dataclasses.replace(cfg.search, max_expansions=min(cfg.cycle_expansions, cfg.search.max_expansions))

    def _kept_diagnostics(self, kept: PlanMemory, context: dict) -> dict:
        nan = float("nan")
        return dict(status="goal", fallback=False, partial=False, goal_reached=True, kept=True, expansions=0,
                    generated=0, rejected=0, depth=len(kept.prims), time_search=0.0, dt=self.primitives.dt,
                    num_primitives=len(self.primitives), algorithm=self.config.search.algorithm, snapped_v=nan,
                    snapped_steer=nan, start_step=context["step"], committed_steps=0, committed=False)

    def _usable(self, result: SearchResult) -> bool:
        return result.reached_goal or (self.config.accept_partial and len(result.primitives) > 0)

    def _context(self, view: WorldView, prediction) -> dict:
        """What every search of this cycle shares: goal test, obstacle and boundary checks, time step."""
        cfg = self.config
        if prediction is not None and not isinstance(prediction, Prediction):
            raise ValueError(f"prediction: expected ffjax.predict.Prediction or None, got {type(prediction).__name__}")
        scenario = _network_scenario(view.scenario)
        dt = float(getattr(scenario, "dt", 0.1) or 0.1)
        obstacles = None
        if prediction is not None and prediction.num_obstacles:
            obstacles = ObstacleChecker(prediction, ego_length=view.ego_length, ego_width=view.ego_width,
                                        num_modes=cfg.num_modes, backend=cfg.collision_backend,
                                        pad_to=self.primitives.max_successors, dt=self.primitives.dt)
        boundary = road_boundary(scenario) if cfg.use_road_boundary and scenario is not None else None
        goal = GoalTest(view.goal)
        route = getattr(view.lanes, "path", None) if cfg.search.heuristic == "route" else None
        return dict(goal=goal, obstacles=obstacles, boundary=boundary, step=int(round(view.time / dt)),
                    route=route, route_goal_s=goal.entry_arclength(route) if route is not None else None)

    def _committed_start(self, view: WorldView, context: dict):
        """(prefix centre states ``[5,c+1]``, end primitive) when the ego is on the remembered plan inside a
        primitive whose remainder is still collision-free; else None."""
        mem = self._memory
        hit = commitment(mem, view, dt=self.primitives.dt)
        if mem is None or hit is None:
            return None
        i, end, prim = hit
        prefix = np.stack([a[i:end + 1] for a in (mem.x, mem.y, mem.yaw, mem.v, mem.steer)])
        x, y, yaw = prefix[0][None, 1:], prefix[1][None, 1:], prefix[2][None, 1:]
        if end == i:
            return prefix, prim
        if context["obstacles"] is not None and not context["obstacles"].free(x, y, yaw, 1)[0]:
            return None
        if not boundary_free(context["boundary"], x, y, yaw, ego_length=view.ego_length,
                             ego_width=view.ego_width)[0]:
            return None
        return prefix, prim

    def _solve(self, view: WorldView, context: dict, committed, search_config: SearchConfig):
        """Search from the committed primitive end (if given) or from the snapped ego state;
        returns (result, problem, prefix, prefix primitive)."""
        b = bmw320i().rear_to_center
        if committed is None:
            ego = view.ego
            steer = float(np.arctan(getattr(ego, "kappa", 0.0) * bmw320i().wheelbase))
            v0, s0, first = _snap(self.primitives, float(ego.v), steer, self.config.snap)
            x, y, yaw, offset, prefix, prim = ego.x, ego.y, float(ego.yaw), 0, None, -1
        else:
            prefix, prim = committed
            x, y, yaw, v0, s0 = (float(a[-1]) for a in prefix)
            first, offset = self.primitives.successors(prim), prefix.shape[1] - 1
        problem = SearchProblem(self.primitives, (x - b * np.cos(yaw), y - b * np.sin(yaw), yaw, v0, s0), first,
                                context["goal"], start_step=context["step"] + offset,
                                obstacles=context["obstacles"], boundary=context["boundary"],
                                ego_length=view.ego_length, ego_width=view.ego_width, rear_to_center=b,
                                prediction_step=context["step"], route=context["route"],
                                route_goal_s=context["route_goal_s"])
        return search(problem, search_config), problem, prefix, prim

    def _diagnostics(self, result: SearchResult, problem: SearchProblem) -> dict:
        return dict(status=result.status, fallback=False, partial=not result.reached_goal, kept=False,
                    goal_reached=result.reached_goal, expansions=result.expansions, generated=result.generated,
                    rejected=result.stats["rejected"], depth=result.stats["depth"], time_search=result.time,
                    dt=self.primitives.dt, num_primitives=len(self.primitives),
                    algorithm=self.config.search.algorithm, snapped_v=problem.start[3],
                    snapped_steer=problem.start[4], start_step=problem.start_step)

    def decision(self, view: WorldView, traj: PlannedTrajectory) -> Decision:
        """Label a trajectory: lateral offset change -> LEFT/RIGHT_CHANGE, speed drop -> YIELD/STOP, else FOLLOW."""
        cfg = self.config
        return label_decision(view, traj, horizon=cfg.decision_horizon, lane_change_offset=cfg.lane_change_offset,
                              stop_speed=cfg.stop_speed, speed_drop=cfg.speed_drop)

    def fallback(self, view: WorldView, diagnostics: dict | None = None) -> Plan:
        """Brake at ``fallback_decel`` along the current curvature until standstill (``Decision.FALLBACK``)."""
        cfg = self.config
        traj = braking_trajectory(view, cfg.fallback_decel, cfg.fallback_horizon, self.primitives.dt)
        diag = dict(diagnostics or {})
        diag.update(fallback=True, status=diag.get("status", "fallback"), decision_reason="no plan within budget")
        return Plan([Action("brake", "q0", "q1")], traj, Decision.FALLBACK, diag)
