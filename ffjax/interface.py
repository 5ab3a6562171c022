"""The neutral interface between planners and the simulator: ``WorldView`` -> ``Plan``.

Every planner of the project (FFStreams++ in ``ffjax.planner``, the motion-primitive baseline in
``ffjax.baselines``) implements the ``Planner`` protocol, and the simulator (``ffjax.sim``) and the
experiment library drive them only through it. The planner packages and the simulator import these
types from here, never from each other.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from ffjax._checks import check_heading_along_route, check_world_view
from ffjax.vehicle import EGO_VEHICLE

if TYPE_CHECKING:
    from ffjax.predict import Prediction

__all__ = ["check_heading_along_route", "Decision", "FrontObstacle", "WorldView", "Action", "PlannedTrajectory",
           "Plan", "PlannerTiming",
           "Planner"]


class Decision(str, enum.Enum):
    """The maneuver label of a plan's first action."""

    FOLLOW = "FOLLOW"
    YIELD = "YIELD"
    LEFT_CHANGE = "LEFT_CHANGE"
    RIGHT_CHANGE = "RIGHT_CHANGE"
    OVERTAKE = "OVERTAKE"
    STOP = "STOP"
    FALLBACK = "FALLBACK"     # no plan at any level: strongest feasible braking


@dataclass(frozen=True)
class FrontObstacle:
    """The nearest obstacle ahead in the ego lane: its row in the prediction, gap and speed."""

    index: int            # row m of the Prediction
    gap: float            # bumper-to-bumper arclength gap along the ego lane, m
    speed: float          # m/s along the lane


@dataclass(frozen=True)
class WorldView:
    """One planning cycle's view of the world (built by ``ffjax.sim`` from ``ffjax.world``).

    Attributes:
        time: current time, s (the prediction's t = 0).
        ego: ``ffjax.world.CartesianState`` of the ego footprint centre.
        lanes: ``ffjax.world.LaneGeometry``: reference path of the ego's route/lane and of its
            same-direction neighbours (None where absent).
        ego_length, ego_width: ego footprint, m (default: ``ffjax.vehicle.EGO_VEHICLE``).
        front: the front obstacle in the ego lane, or None.
        distance_to_intersection: arclength from the ego to the intersection entry / stop line, m (inf if none).
        conflict_s: arclength range (start, end) on the ego path where it crosses other traffic, or None.
        goal: the CommonRoad ``GoalRegion`` of the episode (used by the baseline's goal test).
        goal_s: arclength on ``lanes.path`` where the goal region starts (for stream targets).
        goal_l: lateral offset on ``lanes.path`` (m) to aim for in the goal region, or None: the lane's centre.
        goal_deadline: when the goal's time window closes, s (like ``time``; inf: no window). Where driving
            comfortably would reach ``goal_s`` only later, the FFStreams planner drives at its physical
            limits (``PlannerConfig.comfort`` waived for the rest of the episode; ``goal_hurry``).
        v_desired: desired cruise speed, m/s.
        v_limit: the most the planner may raise its cruise speed to, m/s, to keep pace with faster traffic
            closing up from behind (a speed limit or the goal's top speed); None: ``v_desired``.
        scenario: the ``ffjax.world.LoadedScenario`` (for lanelet network / road boundary), may be None.

    Validated on construction (``ffjax._checks.check_world_view``): a finite ego state with v >= -0.01 m/s,
    sizes > 0, finite v_desired >= 0, v_limit None or >= 0 (not NaN), a finite ordered conflict_s.
    """

    time: float
    ego: Any
    lanes: Any
    ego_length: float = EGO_VEHICLE.length
    ego_width: float = EGO_VEHICLE.width
    front: FrontObstacle | None = None
    distance_to_intersection: float = float("inf")
    conflict_s: tuple[float, float] | None = None
    goal: Any = None
    goal_s: float = float("inf")
    goal_l: float | None = None
    goal_deadline: float = float("inf")
    v_desired: float = 13.9
    v_limit: float | None = None
    scenario: Any = None

    def __post_init__(self):
        """Refuse a view no planner can use (``ffjax.world.WorldViewError`` naming the field)."""
        check_world_view(self)


@dataclass(frozen=True)
class Action:
    """One step of a plan: action name (e.g. "keep_speed") from configuration to configuration."""

    name: str
    q_from: str
    q_to: str


@dataclass(frozen=True, eq=False)
class PlannedTrajectory:
    """The stitched trajectory of a plan, all ``[S']`` arrays on the planner's grid (t relative to ``WorldView.time``).

    x, y (m, footprint centre), yaw (rad), v (m/s), a (m/s²), kappa (1/m); Frenet fields relative to
    ``WorldView.lanes.path`` (s, ds, dds, l, dl, ddl; NaN where a planner does not provide them).
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    a: np.ndarray
    kappa: np.ndarray
    s: np.ndarray
    ds: np.ndarray
    dds: np.ndarray
    l: np.ndarray
    dl: np.ndarray
    ddl: np.ndarray

    def __len__(self) -> int:
        return len(self.t)


@dataclass(frozen=True, eq=False)
class Plan:
    """A planner's answer: actions, stitched trajectory, first decision, diagnostics (a flat dict)."""

    actions: list[Action]
    trajectory: PlannedTrajectory
    decision: Decision
    diagnostics: dict = field(default_factory=dict)

    @property
    def is_fallback(self) -> bool:
        return self.decision is Decision.FALLBACK


@dataclass(frozen=True)
class PlannerTiming:
    """How a planner is driven in closed loop.

    Attributes:
        cycle_dt: replanning period, s: the simulator advances the world by this much per cycle.
        prediction_dt: time step of the prediction the planner reads, s.
        prediction_steps: grid points of that prediction, t_k = k·prediction_dt, k < prediction_steps.
    """

    cycle_dt: float
    prediction_dt: float
    prediction_steps: int

    def __post_init__(self):
        if not (self.cycle_dt > 0 and self.prediction_dt > 0 and self.prediction_steps >= 1):
            raise ValueError(f"PlannerTiming: cycle_dt and prediction_dt must be positive and prediction_steps "
                             f">= 1, got {self.cycle_dt}, {self.prediction_dt}, {self.prediction_steps}")


@runtime_checkable
class Planner(Protocol):
    """Anything that turns a world view and a prediction into a plan, cycle after cycle.

    ``timing`` says how often to call ``plan`` and which prediction to hand it; ``warmup`` prepares
    (compiles) for an episode's first view without planning, for predictions of up to ``max_obstacles``
    obstacles (None: the given prediction's count) where the planner's kernels depend on it; ``reset``
    forgets whatever the planner remembers of a previous episode.
    """

    @property
    def timing(self) -> PlannerTiming: ...

    def plan(self, view: WorldView, prediction: Prediction) -> Plan: ...

    def warmup(self, view: WorldView, prediction: Prediction, *, max_obstacles: int | None = None) -> None: ...

    def reset(self) -> None: ...
