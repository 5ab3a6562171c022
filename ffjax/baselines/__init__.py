"""ffjax.baselines: the CommonRoad search-based motion-primitive planner the paper compares against.

Primitives (generated with the KS model or loaded from commonroad-search XML), a best-first tree
search (GBFS / A* / weighted A* / UCS) with time-variant collision, road-boundary and goal-region
checks, and ``MotionPrimitivePlanner.plan(view, prediction) -> Plan`` for closed-loop use; and the peer:
CommonRoad's reactive planner behind the same protocol (``ReactivePeer``, needs the ``peers`` extra).
"""
from ffjax.vehicle import KSParameters, bmw320i  # re-exported: the generator's vehicle

from ._checks import GoalTest, ObstacleChecker, boundary_free, resample_prediction, road_boundary
from ._generate import PrimitiveCounts, PrimitiveGrid, count_primitives, generate_primitives, simulate_ks
from ._planner import BaselineConfig, MotionPrimitivePlanner
from ._primitives import (
    STATES_PER_PRIMITIVE,
    SUCCESSOR_TOLERANCE,
    MotionPrimitives,
    PrimitiveFileError,
    build_automaton,
    load_primitives,
    read_primitive_file,
)
from ._reactive import REACTIVE_TIMING, ReactiveConfig, ReactivePeer, import_reactive_planner
from ._search import SearchConfig, SearchProblem, SearchResult, search

__all__ = [
    "MotionPrimitives", "PrimitiveFileError", "build_automaton", "load_primitives", "read_primitive_file",
    "STATES_PER_PRIMITIVE", "SUCCESSOR_TOLERANCE",
    "PrimitiveGrid", "PrimitiveCounts", "generate_primitives", "count_primitives", "simulate_ks",
    "KSParameters", "bmw320i",
    "GoalTest", "ObstacleChecker", "road_boundary", "boundary_free", "resample_prediction",
    "SearchConfig", "SearchProblem", "SearchResult", "search",
    "BaselineConfig", "MotionPrimitivePlanner",
    "REACTIVE_TIMING", "ReactiveConfig", "ReactivePeer", "import_reactive_planner",
]
