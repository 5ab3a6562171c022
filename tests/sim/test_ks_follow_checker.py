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
