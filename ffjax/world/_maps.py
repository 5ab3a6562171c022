"""Built-in default maps, so the package runs without any downloaded data.

Both are built from commonroad-io objects in the coordinate frames of the
paper's real maps, so the paper's start positions apply unchanged:

* ``builtin_intersection``: an unsignalized three-way intersection shaped like
  DEU_Nuremberg-39 (lanelet ids reused): a two-way approach from the south
  (ego lane 475 northbound), a left turn to the west (1802 -> 459), straight on
  to the north (1803 -> 472), and a one-way lane from the east (457) whose
  left turn runs south (1778 -> 476). Turn arcs have radius ``TURN_RADIUS``.
* ``builtin_highway``: a four-lane one-way segment shaped like USA_US101-22:
  heading -0.7305 rad at the ego start [22.041, -18.688], a gentle right-hand
  curve of radius ``HIGHWAY_RADIUS``, 3.6 m lanes, lanelets of ~115 m. The ego
  lane (ids 2xx) has one lane on its right (1xx) and two on its left (3xx, 4xx).
"""
from __future__ import annotations

import numpy as np
from commonroad.common.util import Interval
from commonroad.geometry.shape import Rectangle
from commonroad.planning.goal import GoalRegion
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.scenario.intersection import Intersection, IntersectionIncomingElement
from commonroad.scenario.lanelet import Lanelet, LaneletNetwork, LaneletType
from commonroad.scenario.scenario import Scenario, ScenarioID
from commonroad.scenario.state import CustomState, InitialState

from ._io import LoadedScenario

__all__ = ["builtin_intersection", "builtin_highway", "TURN_RADIUS", "HIGHWAY_RADIUS",
           "LANE_WIDTH_INTERSECTION", "LANE_WIDTH_HIGHWAY", "INTERSECTION_START", "HIGHWAY_START"]

TURN_RADIUS = 9.0            # m, both left-turn arcs of the built-in intersection
HIGHWAY_RADIUS = 2000.0      # m, gentle right-hand curve of the built-in highway
LANE_WIDTH_INTERSECTION = 3.5
LANE_WIDTH_HIGHWAY = 3.6
INTERSECTION_START = (360.51, -30.79, np.pi / 2)   # x, y, yaw of the paper's ego start
HIGHWAY_START = (22.041, -18.688, -0.7305)


def _line(p0, p1, step: float = 2.0) -> np.ndarray:
    n = max(int(np.ceil(np.linalg.norm(np.subtract(p1, p0)) / step)), 1) + 1
    return np.linspace(p0, p1, n)


def _arc(centre, radius: float, a0: float, a1: float, step: float = 1.0) -> np.ndarray:
    n = max(int(np.ceil(abs(a1 - a0) * radius / step)), 2) + 1
    ang = np.linspace(a0, a1, n)
    return np.stack([centre[0] + radius * np.cos(ang), centre[1] + radius * np.sin(ang)], axis=1)


def _bounds(centre: np.ndarray, width: float) -> tuple[np.ndarray, np.ndarray]:
    d = np.gradient(centre, axis=0)
    normal = np.stack([-d[:, 1], d[:, 0]], axis=1) / np.linalg.norm(d, axis=1, keepdims=True)
    return centre + 0.5 * width * normal, centre - 0.5 * width * normal


def _lanelet(lanelet_id: int, centre: np.ndarray, width: float, *, part: slice = slice(None),
             kind: LaneletType = LaneletType.URBAN, **links) -> Lanelet:
    """A lanelet on ``centre[part]``; bounds come from the whole centre line so that consecutive
    parts share their joint vertices exactly (no gaps for the road boundary)."""
    left, right = _bounds(centre, width)
    return Lanelet(left[part], centre[part], right[part], lanelet_id, lanelet_type={kind}, **links)


def _initial_state(x: float, y: float, yaw: float, v: float) -> InitialState:
    return InitialState(position=np.array([x, y]), orientation=yaw, velocity=v, acceleration=0.0,
                        yaw_rate=0.0, slip_angle=0.0, time_step=0)


def _goal(centre, length: float, width: float, yaw: float, lanelets: list[int], steps: int = 300) -> GoalRegion:
    state = CustomState(position=Rectangle(length, width, np.asarray(centre, float), yaw), time_step=Interval(0, steps))
    return GoalRegion([state], lanelets_of_goal_position={0: lanelets})


def builtin_intersection() -> LoadedScenario:
    """The built-in intersection with two planning problems: 1 = left turn (west), 2 = straight (north)."""
    w, r = LANE_WIDTH_INTERSECTION, TURN_RADIUS
    xn, xs, yw = 360.75, 357.25, -5.75          # northbound / southbound lane centres, westbound lane centre
    y_entry = yw - r                            # south edge of the intersection (-14.75)
    y_exit = yw + 0.5 * w                       # north edge (-4.0)
    x_east = xs + r                             # east edge where the oncoming lane's turn starts
    lanes = [
        _lanelet(475, _line((xn, -90.0), (xn, y_entry)), w, successor=[1802, 1803], adjacent_left=476,
                 adjacent_left_same_direction=False),
        _lanelet(476, _line((xs, y_entry), (xs, -90.0)), w, predecessor=[1778, 1801], adjacent_left=475,
                 adjacent_left_same_direction=False),
        _lanelet(1803, _line((xn, y_entry), (xn, y_exit), 1.0), w, predecessor=[475], successor=[472]),
        _lanelet(1802, _arc((xn - r, y_entry), r, 0.0, np.pi / 2), w, predecessor=[475], successor=[459]),
        _lanelet(472, _line((xn, y_exit), (xn, 60.0)), w, predecessor=[1803], adjacent_left=473,
                 adjacent_left_same_direction=False),
        _lanelet(473, _line((xs, 60.0), (xs, y_exit)), w, successor=[1801], adjacent_left=472,
                 adjacent_left_same_direction=False),
        _lanelet(1801, _line((xs, y_exit), (xs, y_entry), 1.0), w, predecessor=[473], successor=[476]),
        _lanelet(459, _line((xn - r, yw), (290.0, yw)), w, predecessor=[1802, 1780]),
        _lanelet(457, _line((440.0, yw), (x_east, yw)), w, successor=[1778, 1780]),
        _lanelet(1780, _line((x_east, yw), (xn - r, yw), 1.0), w, predecessor=[457], successor=[459]),
        _lanelet(1778, _arc((x_east, y_entry), r, np.pi / 2, np.pi), w, predecessor=[457], successor=[476]),
    ]
    network = LaneletNetwork.create_from_lanelet_list(lanes)
    network.add_intersection(Intersection(2599, [
        IntersectionIncomingElement(1, {475}, set(), {1803}, {1802}),
        IntersectionIncomingElement(2, {457}, set(), {1780}, {1778}),
        IntersectionIncomingElement(3, {473}, set(), {1801}, set()),
    ]))
    scenario = Scenario(0.1, ScenarioID(country_id="ZAM", map_name="FFJaxIntersection", map_id=1))
    scenario.add_objects(network)
    x0, y0, yaw0 = INTERSECTION_START
    problems = PlanningProblemSet([
        PlanningProblem(1, _initial_state(x0, y0, yaw0, 8.0), _goal((325.0, yw), 20.0, w, np.pi, [459])),
        PlanningProblem(2, _initial_state(x0, y0, yaw0, 8.0), _goal((xn, 30.0), 20.0, w, np.pi / 2, [472])),
    ])
    return LoadedScenario(scenario, problems, "builtin:intersection")


def _highway_centre(offset: float) -> np.ndarray:
    """Centre line of the lane ``offset`` m to the left of the ego lane, from 60 m behind the start to 400 m ahead."""
    x0, y0, h0 = HIGHWAY_START
    s = np.arange(-60.0, 400.0 + 1e-9, 2.0)
    heading = h0 - s / HIGHWAY_RADIUS                     # right-hand curve
    # Exact circle of radius R through the start with heading h0 (curving right); offset along the left normal.
    cx = x0 + HIGHWAY_RADIUS * (np.sin(h0) - np.sin(heading))
    cy = y0 + HIGHWAY_RADIUS * (np.cos(heading) - np.cos(h0))
    nx, ny = -np.sin(heading), np.cos(heading)
    return np.stack([cx + offset * nx, cy + offset * ny], axis=1)


def builtin_highway() -> LoadedScenario:
    """The built-in highway with one planning problem (id 1): overtake and reach the region 300 m ahead."""
    w = LANE_WIDTH_HIGHWAY
    lane_offsets = {1: -w, 2: 0.0, 3: w, 4: 2 * w}       # lane index -> lateral offset; 2 = ego lane
    bounds = [0, 58, 116, 174, 231]                       # vertex indices of the four lanelets per lane
    lanes = []
    for k, offset in lane_offsets.items():
        centre = _highway_centre(offset)
        for j in range(4):
            lid = 100 * k + j
            links: dict[str, object] = dict(predecessor=[lid - 1] if j else [], successor=[lid + 1] if j < 3 else [])
            if k + 1 in lane_offsets:
                links.update(adjacent_left=lid + 100, adjacent_left_same_direction=True)
            if k - 1 in lane_offsets:
                links.update(adjacent_right=lid - 100, adjacent_right_same_direction=True)
            lanes.append(_lanelet(lid, centre, w, part=slice(bounds[j], bounds[j + 1] + 1), kind=LaneletType.HIGHWAY,
                                  **links))
    network = LaneletNetwork.create_from_lanelet_list(lanes)
    scenario = Scenario(0.1, ScenarioID(country_id="ZAM", map_name="FFJaxHighway", map_id=1))
    scenario.add_objects(network)
    x0, y0, yaw0 = HIGHWAY_START
    goal_centre = _highway_centre(0.5 * w)[180]           # 300 m ahead, between ego and left lane
    goal_yaw = yaw0 - 300.0 / HIGHWAY_RADIUS
    problem = PlanningProblem(1, _initial_state(x0, y0, yaw0, 13.0),
                              _goal(goal_centre, 30.0, 4 * w, goal_yaw, [202, 203, 302, 303]))
    return LoadedScenario(scenario, PlanningProblemSet([problem]), "builtin:highway")
