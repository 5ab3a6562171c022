"""ffjax.world: CommonRoad scenarios -> what the planner consumes.

Loading (with clear ``ScenarioError``s; the ``InputError`` family of the cycle's
input checks lives here too), reference paths on a uniform ds,
Cartesian <-> Frenet conversion, neighbour lanes and intersection distances,
obstacle tracks and histories, the built-in default maps and the paper's
experiment set-ups.
"""
from ._errors import HistoryError, HistoryWarning, InputError, PredictionError, ScenarioError, WorldViewError
from ._frenet import CartesianState, FrenetState, project, to_cartesian, to_frenet
from ._io import MAX_COORDINATE, LoadedScenario, load_scenario, write_scenario
from ._lanes import (
    LaneGeometry,
    approach_edges,
    distance_to_intersection,
    intersection_lanelets,
    lane_edges,
    lane_geometry,
    lane_sequence,
    lane_width,
    locate_lanelet,
    neighbour_sequence,
    path_crossing,
    reference_path,
    route_to,
)
from ._map_features import EDGE_TYPES, LINE_MARKINGS, MapFeatures, map_features
from ._maps import (
    HIGHWAY_RADIUS,
    HIGHWAY_START,
    INTERSECTION_START,
    LANE_WIDTH_HIGHWAY,
    LANE_WIDTH_INTERSECTION,
    TURN_RADIUS,
    builtin_highway,
    builtin_intersection,
)
from ._obstacles import (
    SPEED_TOLERANCE,
    ObstacleHistory,
    ObstacleTrack,
    derived_speed,
    histories,
    obstacle_tracks,
    speed_consistency,
    speeds_disagree,
)
from ._reference import ReferencePath, reference_path_from_polyline
from ._routes import ScenarioRoute, goal_positions, route_speed_limit, scenario_route
from ._setups import (
    ALL_SETUP_NAMES,
    SETUP_NAMES,
    VARIANT_SETUP_NAMES,
    WAIT_NEIGHBOUR,
    WAITING_SETUP_NAMES,
    NeighbourDraw,
    ObstacleSpec,
    PaperSetup,
    SpeedProfile,
    load_profile_csv,
    paper_setup,
)

__all__ = [
    "ScenarioError", "InputError", "WorldViewError", "PredictionError", "HistoryError", "HistoryWarning",
    "LoadedScenario", "load_scenario", "write_scenario", "MAX_COORDINATE",
    "ReferencePath", "reference_path_from_polyline", "reference_path", "lane_sequence", "route_to",
    "neighbour_sequence", "lane_width", "lane_edges", "approach_edges", "lane_geometry", "LaneGeometry",
    "locate_lanelet", "intersection_lanelets", "distance_to_intersection", "path_crossing",
    "CartesianState", "FrenetState", "project", "to_frenet", "to_cartesian",
    "ObstacleTrack", "obstacle_tracks", "ObstacleHistory", "histories", "speed_consistency", "derived_speed",
    "SPEED_TOLERANCE", "speeds_disagree",
    "builtin_intersection", "builtin_highway", "TURN_RADIUS", "HIGHWAY_RADIUS", "LANE_WIDTH_HIGHWAY",
    "LANE_WIDTH_INTERSECTION", "INTERSECTION_START", "HIGHWAY_START",
    "MapFeatures", "map_features", "EDGE_TYPES", "LINE_MARKINGS",
    "ScenarioRoute", "scenario_route", "route_speed_limit", "goal_positions",
    "SETUP_NAMES", "VARIANT_SETUP_NAMES", "ALL_SETUP_NAMES", "WAITING_SETUP_NAMES", "WAIT_NEIGHBOUR", "NeighbourDraw",
    "PaperSetup", "ObstacleSpec", "SpeedProfile", "paper_setup", "load_profile_csv",
]
