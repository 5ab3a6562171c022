"""ffjax: FFStreams++ (integrated maneuver decision-making and motion planning
with trajectory prediction) as a JAX-vectorized research codebase.

Subpackages: ``world`` (CommonRoad I/O, reference paths, built-in maps),
``sampling`` (Frenet streams in JAX), ``collision`` (batched collision tests),
``search`` (PDDL2.1 + FF search), ``predict`` (predictors), ``planner``
(the FFStreams++ cycle), ``baselines`` (motion-primitive search planner),
``sim`` (closed-loop episodes). ``interface`` holds what planners and the
simulator share (``WorldView``, ``Plan``, ``Decision``, the ``Planner``
protocol); ``vehicle`` the ego vehicle (``EGO_VEHICLE``).
"""

from .interface import Action, Decision, FrontObstacle, Plan, PlannedTrajectory, Planner, PlannerTiming, WorldView
from .vehicle import EGO_VEHICLE, VehicleType

__version__ = "0.1.0"

__all__ = ["Action", "Decision", "EGO_VEHICLE", "FrontObstacle", "Plan", "PlannedTrajectory", "Planner",
           "PlannerTiming", "VehicleType", "WorldView", "__version__"]
