"""Driving a plan with the kinematic single-track (KS) model of the BMW 320i, so that the recorded states are
ones the CommonRoad solution checker can reproduce.

Perfect tracking (the paper episodes' ``run_episode``) copies the plan's states; a plan that starts with a
curvature jump (a start pointing off the lane, a heading jump near standstill) then gives a first transition
whose steering rate no KS vehicle has, and the solution checker rejects the whole trajectory. Here each
scenario step applies the plan's next curvature and speed as KS inputs — steering rate within
``bmw320i().steer_rate_max``, steering angle within ``steer_max``, acceleration within the model's
(speed-dependent) bound — and integrates the KS equations (RK4, ``SUBSTEPS`` per step). The ego re-plans
from the state it actually reached (with the plan's acceleration while it is on its plan: a step's input is the
plan's mean over the step, ``_scenario_run._replan_acceleration``). Parameters:
``vehiclemodels.parameters_vehicle2`` (BMW 320i), as the checker uses.

The KS equations move the *rear axle* (x, y there; v its speed), as in ``commonroad_dc``'s
``KinematicSingleTrackDynamics``, which maps a state's position (the footprint centre) to the rear axle b m
behind it and back: integrating them at the centre instead drove another vehicle, whose centre in a curve
drifts from the one the checker simulates from the same inputs (DEU_AachenBrand-1_431353: a goal reached
in the run, missed by the checker's trajectory). States and plans stay at the footprint centre.
"""
from __future__ import annotations

import math

import numpy as np

from ffjax.vehicle import KSParameters, bmw320i

__all__ = ["acceleration_bound", "follow_plan"]

SUBSTEPS = 10
RATE_MARGIN = 0.98                # stay a little inside the limits: the checker reconstructs the inputs


def _derivative(x: np.ndarray, steer_rate: float, acc: float, wheelbase: float) -> np.ndarray:
    _, _, delta, v, psi = x
    return np.array([v * math.cos(psi), v * math.sin(psi), steer_rate, acc, v / wheelbase * math.tan(delta)])


def acceleration_bound(v: float, p: KSParameters) -> float:
    """The KS model's largest acceleration at speed ``v`` (m/s²): a_max, falling as a_max * v_switch / v above
    v_switch."""
    return p.a_max * p.v_switch / v if v > p.v_switch else p.a_max


def _along(yaw: float, distance: float) -> np.ndarray:
    """The vector ``distance`` m along heading ``yaw`` (centre = rear axle + ``_along(yaw, b)``)."""
    return distance * np.array([math.cos(yaw), math.sin(yaw)])


def _step(x: np.ndarray, steer_rate: float, acc: float, dt: float, wheelbase: float) -> np.ndarray:
    h = dt / SUBSTEPS
    for _ in range(SUBSTEPS):
        k1 = _derivative(x, steer_rate, acc, wheelbase)
        k2 = _derivative(x + 0.5 * h * k1, steer_rate, acc, wheelbase)
        k3 = _derivative(x + 0.5 * h * k2, steer_rate, acc, wheelbase)
        k4 = _derivative(x + h * k3, steer_rate, acc, wheelbase)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def follow_plan(ego: dict, trajectory, dt: float, n: int) -> list[dict]:
    """The ``n`` KS states (dicts x, y, yaw, v, a, kappa at the footprint centre) reached from ``ego`` in
    steps of ``dt`` s while following ``trajectory`` (a ``PlannedTrajectory``, t from the cycle start); each
    also holds the inputs that led to it (``steering_rate`` rad/s and ``a`` m/s², constant over the step)."""
    p = bmw320i()
    b = p.rear_to_center
    rear = np.array([ego["x"], ego["y"]]) - _along(ego["yaw"], b)
    x = np.array([rear[0], rear[1], math.atan(ego["kappa"] * p.wheelbase), ego["v"], ego["yaw"]], float)
    out = []
    yaw_plan = np.unwrap(trajectory.yaw)
    for j in range(1, n + 1):
        t = j * dt
        kappa = float(np.interp(t, trajectory.t, trajectory.kappa))
        v_target = max(float(np.interp(t, trajectory.t, trajectory.v)), 0.0)
        target = np.array([np.interp(t, trajectory.t, trajectory.x), np.interp(t, trajectory.t, trajectory.y)])
        # Feedforward curvature plus a small heading / lateral correction toward the plan's state.
        yaw_t = float(np.interp(t, trajectory.t, yaw_plan))
        err = target - (x[:2] + _along(x[4], b))
        lateral = -math.sin(yaw_t) * err[0] + math.cos(yaw_t) * err[1]
        heading = (yaw_t - x[4] + math.pi) % (2 * math.pi) - math.pi
        lookahead = max(0.5 * x[3], 2.0)
        kappa += heading / lookahead + lateral / lookahead ** 2
        delta_target = float(np.clip(math.atan(kappa * p.wheelbase), -p.steer_max, p.steer_max))
        max_rate = RATE_MARGIN * p.steer_rate_max
        rate = float(np.clip((delta_target - x[2]) / dt, -max_rate, max_rate))
        acc = (v_target - x[3]) / dt
        acc = float(np.clip(acc, -RATE_MARGIN * p.a_max, RATE_MARGIN * acceleration_bound(x[3], p)))
        if x[3] + acc * dt < 0.0:           # stop at zero, never reverse
            acc = -x[3] / dt
        x = _step(x, rate, acc, dt, p.wheelbase)
        x[3] = max(x[3], 0.0)
        centre = x[:2] + _along(x[4], b)
        out.append(dict(x=float(centre[0]), y=float(centre[1]), yaw=float(x[4]), v=float(x[3]), a=acc,
                        kappa=math.tan(x[2]) / p.wheelbase, steering_rate=rate))
    return out
