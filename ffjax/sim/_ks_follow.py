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

The footprint centre, b m ahead of the rear axle, does not move along the body's heading: in a curve of
rear-axle curvature k it slips sideways by ``atan(b k)`` (0.27 rad at k = 0.2 /m) and runs on a wider circle,
faster. A plan is a path of the centre (its yaw the centre's direction of motion, its curvature the centre
path's), so the follower steers to the body heading and rear-axle curvature that move the centre along it
(``rear_axle_motion``), and the planner re-plans from the centre's motion, not the body's (``centre_motion``):
comparing the plan's yaw with the body's, the follower turned 0.13 /m tighter than planned in a 5 m-radius right
turn and re-planned each cycle from a lateral speed of the wrong sign (USA_Peach-2_1: planned l rising from
-0.5 m, driven l falling to -0.62 m, off the road's corner at 4.0 s).
"""
from __future__ import annotations

import math

import numpy as np

from ffjax.vehicle import KSParameters, bmw320i

__all__ = ["acceleration_bound", "centre_motion", "follow_plan", "rear_axle_motion"]

SUBSTEPS = 10
RATE_MARGIN = 0.98                # stay a little inside the limits: the checker reconstructs the inputs


def _derivative(x: np.ndarray, steer_rate: float, acc: float, wheelbase: float) -> np.ndarray:
    _, _, delta, v, psi = x
    return np.array([v * math.cos(psi), v * math.sin(psi), steer_rate, acc, v / wheelbase * math.tan(delta)])


def acceleration_bound(v: float, p: KSParameters) -> float:
    """The KS model's largest acceleration at speed ``v`` (m/s²): a_max, falling as a_max * v_switch / v above
    v_switch."""
    return p.a_max * p.v_switch / v if v > p.v_switch else p.a_max


def centre_motion(yaw: float, v: float, kappa: float, b: float) -> tuple[float, float, float]:
    """The footprint centre's motion ``(heading rad, speed m/s, path curvature 1/m)`` of a KS vehicle with body
    heading ``yaw`` (rad), rear-axle speed ``v`` (m/s) and rear-axle curvature ``kappa`` (1/m), its centre ``b`` m
    ahead of the rear axle: the centre runs on the radius sqrt(R² + b²) of the rear axle's R, slipped by atan(b k)."""
    bk = b * kappa
    stretch = math.sqrt(1.0 + bk * bk)
    return yaw + math.atan(bk), v * stretch, kappa / stretch


def rear_axle_motion(heading: float, speed: float, kappa: float, b: float) -> tuple[float, float, float]:
    """``centre_motion``'s inverse: the body heading (rad), rear-axle speed (m/s) and rear-axle curvature (1/m)
    that move the centre at ``heading``, ``speed`` along a path of curvature ``kappa``; a centre path tighter than
    radius b (no rear-axle circle gives it) is taken at the tightest curvature bounded below that."""
    bk = min(abs(b * kappa), 0.95)
    k_rear = math.copysign(bk / math.sqrt(1.0 - bk * bk), kappa) / b if b > 0 else kappa
    stretch = math.sqrt(1.0 + (b * k_rear) ** 2)
    return heading - math.atan(b * k_rear), speed / stretch, k_rear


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
    # The plan at every step boundary j·dt, j = 0..n: centre (x, y), direction of motion, speed, path curvature.
    times = dt * np.arange(n + 1)
    px, py, pyaw, pv, pk = (np.interp(times, trajectory.t, f) for f in (
        trajectory.x, trajectory.y, np.unwrap(trajectory.yaw), trajectory.v, trajectory.kappa))
    pv = np.maximum(pv, 0.0)
    for j in range(1, n + 1):
        # Feedforward: the rear-axle speed and curvature that move the centre as the plan does at the step's end
        # (the steering ramps to it over the step).
        _, v_target, kappa = rear_axle_motion(float(pyaw[j]), float(pv[j]), float(pk[j]), b)
        # Feedback: the state now against the plan's state now (against the plan a step later, the follower
        # steered v dt / lookahead too tight in every curve: 15 % in a 5 m turn at 3 m/s).
        yaw_now = float(pyaw[j - 1])
        yaw_body, _, _ = rear_axle_motion(yaw_now, float(pv[j - 1]), float(pk[j - 1]), b)
        err = np.array([px[j - 1], py[j - 1]]) - (x[:2] + _along(x[4], b))
        lateral = -math.sin(yaw_now) * err[0] + math.cos(yaw_now) * err[1]
        heading = (yaw_body - x[4] + math.pi) % (2 * math.pi) - math.pi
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
