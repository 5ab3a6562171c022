"""Compatibility: the planner-facing types live in the neutral ``ffjax.interface``."""
from ffjax.interface import (Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, PlannerTiming,
                             WorldView)

__all__ = ["Decision", "FrontObstacle", "WorldView", "Action", "PlannedTrajectory", "Plan", "Planner",
           "PlannerTiming"]
