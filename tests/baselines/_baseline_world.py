"""Small hand-built worlds for the baseline tests: a straight two-lane road and its views."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from commonroad.common.util import Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork
from commonroad.scenario.scenario import Scenario
from commonroad.scenario.state import CustomState

from ffjax.interface import WorldView
from ffjax.predict import Prediction
from ffjax.world import CartesianState, lane_geometry

LANE_WIDTH = 3.5
SET_167 = "V_0.0_20.0_Vstep_4.0_SA_-1.066_1.066_SAstep_0.18_T_0.5_Model_BMW_320i.xml"
SET_524 = "V_0.0_20.0_Vstep_2.0_SA_-1.066_1.066_SAstep_0.18_T_0.5_Model_BMW_320i.xml"
SET_207 = "V_0.0_20.0_Vstep_1.0_SA_-1.066_1.066_SAstep_2.13_T_0.5_Model_BMW320i.xml"


def primitive_file(shared_dir: Path, name: str) -> Path:
    return shared_dir / "motion_primitives" / name


def straight_road(length: float = 300.0) -> Scenario:
    """Two parallel lanes along +x: lane 1 centred on y = 0, lane 2 (its left neighbour) on y = 3.5."""
    x = np.linspace(0.0, length, 61)
    lanes = []
    for lid, yc in ((1, 0.0), (2, LANE_WIDTH)):
        c = np.stack([x, np.full_like(x, yc)], axis=1)
        links = dict(adjacent_left=2, adjacent_left_same_direction=True) if lid == 1 else \
            dict(adjacent_right=1, adjacent_right_same_direction=True)
        lanes.append(Lanelet(c + [0, LANE_WIDTH / 2], c, c - [0, LANE_WIDTH / 2], lid, **links))
    scenario = Scenario(0.1)
    scenario.add_objects(LaneletNetwork.create_from_lanelet_list(lanes))
    return scenario


def goal_ahead(x_centre: float, *, length: float = 20.0, width: float = 2 * LANE_WIDTH, y_centre: float = 1.75,
               steps: int = 300) -> GoalRegion:
    state = CustomState(position=Rectangle(length, width, np.array([x_centre, y_centre]), 0.0),
                        time_step=Interval(0, steps))
    return GoalRegion([state])


def view_on(scenario: Scenario, goal: GoalRegion, *, x: float = 10.0, y: float = 0.0, v: float = 8.0,
            time: float = 0.0) -> WorldView:
    lanes = lane_geometry(scenario.lanelet_network, [1])
    return WorldView(time=time, ego=CartesianState(x, y, 0.0, v), lanes=lanes, goal=goal, scenario=scenario)


def static_obstacle(x: float, y: float, *, horizon: float = 8.0, length: float = 4.5, width: float = 1.8,
                    dt: float = 0.1) -> Prediction:
    t = np.arange(0.0, horizon + 1e-9, dt)
    s = len(t)
    return Prediction(t, np.tile([x, y], (1, 1, s, 1)), np.zeros((1, 1, s)), np.ones((1, 1)),
                      np.array([length]), np.array([width]), np.array([1]))


def moving_obstacles(rng: np.random.Generator, *, num: int = 3, modes: int = 2, horizon: float = 6.0,
                     dt: float = 0.1) -> Prediction:
    """``num`` obstacles on the road ahead, ``modes`` constant-velocity modes each (random speeds/offsets)."""
    t = np.arange(0.0, horizon + 1e-9, dt)
    x0 = rng.uniform(25.0, 70.0, size=(num, 1, 1))
    y0 = rng.choice([0.0, LANE_WIDTH], size=(num, 1, 1)) + rng.uniform(-0.3, 0.3, size=(num, modes, 1))
    vx = rng.uniform(0.0, 8.0, size=(num, modes, 1))
    vy = rng.uniform(-0.3, 0.3, size=(num, modes, 1))
    xy = np.stack([x0 + vx * t, y0 + vy * t], axis=-1)
    yaw = np.broadcast_to(np.arctan2(vy, np.maximum(vx, 1e-3)), (num, modes, len(t)))
    prob = rng.dirichlet(np.ones(modes), size=num)
    return Prediction(t, xy, yaw, prob, np.full(num, 4.5), np.full(num, 1.8), np.arange(num))
