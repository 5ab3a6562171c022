"""Test helpers for closed-loop runs on a real map with a test's own traffic: the file emptied of its recorded
obstacles, and recorded cars (commonroad-io obstacles that follow their record, they do not react) along a path."""
from __future__ import annotations

import copy

import numpy as np

from ffjax.world import load_scenario


def emptied_scenario(path):
    """``load_scenario(path)`` as a copy (the loader's cached object stays whole) without its dynamic and static
    obstacles."""
    loaded = copy.deepcopy(load_scenario(path))
    scenario = loaded.scenario
    scenario.remove_obstacle(list(scenario.dynamic_obstacles) + list(scenario.static_obstacles))
    return loaded


def recorded_car(obstacle_id: int, path, step0: int, s: np.ndarray, v: np.ndarray, lateral: float):
    """A 4.5 m x 1.8 m car at the arclengths ``s`` ``[K+1]`` (m) along ``path`` (a ``ReferencePath``), ``lateral``
    m to its left, with the speeds ``v`` ``[K+1]`` (m/s), at the time steps step0 .. step0 + K."""
    from commonroad.geometry.shape import Rectangle
    from commonroad.prediction.prediction import TrajectoryPrediction
    from commonroad.scenario.obstacle import DynamicObstacle, ObstacleType
    from commonroad.scenario.state import InitialState, KSState
    from commonroad.scenario.trajectory import Trajectory

    rx, ry, theta, _, _ = path.interpolate(np.asarray(s, float))
    x, y = rx - lateral * np.sin(theta), ry + lateral * np.cos(theta)
    states = [KSState(time_step=step0 + k, position=np.array([x[k], y[k]]), orientation=float(theta[k]),
                      velocity=float(v[k]), steering_angle=0.0) for k in range(1, len(x))]
    shape = Rectangle(4.5, 1.8)
    return DynamicObstacle(obstacle_id, ObstacleType.CAR, shape,
                           InitialState(time_step=step0, position=np.array([x[0], y[0]]), orientation=float(theta[0]),
                                        velocity=float(v[0]), acceleration=0.0, yaw_rate=0.0, slip_angle=0.0),
                           TrajectoryPrediction(Trajectory(step0 + 1, states), shape))
