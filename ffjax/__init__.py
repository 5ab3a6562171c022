"""ffjax: FFStreams++ (integrated maneuver decision-making and motion planning
with trajectory prediction) as a JAX-vectorized research codebase.

Subpackages: ``world`` (CommonRoad I/O, reference paths, built-in maps),
``sampling`` (Frenet streams in JAX), ``collision`` (batched collision tests),
``search`` (PDDL2.1 + FF search), ``predict`` (predictors), ``sim``
(closed-loop episodes), ``baselines`` (motion-primitive search planner).
"""

__version__ = "0.1.0"
