"""ffjax.planner: the FFStreams++ planning cycle (streams -> certified facts -> FF search -> plan)."""
from ._types import Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, WorldView

__all__ = ["Action", "Decision", "FrontObstacle", "Plan", "PlannedTrajectory", "Planner", "WorldView"]
