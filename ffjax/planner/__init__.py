"""ffjax.planner: the FFStreams++ planning cycle (streams -> certified facts -> FF search -> plan).

``FFStreamsPlanner(PlannerConfig()).plan(view, prediction) -> Plan``; ``WorldView``, ``Plan`` and
``Decision`` are shared with the motion-primitive baseline.
"""
from ._config import DEFAULT_LEVELS, LevelGrid, PlannerConfig
from ._planner import FFStreamsPlanner, prediction_window
from ._streams import ACTION_OF, STREAMS, StreamContext, applicable, stream_grids
from ._types import Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, WorldView

__all__ = ["Action", "ACTION_OF", "DEFAULT_LEVELS", "Decision", "FFStreamsPlanner", "FrontObstacle", "LevelGrid",
           "Plan", "PlannedTrajectory", "Planner", "PlannerConfig", "STREAMS", "StreamContext", "WorldView",
           "applicable", "prediction_window", "stream_grids"]
