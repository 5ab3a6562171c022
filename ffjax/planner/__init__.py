"""ffjax.planner: the FFStreams++ planning cycle (streams -> certified facts -> FF search -> plan).

``FFStreamsPlanner(PlannerConfig()).plan(view, prediction) -> Plan``. ``WorldView``, ``Plan``,
``Decision`` and the ``Planner`` protocol live in the neutral ``ffjax.interface`` and are re-exported
here for compatibility. Maneuvers are ``Stream`` records in ``PlannerConfig.registry``
(``DEFAULT_STREAMS``: the paper's six).
"""
from ffjax.interface import Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, PlannerTiming, WorldView

from ._config import DEFAULT_LEVELS, LevelGrid, PlannerConfig
from ._kernels import HEADWAY, LevelParams, LevelResult, level_stages
from ._planner import FFStreamsPlanner, prediction_window
from ._stats import CycleStats
from ._streams import (
    DEFAULT_STREAMS,
    FIRM_JERK,
    MARGINS,
    STREAMS,
    Stream,
    StreamContext,
    StreamMargins,
    applicable,
    check_streams,
    stream_grids,
    stream_of_action,
)

__all__ = ["Action", "CycleStats", "DEFAULT_LEVELS", "DEFAULT_STREAMS", "Decision", "FFStreamsPlanner", "FIRM_JERK",
           "FrontObstacle", "HEADWAY", "LevelGrid", "LevelParams", "LevelResult", "MARGINS", "Plan",
           "PlannedTrajectory", "Planner", "PlannerConfig", "PlannerTiming", "STREAMS", "Stream", "StreamContext",
           "StreamMargins", "WorldView", "applicable", "check_streams", "level_stages", "prediction_window",
           "stream_grids", "stream_of_action"]
