"""CommonRoad's reactive planner (``commonroad_rp``, the ``peers`` extra) behind the project's ``Planner``
protocol: the peer ffjax is compared against on CommonRoad scenarios, driven by the same runner
(``ffjax.sim.run_scenario``) and judged by the same code.

Per episode (the first ``warmup`` or ``plan`` of a new route): a ``ReactivePlanner`` with the package's own
defaults (``ReactivePlannerConfiguration()``: 0.1 s steps, 6 s horizon, sampling levels 1-3 tried in turn)
except single-process sampling (``debug.multiproc = False``: its fork per cycle is slower on small machines)
and quiet logging; its configuration's scenario holds only the lanelet network (the planner never sees the
recorded future), from which it builds the road-boundary obstacle once. Its reference path is the route lane
``view.lanes.path`` the ffjax planner follows (the goal lane, starting beside the start lane where the route
needs a lane change: the planner's lateral samples, d in [-3, 3] m, bring it over), extended straight by
``EXTEND_BEHIND`` m before its start (or before the ego, where the ego starts behind the lane: a route with
two lane changes) and ``EXTEND_AHEAD`` m past its end, because the planner raises when a sample or the ego
leaves the curvilinear domain (the route's own end lies 150 m past the goal lanelet).

Per cycle: the prediction's most probable mode of each obstacle becomes a time-variant box (the planner's
time steps 1..N, as the planner builds them from a CommonRoad ``TrajectoryPrediction``) in a fresh
collision checker with the road boundary; the ego's footprint-centre state goes in shifted to the rear axle
(the planner's reference point), with the desired speed of the view (the runner's ``v_desired``: goal,
speed limit or traffic, never the initial speed, also at rest); ``plan()`` runs and its rear-axle
trajectory comes back as the footprint centre's. When the planner finds no trajectory, or raises (a start
outside the curvilinear domain, a negative curvilinear speed), the plan is the package's braking fallback
(``Decision.FALLBACK``), with the reason in the diagnostics.
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from ffjax.interface import Action, Decision, Plan, PlannedTrajectory, PlannerTiming, WorldView
from ffjax.predict import Prediction
from ffjax.world import project

from ._plans import braking_trajectory, frenet_fields, label_decision

__all__ = ["REACTIVE_TIMING", "ReactiveConfig", "ReactivePeer", "import_reactive_planner"]

#: Re-planning every 0.2 s as ffjax does; the prediction on the reactive planner's own 0.1 s grid over its
#: 6 s horizon (61 points from t = 0).
REACTIVE_TIMING = PlannerTiming(cycle_dt=0.2, prediction_dt=0.1, prediction_steps=61)
EXTEND_AHEAD = 200.0        # m of straight reference path past the route's end
EXTEND_BEHIND = 30.0        # m before its start
STANDSTILL = 0.01           # m/s handed to set_desired_velocity for a start at rest (see plan)
PEERS_HINT = "pip install 'ffjax[peers]' (commonroad-reactive-planner==2025.1)"


def import_reactive_planner():
    """The ``commonroad_rp`` module, or an ``ImportError`` naming the ``peers`` extra."""
    try:
        import commonroad_rp.reactive_planner as module  # noqa: PLC0415  # pyright: ignore[reportMissingImports]
    except ImportError as exc:
        raise ImportError(f"the reactive-planner peer needs the peers extra: {PEERS_HINT}") from exc
    return module


@dataclass(frozen=True)
class ReactiveConfig:
    """Configuration of :class:`ReactivePeer` (the reactive planner's own settings are its package defaults).

    Attributes:
        sampling_levels: the planner's ``num_sampling_levels`` (``plan()`` tries levels 1 .. this - 1).
        horizon_steps: its ``time_steps_computation`` (0.1 s each; must fit ``REACTIVE_TIMING``).
        fallback_decel: braking of the fallback trajectory, m/s²; fallback_horizon: its duration, s.
        decision_horizon: part of the plan the decision label looks at, s.
    """

    sampling_levels: int = 4
    horizon_steps: int = 60
    fallback_decel: float = 8.0
    fallback_horizon: float = 5.0
    decision_horizon: float = 5.0

    def __post_init__(self):
        if self.sampling_levels < 2 or not 1 <= self.horizon_steps < REACTIVE_TIMING.prediction_steps:
            raise ValueError(f"ReactiveConfig: sampling_levels must be >= 2 and horizon_steps in [1, "
                             f"{REACTIVE_TIMING.prediction_steps - 1}], got {self.sampling_levels}, "
                             f"{self.horizon_steps}")
        if self.fallback_decel <= 0 or self.fallback_horizon <= 0:
            raise ValueError("ReactiveConfig: fallback_decel and fallback_horizon must be positive")


def _reference(path, behind: float = EXTEND_BEHIND) -> np.ndarray:
    """``[P,2]`` points of the route lane path about 1 m apart, extended straight by ``behind`` m before its
    start and ``EXTEND_AHEAD`` m past its end."""
    step = max(int(round(1.0 / max(float(path.s[1] - path.s[0]), 1e-3))), 1) if len(path.s) > 1 else 1
    xy = np.stack([path.x, path.y], 1)[::step]
    if len(path.s) > 1 and (len(path.s) - 1) % step:
        xy = np.concatenate([xy, [[path.x[-1], path.y[-1]]]])
    ahead = np.arange(1.0, EXTEND_AHEAD + 1.0)[:, None] * [math.cos(path.theta[-1]), math.sin(path.theta[-1])]
    back = np.arange(math.ceil(behind), 0.0, -1.0)[:, None] * [math.cos(path.theta[0]), math.sin(path.theta[0])]
    return np.concatenate([xy[0] - back, xy, xy[-1] + ahead])


class ReactivePeer:
    """``commonroad_rp.ReactivePlanner`` as a ``Planner`` (see the module docstring); one per process, reset
    between episodes (a new route also starts a new reactive planner)."""

    def __init__(self, config: ReactiveConfig = ReactiveConfig()):
        import_reactive_planner()
        self.config = config
        self._rp = None
        self._route = None          # the view.lanes.path the current reactive planner was built for
        self._boundary = None       # its road-boundary collision object
        self._low_speed = 0.0       # m/s: below it the reactive planner samples laterally over arclength

    @property
    def timing(self) -> PlannerTiming:
        return REACTIVE_TIMING

    def reset(self) -> None:
        """Forget the episode's reactive planner (the next cycle builds a new one)."""
        self._rp = self._route = self._boundary = None

    def warmup(self, view: WorldView, prediction: Prediction | None, *, max_obstacles: int | None = None) -> None:
        """Build the episode's reactive planner: reference path, road boundary (not counted in cycle times)."""
        self._setup(view)

    def _setup(self, view: WorldView):
        if self._rp is not None and self._route is view.lanes.path:
            return self._rp
        rp = import_reactive_planner()
        from commonroad.common.util import Interval  # noqa: PLC0415
        from commonroad.planning.goal import GoalRegion  # noqa: PLC0415
        from commonroad.planning.planning_problem import PlanningProblem  # noqa: PLC0415
        from commonroad.scenario.scenario import Scenario  # noqa: PLC0415
        from commonroad.scenario.state import CustomState, InitialState  # noqa: PLC0415
        from commonroad_dc.boundary.boundary import create_road_boundary_obstacle  # noqa: PLC0415
        from commonroad_rp.utility.config import ReactivePlannerConfiguration  # noqa: PLC0415  # pyright: ignore[reportMissingImports]
        from commonroad_rp.utility.utils_coordinate_system import create_coordinate_system  # noqa: PLC0415  # pyright: ignore[reportMissingImports]

        if view.scenario is None:
            raise ValueError("ReactivePeer: the WorldView has no scenario (the reactive planner needs its lanelet "
                             "network)")
        net = getattr(view.scenario, "scenario", view.scenario).lanelet_network
        config = ReactivePlannerConfiguration()
        config.debug.multiproc = False
        config.debug.logging_level = "ERROR"
        config.sampling.num_sampling_levels = self.config.sampling_levels
        config.planning.time_steps_computation = self.config.horizon_steps
        config.planning.planning_horizon = config.planning.dt * self.config.horizon_steps
        scenario = Scenario(dt=config.planning.dt)
        scenario.add_objects(net)
        ego = view.ego
        init = InitialState(time_step=0, position=np.array([ego.x, ego.y]), orientation=float(ego.yaw),
                            velocity=float(ego.v), acceleration=float(ego.a), yaw_rate=float(ego.v * ego.kappa),
                            slip_angle=0.0)
        goal = view.goal if view.goal is not None else GoalRegion([CustomState(time_step=Interval(0, 10 ** 6))])
        config.update(scenario, PlanningProblem(1, init, goal))
        logging.getLogger("RP_LOGGER").setLevel(logging.ERROR)
        planner = rp.ReactivePlanner(config)
        # A route that needs two lane changes can start well behind the route lane (the ego beside an earlier lane)
        s_ego, _ = project(view.lanes.path, float(view.ego.x), float(view.ego.y))
        behind = EXTEND_BEHIND + max(-float(s_ego), 0.0)
        planner.set_reference_path(coordinate_system=create_coordinate_system(_reference(view.lanes.path, behind)))
        _, self._boundary = create_road_boundary_obstacle(scenario)
        self._rp, self._route = planner, view.lanes.path
        self._low_speed = float(config.planning.low_vel_mode_threshold)
        return planner

    def _collision_checker(self, prediction: Prediction | None):
        """A pycrcc checker: the road boundary and each obstacle's most probable predicted mode as a box per
        planner step 1..N."""
        import commonroad_dc.pycrcc as pycrcc  # noqa: PLC0415

        if self._boundary is None:
            raise RuntimeError("ReactivePeer: no episode set up (plan or warmup builds it)")
        cc = pycrcc.CollisionChecker()
        cc.add_collision_object(self._boundary)
        if prediction is None:
            return cc
        t = np.asarray(prediction.t, float)
        steps = np.arange(1, self.config.horizon_steps + 1) * REACTIVE_TIMING.prediction_dt
        for m in range(prediction.xy.shape[0]):
            k = int(np.argmax(prediction.prob[m]))
            x = np.interp(steps, t, prediction.xy[m, k, :, 0])
            y = np.interp(steps, t, prediction.xy[m, k, :, 1])
            yaw = np.interp(steps, t, np.unwrap(prediction.yaw[m, k]))
            half_l, half_w = 0.5 * float(prediction.length[m]), 0.5 * float(prediction.width[m])
            tvo = pycrcc.TimeVariantCollisionObject(1)
            for i in range(len(steps)):
                tvo.append_obstacle(pycrcc.RectOBB(half_l, half_w, float(yaw[i]), float(x[i]),  # pyright: ignore
                                                   float(y[i])))
            cc.add_collision_object(tvo)
        return cc

    def plan(self, view: WorldView, prediction: Prediction | None) -> Plan:
        """One cycle of the reactive planner from ``view.ego`` against ``prediction`` (module docstring)."""
        from commonroad_rp.state import ReactivePlannerState  # noqa: PLC0415  # pyright: ignore[reportMissingImports]

        planner = self._setup(view)
        vp = planner.vehicle_params
        ego = view.ego
        v = max(float(ego.v), 0.0)
        steer = float(np.clip(math.atan(float(ego.kappa) * vp.wheelbase), -vp.delta_max, vp.delta_max))
        x0 = ReactivePlannerState(time_step=0, position=np.array([ego.x - vp.wb_rear_axle * math.cos(ego.yaw),
                                                                  ego.y - vp.wb_rear_axle * math.sin(ego.yaw)]),
                                  orientation=float(ego.yaw), velocity=v, acceleration=float(ego.a),
                                  steering_angle=steer, yaw_rate=v * math.tan(steer) / vp.wheelbase)
        diag: dict = {"planner": "reactive"}
        try:
            # plan() sets the low-speed mode only after the curvilinear start is computed (in reset): set it first
            # so that the start's lateral derivatives are taken in the mode this cycle samples in.
            planner._low_vel_mode = v < self._low_speed
            # reset() without a checker would rebuild one from the configuration's scenario (road boundary only)
            planner.reset(initial_state_cart=x0, collision_checker=self._collision_checker(prediction))
            # At current_speed == 0 the planner would replace the desired speed by the planning problem's (the
            # goal's velocity interval or the initial speed: 0 for a start at rest, it would never drive off).
            planner.set_desired_velocity(desired_velocity=float(view.v_desired), current_speed=max(v, STANDSTILL))
            result = planner.plan()
        except Exception as err:  # noqa: BLE001 - the peer's own failures end in the fallback, reported
            result = None
            diag["error"] = f"{type(err).__name__}: {err}"[:200]
        diag.update(trajectories=int(planner.total_count_samples),
                    infeasible_kinematics=int(planner.infeasible_count_kinematics),
                    infeasible_collision=int(planner.infeasible_count_collision))
        if result is None:
            cfg = self.config
            traj = braking_trajectory(view, cfg.fallback_decel, cfg.fallback_horizon, REACTIVE_TIMING.prediction_dt)
            diag.update(fallback=True, status="fallback",
                        decision_reason=diag.get("error", "no feasible collision-free trajectory"))
            return Plan([Action("brake", "q0", "q1")], traj, Decision.FALLBACK, diag)
        traj = self._trajectory(view, result[0].state_list, vp)
        diag.update(fallback=False, status="planned")
        decision = label_decision(view, traj, horizon=self.config.decision_horizon, lane_change_offset=None,
                                  stop_speed=0.5, speed_drop=1.0)
        return Plan([Action("reactive", "q0", "q1")], traj, decision, diag)

    @staticmethod
    def _trajectory(view: WorldView, states: list, vp) -> PlannedTrajectory:
        """The planner's rear-axle states as the footprint centre's ``PlannedTrajectory`` (t = 0 is the ego)."""
        dt = REACTIVE_TIMING.prediction_dt
        yaw = np.unwrap([float(st.orientation) for st in states])
        rear = np.array([st.position for st in states], float)
        x = rear[:, 0] + vp.wb_rear_axle * np.cos(yaw)
        y = rear[:, 1] + vp.wb_rear_axle * np.sin(yaw)
        v = np.array([float(st.velocity) for st in states])
        a = np.array([float(getattr(st, "acceleration", 0.0) or 0.0) for st in states])
        kappa = np.tan([float(st.steering_angle) for st in states]) / vp.wheelbase
        ego = view.ego
        x[0], y[0], v[0], a[0], kappa[0] = ego.x, ego.y, max(float(ego.v), 0.0), ego.a, ego.kappa
        yaw = yaw - yaw[0] + float(ego.yaw)
        return PlannedTrajectory(t=dt * np.arange(len(x)), x=x, y=y, yaw=yaw, v=v, a=a, kappa=kappa,
                                 **frenet_fields(view, x, y, dt))
