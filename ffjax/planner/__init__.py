"""ffjax.planner: the FFStreams++ planning cycle (streams -> certified facts -> FF search -> plan).

``FFStreamsPlanner(PlannerConfig()).plan(view, prediction) -> Plan``. ``WorldView``, ``Plan``,
``Decision`` and the ``Planner`` protocol live in the neutral ``ffjax.interface`` and are re-exported
here for compatibility.
"""
from ffjax.interface import (Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, PlannerTiming,
                             WorldView)

from ._config import DEFAULT_LEVELS, LevelGrid, PlannerConfig
from ._planner import FFStreamsPlanner, prediction_window
from ._streams import ACTION_OF, STREAMS, StreamContext, applicable, stream_grids

__all__ = ["Action", "ACTION_OF", "DEFAULT_LEVELS", "Decision", "FFStreamsPlanner", "FrontObstacle", "LevelGrid",
           "Plan", "PlannedTrajectory", "Planner", "PlannerConfig", "PlannerTiming", "STREAMS", "StreamContext",
           "WorldView", "applicable", "prediction_window", "stream_grids"]
