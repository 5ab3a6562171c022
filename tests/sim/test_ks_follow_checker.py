"""The KS follower drives the vehicle the CommonRoad solution checker simulates: the states it records are the
ones ``commonroad_dc``'s ``KinematicSingleTrackDynamics`` reaches from the same initial state under the inputs
the follower applied (its rear-axle model, the position mapped to the footprint centre). A follower that
integrated the KS equations at the centre drifted from it in every curve."""
from __future__ import annotations

import numpy as np

from ffjax.interface import PlannedTrajectory
from ffjax.sim._ks_follow import follow_plan
from ffjax.sim._solution import input_trajectory


def _curving_plan(v0: float, kappa_end: float, duration: float) -> PlannedTrajectory:
    """A plan at the footprint centre: straight, then a curvature ramp to ``kappa_end`` over 1.5 s, at v0."""
    t = np.arange(0.0, duration + 1e-9, 0.05)
    kappa = kappa_end * np.clip((t - 0.5) / 1.5, 0.0, 1.0)
    v = np.full_like(t, v0)
    yaw = np.concatenate([[0.0], np.cumsum(v[:-1] * kappa[:-1] * 0.05)])
    x = np.concatenate([[0.0], np.cumsum(v[:-1] * np.cos(yaw[:-1]) * 0.05)])
    y = np.concatenate([[0.0], np.cumsum(v[:-1] * np.sin(yaw[:-1]) * 0.05)])
    nan = np.full_like(t, np.nan)
    return PlannedTrajectory(t, x, y, yaw, v, np.zeros_like(t), kappa, nan, nan, nan, nan, nan, nan)


def test_the_followed_states_are_the_checkers_simulation_of_the_applied_inputs():
    from commonroad.common.solution import VehicleModel, VehicleType
    from commonroad.scenario.state import InitialState
    from commonroad_dc.feasibility.vehicle_dynamics import VehicleDynamics

    dt, steps = 0.1, 50
    for v0, kappa_end in ((6.0, 0.12), (15.0, -0.03)):
        ego = dict(x=0.0, y=0.0, yaw=0.0, v=v0, a=0.0, kappa=0.0)   # the checker starts at zero steering
        states = [ego] + follow_plan(ego, _curving_plan(v0, kappa_end, steps * dt), dt, steps)
        init = InitialState(time_step=0, position=np.zeros(2), orientation=0.0, velocity=v0, acceleration=0.0,
                            yaw_rate=0.0, slip_angle=0.0)
        simulated = VehicleDynamics.from_model(VehicleModel.KS, VehicleType.BMW_320i).simulate_trajectory(
            init, input_trajectory(states, 0), dt)
        sim_xy = np.array([s.position for s in simulated.state_list])
        sim_yaw = np.array([s.orientation for s in simulated.state_list])
        ours_xy = np.array([[s["x"], s["y"]] for s in states])
        ours_yaw = np.array([s["yaw"] for s in states])
        assert len(sim_xy) == steps + 1
        assert abs(ours_yaw[-1]) > 0.3                      # it did turn: a curve, not a straight
        np.testing.assert_allclose(ours_xy, sim_xy, atol=1e-3)
        np.testing.assert_allclose(ours_yaw, sim_yaw, atol=1e-4)


def _ks_centre_track(delta: float, v: float, dt: float, steps: int) -> np.ndarray:
    """``[steps + 1, 2]`` footprint-centre positions of a KS BMW 320i at constant steering ``delta`` and rear-axle
    speed ``v``, integrated here with small Euler steps (independently of the follower's RK4)."""
    from ffjax.vehicle import bmw320i

    p = bmw320i()
    h, sub = dt / 200, 200
    x = y = psi = 0.0
    out = [(p.rear_to_center, 0.0)]
    for _ in range(steps):
        for _ in range(sub):
            x, y, psi = x + h * v * np.cos(psi), y + h * v * np.sin(psi), psi + h * v / p.wheelbase * np.tan(delta)
        out.append((x + p.rear_to_center * np.cos(psi), y + p.rear_to_center * np.sin(psi)))
    return np.array(out)


def test_the_centres_motion_is_what_a_ks_vehicle_in_a_steady_turn_does_at_its_centre():
    from ffjax.sim._ks_follow import centre_motion, rear_axle_motion
    from ffjax.vehicle import bmw320i

    p = bmw320i()
    dt = 0.01
    for delta, v in ((0.5, 3.0), (-0.3, 6.0), (0.0, 10.0)):
        xy = _ks_centre_track(delta, v, dt, 4)
        velocity = (xy[3] - xy[1]) / (2 * dt)                         # central differences at step 2
        acc = (xy[3] - 2 * xy[2] + xy[1]) / dt ** 2
        speed = float(np.linalg.norm(velocity))
        heading = float(np.arctan2(velocity[1], velocity[0]))
        curvature = float((velocity[0] * acc[1] - velocity[1] * acc[0]) / speed ** 3)
        yaw = 2 * dt * v / p.wheelbase * np.tan(delta)                 # the body's heading at step 2
        got = centre_motion(yaw, v, np.tan(delta) / p.wheelbase, p.rear_to_center)
        np.testing.assert_allclose(got, (heading, speed, curvature), atol=2e-4)
        np.testing.assert_allclose(rear_axle_motion(*got, p.rear_to_center), (yaw, v, np.tan(delta) / p.wheelbase),
                                   atol=1e-9)


def test_the_follower_keeps_the_centre_on_a_tight_turns_path():
    """A 5 m-radius turn at 3 m/s (a right turn at an urban corner): the body slips 0.28 rad against the centre's
    direction of motion. A follower that steered the body onto the plan's yaw turned tighter than the plan and
    left it by 0.18 m within 0.2 s."""
    from ffjax.sim._ks_follow import rear_axle_motion
    from ffjax.vehicle import bmw320i

    p = bmw320i()
    radius, v, dt, steps = 5.0, 3.0, 0.1, 30
    t = np.arange(0.0, steps * dt + 1e-9, 0.05)
    phi = -v * t / radius                                              # clockwise: a right turn
    x, y = radius * np.sin(-phi), radius * np.cos(phi) - radius
    yaw = phi
    nan = np.full_like(t, np.nan)
    plan = PlannedTrajectory(t, x, y, yaw, np.full_like(t, v), np.zeros_like(t), np.full_like(t, -1 / radius),
                             nan, nan, nan, nan, nan, nan)
    body, v_rear, k_rear = rear_axle_motion(0.0, v, -1 / radius, p.rear_to_center)
    ego = dict(x=0.0, y=0.0, yaw=body, v=v_rear, a=0.0, kappa=k_rear)    # already in the steady turn
    states = follow_plan(ego, plan, dt, steps)
    err = [np.hypot(s["x"] - np.interp(j * dt, t, x), s["y"] - np.interp(j * dt, t, y))
           for j, s in enumerate(states, 1)]
    assert abs(body) > 0.25                                            # the body does slip
    assert max(err) < 0.03
