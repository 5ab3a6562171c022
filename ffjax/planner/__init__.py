"""ffjax.planner: the FFStreams++ planning cycle (streams -> certified facts -> FF search -> plan).

``FFStreamsPlanner(PlannerConfig()).plan(view, prediction) -> Plan``; ``WorldView``, ``Plan`` and
``Decision`` are shared with the motion-primitive baseline. Maneuvers are ``Stream`` records in
``PlannerConfig.registry`` (``DEFAULT_STREAMS``: the paper's six).
"""
from ._config import DEFAULT_LEVELS, LevelGrid, PlannerConfig
from ._kernels import LevelParams, LevelResult
from ._planner import FFStreamsPlanner, prediction_window
from ._stats import CycleStats
from ._streams import (DEFAULT_STREAMS, MARGINS, STREAMS, Stream, StreamContext, StreamMargins, applicable,
                       check_streams, stream_grids)
from ._types import Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, WorldView

__all__ = ["Action", "CycleStats", "DEFAULT_LEVELS", "DEFAULT_STREAMS", "Decision", "FFStreamsPlanner",
           "FrontObstacle", "LevelGrid", "LevelParams", "LevelResult", "MARGINS", "Plan", "PlannedTrajectory",
           "Planner", "PlannerConfig", "STREAMS", "Stream", "StreamContext", "StreamMargins", "WorldView",
           "applicable", "check_streams", "prediction_window", "stream_grids"]
