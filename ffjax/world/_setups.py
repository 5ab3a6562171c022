"""The paper's experiment set-ups on the real and the built-in maps.

A ``PaperSetup`` says where the ego starts, how its initial speed is drawn,
which lanelets it should follow, where its goal is, and which obstacles
take part (their lanelet routes and speed profiles). Scenario generators
(``ffjax.sim``) draw the random parts from it with an explicit seed.

Choices the paper leaves open (documented in the README too):
* goals are 20-30 m long rectangles on the target lanelet: the left turn ends
  on the westbound lane 459, going straight on the northbound lane 472, the
  highway goal lies ~170 m (real map) or 300 m (built-in) ahead of the start on
  the ego lane and its left neighbour;
* obstacle speed profiles on the real maps come from the CSVs of
  ``shared/scenarios/obstacle_profiles`` when that folder is given (they are
  the paper's; the front highway obstacle is a slowed copy of recorded 656),
  otherwise from the recorded obstacles; the built-in maps carry parametric
  profiles shaped like those CSVs.

Beyond the paper, ``overtake_wait`` is the overtake set-up with the left-lane car replaced by a faster
neighbour close behind the ego (``WAIT_NEIGHBOUR``): an immediate lane change is unsafe, so the ego has to
follow the slow front car, let the neighbour pass and then overtake; ``waited_for_obstacle2`` measures that.
It is not one of the paper's tables (``SETUP_NAMES``), only of ``ALL_SETUP_NAMES``.
"""
from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from commonroad.planning.goal import GoalRegion

from ._errors import ScenarioError
from ._frenet import project
from ._io import LoadedScenario, load_scenario
from ._lanes import reference_path
from ._maps import HIGHWAY_START, INTERSECTION_START, _goal, builtin_highway, builtin_intersection
from ._obstacles import obstacle_tracks

__all__ = ["SpeedProfile", "ObstacleSpec", "PaperSetup", "paper_setup", "SETUP_NAMES", "VARIANT_SETUP_NAMES",
           "ALL_SETUP_NAMES", "WAITING_SETUP_NAMES", "WAIT_NEIGHBOUR", "NeighbourDraw", "load_profile_csv"]

SETUP_NAMES = ("left_turn", "straight", "overtake")          # the paper's set-ups (its tables, the defaults)
VARIANT_SETUP_NAMES = ("overtake_wait",)                     # our variants of them
ALL_SETUP_NAMES = SETUP_NAMES + VARIANT_SETUP_NAMES
#: The set-ups with a ``waiting_reference`` (their rows carry ``waited_for_obstacle2``; a test checks this).
WAITING_SETUP_NAMES = ("overtake", "overtake_wait")
_HIGHWAY_SETUPS = ("overtake", "overtake_wait")
REAL_FILES = {"intersection": "DEU_Nuremberg-39_5_T-1.xml", "highway": "USA_US101-22_3_T-1.xml"}


@dataclass(frozen=True, eq=False)
class SpeedProfile:
    """Speed and acceleration against time: ``t, v, a`` each ``[T]`` (s, m/s, m/s²)."""

    t: np.ndarray
    v: np.ndarray
    a: np.ndarray

    def speed(self, time):
        return np.interp(time, self.t, self.v)

    def distance(self, time):
        """Distance travelled from t = 0 (trapezoidal integral of v)."""
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (self.v[1:] + self.v[:-1]) * np.diff(self.t))])
        extra = np.maximum(np.asarray(time, float) - self.t[-1], 0.0) * self.v[-1]
        return np.interp(time, self.t, cum) + extra


@dataclass(frozen=True)
class ObstacleSpec:
    """An obstacle of a set-up: lanelet route, speed profile, footprint, and how its start is drawn."""

    name: str
    route: list[int]
    profile: SpeedProfile
    length: float
    width: float
    start_s_range: tuple[float, float]       # arclength on its route where it starts, m (drawn uniformly)
    speed_range: tuple[float, float] | None = None  # if set, the initial speed is drawn and the profile's
    #                                                  speed changes (integrated acceleration) are added to it
    relative_to_ego: bool = False            # start_s_range is relative to the ego's arclength on the route
    speed_relative_to_ego: bool = False      # speed_range is added to the ego's drawn initial speed


@dataclass(frozen=True)
class NeighbourDraw:
    """How the wait-then-overtake set-up draws its left-lane neighbour: its start relative to the ego
    (m along the ego's route, negative = behind; uniform) and how much faster than the ego it starts
    (m/s, uniform), keeping that speed."""

    start_s_range: tuple[float, float]
    faster_by: tuple[float, float]


#: The wait-then-overtake neighbour: 8-15 m behind the ego (its front ~3.6-10.6 m behind the ego's rear), 3-5 m/s
#: faster, so that it reaches the ego within ~1.6-5 s: changing lanes at once is unsafe, waiting ~2-5 s is not.
WAIT_NEIGHBOUR = NeighbourDraw(start_s_range=(-15.0, -8.0), faster_by=(3.0, 5.0))


@dataclass(frozen=True)
class PaperSetup:
    """One of the paper's scenario types on one map.

    Success and metric rules are data here, not checks of ``name``: ``requires_passing`` names the
    obstacle the ego must have passed (its rear ahead of the obstacle's front) for the goal to count as
    success, and the episode's ``overtook`` metric; ``waiting_reference`` names the obstacle whose
    position at the ego's first lane change says whether the ego waited for it (``waited_for_obstacle2``).
    Both are names in ``obstacles`` or None.
    """

    name: str
    map_kind: Literal["builtin", "real"]
    loaded: LoadedScenario
    route: list[int]
    ego_start: tuple[float, float, float]     # x, y, yaw
    speed_range: tuple[float, float]
    goal: GoalRegion
    obstacles: list[ObstacleSpec] = field(default_factory=list)
    time_limit: float = 30.0
    requires_passing: str | None = None
    waiting_reference: str | None = None

    def __post_init__(self):
        names = [o.name for o in self.obstacles]
        for field_name in ("requires_passing", "waiting_reference"):
            value = getattr(self, field_name)
            if value is not None and value not in names:
                raise ValueError(f"PaperSetup({self.name!r}).{field_name}: {value!r} is none of its obstacles {names}")

    def draw_ego_speed(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(*self.speed_range))


def load_profile_csv(path: str | Path) -> SpeedProfile:
    """Read an ``obstacle_profiles`` CSV (``time`` is a 0.1 s step index)."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(path, "profile file does not exist")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    try:
        t = 0.1 * np.array([float(r["time"]) for r in rows])
        v = np.array([float(r["velocity"]) for r in rows])
    except (KeyError, ValueError) as err:
        raise ScenarioError(path, f"bad profile CSV ({err})") from err
    return SpeedProfile(t - t[0], v, np.gradient(v, t))


def _recorded_profile(loaded: LoadedScenario, obstacle_id: int) -> SpeedProfile:
    for tr in obstacle_tracks(loaded.scenario):
        if tr.obstacle_id == obstacle_id:
            return SpeedProfile(tr.t - tr.t[0], tr.v, np.gradient(tr.v, tr.t))
    raise ScenarioError(loaded.source, f"no dynamic obstacle {obstacle_id}")


def _parametric(t_end: float, knots_t, knots_v) -> SpeedProfile:
    t = np.arange(0.0, t_end + 1e-9, 0.1)
    v = np.interp(t, knots_t, knots_v)
    return SpeedProfile(t, v, np.gradient(v, 0.1))


def _goal_on_lanelet(loaded: LoadedScenario, lanelet_id: int, s_mid: float, length: float) -> GoalRegion:
    lanelet = loaded.scenario.lanelet_network.find_lanelet_by_id(lanelet_id)
    c = lanelet.center_vertices
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))])
    s_mid = min(s_mid, cum[-1] - 0.5 * length)
    centre = np.array([np.interp(s_mid, cum, c[:, 0]), np.interp(s_mid, cum, c[:, 1])])
    k = int(np.clip(np.searchsorted(cum, s_mid) - 1, 0, len(c) - 2))
    d = c[k + 1] - c[k]
    width = float(np.linalg.norm(lanelet.left_vertices[k] - lanelet.right_vertices[k]))
    return _goal(centre, length, width, float(np.arctan2(d[1], d[0])), [lanelet_id])


def paper_setup(name: str, *, map_kind: Literal["builtin", "real"] = "builtin",
                scenarios_dir: str | Path | None = None) -> PaperSetup:
    """The set-up ``name`` (``ALL_SETUP_NAMES``: the paper's "left_turn", "straight", "overtake", and
    "overtake_wait") on the built-in or real map.

    ``scenarios_dir`` is the folder holding the real CommonRoad files (and
    ``obstacle_profiles/``); it is required for ``map_kind="real"``.
    """
    if name not in ALL_SETUP_NAMES:
        raise ValueError(f"unknown set-up {name!r}; choose one of {ALL_SETUP_NAMES}")
    if map_kind not in ("builtin", "real"):
        raise ValueError(f"map_kind must be 'builtin' or 'real', got {map_kind!r}")
    kind = "highway" if name in _HIGHWAY_SETUPS else "intersection"
    if map_kind == "real":
        if scenarios_dir is None:
            raise ScenarioError("scenarios_dir", "the real maps need the folder with the CommonRoad scenarios "
                                                 "(e.g. ../shared/scenarios)")
        loaded = load_scenario(Path(scenarios_dir) / REAL_FILES[kind])
        profiles = Path(scenarios_dir) / "obstacle_profiles"
    else:
        loaded = builtin_highway() if kind == "highway" else builtin_intersection()
        profiles = None
    return _intersection(name, map_kind, loaded, profiles) if kind == "intersection" \
        else _highway(name, map_kind, loaded, profiles)


def _intersection(name, map_kind, loaded, profiles) -> PaperSetup:
    if map_kind == "real":
        csv_path = profiles / "data_obstacle_1.csv" if profiles is not None else None
        profile = load_profile_csv(csv_path) if csv_path is not None and csv_path.is_file() \
            else _recorded_profile(loaded, 30605)
    else:   # shaped like data_obstacle_1.csv: ~8.9 m/s, a dip to 7 m/s while turning
        profile = _parametric(30.0, [0, 4, 6, 8, 10, 13, 30], [8.9, 8.9, 7.0, 8.0, 8.9, 8.9, 8.9])
    # A random position on its lane (457), 10-60 m before the lane ends at the intersection, so that it
    # reaches the conflict zone 1-7 s after the start, as the ego does.
    entry = float(np.linalg.norm(np.diff(loaded.scenario.lanelet_network.find_lanelet_by_id(457).center_vertices,
                                         axis=0), axis=1).sum())
    oncoming = ObstacleSpec("oncoming", [457, 1778, 476], profile, 5.0, 2.0,
                            start_s_range=(entry - 60.0, entry - 10.0))
    if name == "left_turn":
        route, goal = [475, 1802, 459], _goal_on_lanelet(loaded, 459, 30.0, 20.0)
    else:
        route, goal = [475, 1803, 472], _goal_on_lanelet(loaded, 472, 25.0, 20.0)
    return PaperSetup(name, map_kind, loaded, route, INTERSECTION_START, (3.5, 11.5), goal, [oncoming],
                      time_limit=25.0)


def _highway(name, map_kind, loaded, profiles) -> PaperSetup:
    if map_kind == "real":
        route, left_route = [20, 19], [52, 22]
        far_routes = [left_route, left_route]

        def load(fname, obstacle_id):
            path = profiles / fname if profiles is not None else None
            return load_profile_csv(path) if path is not None and path.is_file() \
                else _recorded_profile(loaded, obstacle_id)
        front_profile, left_profile = load("data_obstacle_2_highway.csv", 656), load("data_obstacle_3_highway.csv", 689)
        goal = _goal_on_lanelet(loaded, 20, 185.0, 25.0)
        goal = GoalRegion(goal.state_list, lanelets_of_goal_position={0: [20, 52]})
    else:
        route, left_route = [200, 201, 202, 203], [300, 301, 302, 303]
        far_routes = [left_route, left_route]
        front_profile = _parametric(40.0, [0, 10, 20, 30, 40], [3.96, 4.2, 4.7, 4.8, 5.0])
        left_profile = _parametric(40.0, [0, 4, 7, 11, 14, 16, 40], [12.2, 11.3, 10.7, 12.2, 14.7, 16.6, 17.0])
        goal = loaded.planning_problem(1).goal
    x0 = _start_s(loaded, route, HIGHWAY_START)
    if name == "overtake_wait":      # a faster neighbour close behind, at a constant speed (WAIT_NEIGHBOUR)
        left = ObstacleSpec("left_behind", left_route, _parametric(40.0, [0, 40], [0.0, 0.0]), 4.7244, 1.9507,
                            WAIT_NEIGHBOUR.start_s_range, speed_range=WAIT_NEIGHBOUR.faster_by,
                            relative_to_ego=True, speed_relative_to_ego=True)
    else:
        left = ObstacleSpec("left_behind", left_route, left_profile, 4.7244, 1.9507, (-50.0, -25.0),
                            speed_range=(10.0, 14.0), relative_to_ego=True)
    obstacles = [
        ObstacleSpec("front", route, front_profile, 4.1148, 2.5603, (x0 + 35.0, x0 + 35.0)),
        left,
        ObstacleSpec("left_far_1", far_routes[0], _parametric(40.0, [0, 40], [14.0, 14.0]), 4.8, 1.9,
                     (x0 + 150.0, x0 + 150.0)),
        ObstacleSpec("left_far_2", far_routes[1], _parametric(40.0, [0, 40], [15.0, 15.0]), 4.8, 1.9,
                     (x0 + 190.0, x0 + 190.0)),
    ]
    # Success needs the slow front car overtaken; the "waited" metric looks at the car coming from behind.
    return PaperSetup(name, map_kind, loaded, route, HIGHWAY_START, (12.0, 14.0), goal, obstacles,
                      time_limit=40.0, requires_passing="front", waiting_reference="left_behind")


def _start_s(loaded: LoadedScenario, route: list[int], start) -> float:
    path = reference_path(loaded.scenario.lanelet_network, route)
    s, _ = project(path, start[0], start[1])
    return float(s)
