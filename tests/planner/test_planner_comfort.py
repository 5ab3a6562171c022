"""Comfort limits: the seam of a re-plan, the scoring against the judge, the reservation boxes and the
stopping invariant before a reserved conflict zone."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenes import straight_prediction, view_of

from ffjax.collision import boxes_collide_dc
from ffjax.interface import WorldView
from ffjax.planner import FFStreamsPlanner, PlannerConfig
from ffjax.sim import OPM_THRESHOLDS
from ffjax.vehicle import EGO_VEHICLE
from ffjax.world import CartesianState, ReferencePath, project, reference_path_from_polyline


@pytest.fixture(scope="module")
def planner():
    return FFStreamsPlanner()


def _at(traj, t: float) -> CartesianState:
    """The plan's Cartesian state at time ``t`` (a grid point), as the closed loop hands it over."""
    k = int(round(t / float(traj.t[1] - traj.t[0])))
    return CartesianState(float(traj.x[k]), float(traj.y[k]), float(traj.yaw[k]), float(traj.v[k]),
                          float(traj.a[k]), float(traj.kappa[k]))


def test_comfort_bounds_sit_inside_the_judges_normal_class():
    limits = PlannerConfig().comfort
    normal = OPM_THRESHOLDS["normal"]
    assert all(b < n for b, n in zip(limits.bounds(), normal))
    assert limits.lane_change_jerk < normal[4]


@pytest.mark.parametrize("seed", range(6))
def test_replan_from_the_previous_plans_state_keeps_acceleration_and_seam_jerk(planner, seed):
    """Property over random straight-road states: a comfortable plan, followed for one cycle and planned
    again from where it leaves the ego, continues its acceleration and changes it at the seam by no more
    than the comfort jerk allows (what the judge's finite difference sees)."""
    rng = np.random.default_rng(seed)
    view, episode = view_of("straight", float(rng.uniform(4.0, 10.0)), s_offset=float(rng.uniform(-40.0, -25.0)))
    view = dataclasses.replace(view, conflict_s=None, distance_to_intersection=np.inf)
    empty = straight_prediction(np.zeros((0, 3)), np.zeros(0))
    limits = planner.config.comfort
    dt = planner.config.sampling.dt
    first = planner.plan(view, empty)
    assert first.diagnostics["discomfort"] == 0.0
    a_prev = float(first.trajectory.a[1])
    state = _at(first.trajectory, dt)
    second = planner.plan(dataclasses.replace(view, ego=state, time=dt), empty)
    assert second.diagnostics["discomfort"] == 0.0
    assert second.trajectory.a[0] == pytest.approx(a_prev, abs=0.02)          # continuous acceleration
    seam_jerk = abs(float(second.trajectory.a[1]) - a_prev) / dt
    assert seam_jerk <= limits.lon_jerk + 0.1


def test_uncomfortable_candidates_only_where_nothing_comfortable_is_safe(planner):
    """A car standing 35 m ahead of an ego at 10 m/s with no lane to change to leaves only braking harder than
    comfortable (a jerk-limited stop at 1.9 m/s² needs ~38 m): the plan is uncomfortable but no fallback; with
    the car 120 m ahead and moving the same start plans comfortably."""
    view, episode = view_of("overtake", 10.0)
    view = dataclasses.replace(view, lanes=dataclasses.replace(view.lanes, left=None, right=None))
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    x, y, theta, _, _ = episode.lanes.path.interpolate(np.array([s0 + 35.0, s0 + 120.0]))
    close = planner.plan(view, straight_prediction([(x[0], y[0], theta[0])], [0.0]))
    assert not close.is_fallback and close.diagnostics["discomfort"] > 0.0
    far = planner.plan(view, straight_prediction([(x[1], y[1], theta[1])], [10.0]))
    assert far.diagnostics["discomfort"] == 0.0


def _zone_view(name: str, speed: float, s_offset: float) -> tuple[WorldView, object]:
    return view_of(name, speed, s_offset=s_offset)


@pytest.mark.parametrize("name", ["left_turn", "straight"])
def test_reservation_boxes_leave_the_stop_position_free(planner, name):
    """The reservation's boxes start at the zone entry: an ego standing with its front ``stop_margin`` before
    the zone (where the stop streams stop it) collides with none of them (drivability checker), and one
    standing 1 m into the zone does."""
    from ffjax.planner._reservation import with_conflict_reservation
    view, episode = view_of(name, 0.0)
    path, zone = episode.lanes.path, episode.conflict_s
    cfg = planner.config
    mid = path.interpolate(0.5 * (zone[0] + zone[1]))
    pred = straight_prediction([(mid[0], mid[1], mid[2] + 1.5)], [0.0])      # an obstacle standing in the zone
    half = 0.5 * EGO_VEHICLE.length
    reserved = with_conflict_reservation(pred, path, zone, zone[0] - 20.0, half, lane_width=episode.lanes.width,
                                         extra_radius=cfg.reservation_radius, margin_steps=5)
    rows = reserved.ids < 0
    assert rows.sum() >= 2
    boxes = np.concatenate([reserved.xy[rows, 0, 0], reserved.yaw[rows, 0, :1]], -1)[:, None, :]
    for s_front, hits in ((zone[0] - cfg.stop_margin, False), (zone[0] + 1.0, True)):
        x, y, theta, _, _ = path.interpolate(s_front - half)
        hit = boxes_collide_dc(np.array([[x, y, theta]]), boxes, reserved.length[rows], reserved.width[rows],
                               ego_length=EGO_VEHICLE.length, ego_width=EGO_VEHICLE.width)
        assert (hit is not None) == hits, (name, s_front)


@pytest.mark.parametrize("speed", [4.0, 7.0])
def test_reserved_zone_keeps_a_stop_possible(planner, speed):
    """Approaching a conflict zone that a standing car reserves for the whole horizon, every planned state
    keeps the ego able to stop before it: at ``reservation_stop_decel`` from a slow start (4 m/s, 14 m before
    the zone's stop line); from a start too fast for that (7 m/s) at most 1.5 times as hard as it must brake
    now — and neither falls back."""
    view, episode = view_of("left_turn", speed)
    path, zone = episode.lanes.path, episode.conflict_s
    mid = path.interpolate(0.5 * (zone[0] + zone[1]))
    plan = planner.plan(view, straight_prediction([(mid[0], mid[1], mid[2] + 1.5)], [0.0]))
    assert not plan.is_fallback
    cfg = planner.config
    front = np.asarray(plan.trajectory.s) + 0.5 * EGO_VEHICLE.length
    gap = zone[0] - float(cfg.collision.margin_lon) - front
    decel = max(cfg.reservation_stop_decel, 1.5 * speed ** 2 / (2 * gap[0]))
    assert np.all(gap >= -1e-3)
    assert np.all(np.maximum(plan.trajectory.ds, 0.0) ** 2 <= 2 * decel * np.maximum(gap, 0) + 1e-2)
    assert plan.trajectory.v[-1] < 0.5                       # it stops: the zone stays reserved


def test_switch_cost_keeps_the_last_maneuver_unless_another_is_clearly_better():
    """The planner remembers its last first maneuver until ``reset``: on an empty road it follows, but right
    after a cycle that yielded to a slow car it keeps yielding when switching costs more than the gain, and
    follows again after ``reset`` or with ``switch_cost=0``."""
    view, episode = view_of("overtake", 13.0)
    view = dataclasses.replace(view, lanes=dataclasses.replace(view.lanes, left=None, right=None))
    s0 = float(project(episode.lanes.path, view.ego.x, view.ego.y)[0])
    x, y, theta, _, _ = episode.lanes.path.interpolate(s0 + 40.0)
    slow = straight_prediction([(x, y, theta)], [6.0])
    empty = straight_prediction(np.zeros((0, 3)), np.zeros(0))
    for cost, expected in ((1e3, "YIELD"), (0.0, "FOLLOW")):
        planner = FFStreamsPlanner(PlannerConfig(switch_cost=cost))
        assert planner.plan(view, slow).decision.value == "YIELD"
        assert planner.plan(view, empty).decision.value == expected
        planner.reset()
        assert planner.plan(view, empty).decision.value == "FOLLOW"


def _crossing(episode, distance_to_crossing: float, speed: float):
    """The straight set-up's other vehicle predicted along its lane at constant speed (one mode)."""
    from ffjax.predict import Prediction
    from ffjax.world import path_crossing, reference_path
    net = episode.setup.loaded.scenario.lanelet_network
    path = reference_path(net, episode.setup.obstacles[0].route)
    _, s_cross = path_crossing(episode.lanes.path, path)
    s = s_cross - distance_to_crossing + speed * 0.2 * np.arange(61)
    x, y, theta, _, _ = path.interpolate(s)
    return Prediction(0.2 * np.arange(61), np.stack([x, y], -1)[None, None], theta[None, None], np.ones((1, 1)),
                      np.array([5.0]), np.array([2.0]), np.array([1]))


def test_goes_first_when_the_gap_is_large(planner):
    """The other vehicle reaches the zone only after the ego, at its speed, has long cleared it (the
    reservation starts more than ``go_first_margin`` s after the ego's rear leaves the zone): the ego goes
    first without slowing down; with the vehicle close to the zone it does not."""
    view, episode = view_of("straight", 9.0)
    zone = episode.conflict_s
    far = _crossing(episode, 60.0, 8.0)                  # near the zone from ~6 s on
    plan = planner.plan(view, far)
    assert plan.decision.value == "FOLLOW" and float(np.min(plan.trajectory.v)) > 8.0
    assert float(plan.trajectory.s[-1]) - 0.5 * EGO_VEHICLE.length > zone[1]
    near = planner.plan(view, _crossing(episode, 20.0, 8.0))
    assert float(near.trajectory.s[-1]) + 0.5 * EGO_VEHICLE.length < zone[0]


def _first_distance_going_first(planner, view, episode, distances) -> float:
    """The smallest distance (m before the crossing, the other vehicle at 8 m/s) at which the ego goes
    first: FOLLOW at its speed and its rear past the zone at the plan's end."""
    zone = episode.conflict_s
    for d in distances:
        plan = planner.plan(view, _crossing(episode, float(d), 8.0))
        if plan.decision.value == "FOLLOW" and \
                float(plan.trajectory.s[-1]) - 0.5 * EGO_VEHICLE.length > zone[1]:
            return float(d)
    return float("inf")


def test_the_go_first_gap_grows_with_go_first_margin_by_the_margin_times_the_other_speed():
    """Going first is a time gap: one more second of ``go_first_margin`` needs the other vehicle 8 m
    (1 s at its 8 m/s) farther from the crossing, within the 1 m scan step. At the default margin (0.5 s)
    the ego, at 9 m/s 16 m before the zone, goes first ahead of a vehicle 42 m from the crossing."""
    view, episode = view_of("straight", 9.0)
    distances = np.arange(30.0, 70.0, 1.0)
    short = FFStreamsPlanner(PlannerConfig())
    long = FFStreamsPlanner(dataclasses.replace(PlannerConfig(), go_first_margin=PlannerConfig().go_first_margin + 1.0))
    d_short = _first_distance_going_first(short, view, episode, distances)
    d_long = _first_distance_going_first(long, view, episode, distances)
    assert d_short <= 42.0
    assert d_long - d_short == pytest.approx(8.0, abs=1.5)


def test_slows_to_let_the_oncoming_car_pass_and_goes_on_without_stopping(scenarios_dir):
    """Real map, left turn, a slow start (3.5 m/s) with the oncoming car about to cross: the ego slows well
    below its start speed, never stops, never falls back, and turns comfortably (OPM normal)."""
    from ffjax.predict import ConstantVelocityPredictor
    from ffjax.sim import make_episode, run_episode
    from ffjax.world import paper_setup
    setup = paper_setup("left_turn", map_kind="real", scenarios_dir=scenarios_dir)
    result = run_episode(make_episode(setup, 1004), FFStreamsPlanner(), ConstantVelocityPredictor())
    speeds = np.array([r["ego_v"] for r in result.log])
    assert result.outcome == "success" and result.metrics["opm_class"] in ("normal", "public_transport")
    assert result.metrics["fallback_cycles"] == 0 and result.metrics["emergency_cycles"] == 0
    assert speeds.min() < 0.5 * speeds[0] and speeds[speeds.argmin():].max() > speeds[0]
    assert speeds.min() > 0.1


def test_a_less_probable_mode_through_the_zone_reserves_it():
    """The reservation reads every predicted mode, not only the two the planner checks: a car whose two most
    probable modes stay 40 m from the zone and whose third (10 %) drives through it reserves the zone (the
    learned predictor's top modes miss: QCNet collisions at the left turn), with its time span; without the
    third mode nothing is reserved."""
    from ffjax.planner._reservation import with_conflict_reservation
    from ffjax.predict import Prediction
    _, episode = view_of("left_turn", 0.0)
    path, zone = episode.lanes.path, episode.conflict_s
    mx, my, mth, _, _ = path.interpolate(0.5 * (zone[0] + zone[1]))
    t = 0.2 * np.arange(26)
    far = np.stack([mx + 40.0 + 0.0 * t, my + 0.0 * t], -1)                        # standing 40 m away
    # Crossing the zone square to the route at 8 m/s, at its middle at t = 3 s.
    cross = np.stack([mx - np.sin(mth) * 8.0 * (t - 3.0), my + np.cos(mth) * 8.0 * (t - 3.0)], -1)
    xy = np.stack([far, far, cross])[None]                                          # [1,3,S,2]
    yaw = np.zeros((1, 3, len(t)))
    full = Prediction(t, xy, yaw, np.array([[0.6, 0.3, 0.1]]), np.array([4.5]), np.array([1.9]), np.array([0]))
    top = full.top_modes(2)
    kwargs = dict(lane_width=episode.lanes.width, extra_radius=3.0, margin_steps=0)
    half = 0.5 * EGO_VEHICLE.length
    alone = with_conflict_reservation(top, path, zone, zone[0] - 20.0, half, **kwargs)
    assert not (np.abs(alone.xy[alone.ids < 0]) < 1e4).any()                        # nothing reserved
    reserved = with_conflict_reservation(top, path, zone, zone[0] - 20.0, half, all_modes=full, **kwargs)
    rows = reserved.ids < 0
    assert reserved.xy.shape[1] == 2                                                # the checked modes
    active = (np.abs(reserved.xy[rows, 0, :, 0]) < 1e4).any(axis=0)
    assert active[15] and not active[0] and not active[-1]                          # near at t = 3 s only
    short = Prediction(t[:5], xy[:, :, :5], yaw[:, :, :5], full.prob, full.length, full.width, full.ids)
    with pytest.raises(ValueError, match="all_modes"):
        with_conflict_reservation(top, path, zone, zone[0] - 20.0, half, all_modes=short, **kwargs)


def _reserved_steps(prediction, ignore=None):
    """``[S]`` bool: the steps at which ``prediction`` reserves the left turn's conflict zone (no margin)."""
    from ffjax.planner._reservation import with_conflict_reservation
    _, episode = view_of("left_turn", 0.0)
    reserved = with_conflict_reservation(prediction, episode.lanes.path, episode.conflict_s,
                                         episode.conflict_s[0] - 20.0, 0.5 * EGO_VEHICLE.length,
                                         lane_width=episode.lanes.width, extra_radius=3.0, margin_steps=0,
                                         ignore=ignore)
    return (np.abs(reserved.xy[reserved.ids < 0, 0, :, 0]) < 1e4).any(axis=0)


def _square_crossing(t, speed, t_mid):
    """A one-mode prediction of a car crossing the left turn's zone square to the route at ``speed`` m/s,
    at the zone's middle at ``t_mid`` s."""
    from ffjax.predict import Prediction
    _, episode = view_of("left_turn", 0.0)
    zone = episode.conflict_s
    mx, my, mth, _, _ = episode.lanes.path.interpolate(0.5 * (zone[0] + zone[1]))
    xy = np.stack([mx - np.sin(mth) * speed * (t - t_mid), my + np.cos(mth) * speed * (t - t_mid)], -1)
    return Prediction(t, xy[None, None], np.zeros((1, 1, len(t))), np.ones((1, 1)), np.array([4.5]),
                      np.array([1.9]), np.array([0]))


def test_a_car_reserves_the_zone_within_its_radius_coming_and_leaving_unless_ignored():
    """A car crossing the zone reserves it while its centre is within half the zone length + its half length +
    ``extra_radius`` of the zone's centre, on its way in and on its way out alike (time reversal: the same path
    driven backwards reserves the mirrored steps; releasing the zone to a car moving away let the ego in where
    an unseen car hit it, CHN_SIND-834_1203). An obstacle passed as ``ignore`` (a follower) reserves nothing;
    an ``ignore`` of the wrong shape is an error naming it."""
    t = 0.2 * np.arange(26)
    _, episode = view_of("left_turn", 0.0)
    radius = 0.5 * (episode.conflict_s[1] - episode.conflict_s[0]) + 0.5 * 4.5 + 3.0
    speed = 5.0
    leaving = _reserved_steps(_square_crossing(t, speed, 0.0))          # in the middle now, driving away
    assert leaving[0] and np.array_equal(leaving, speed * t < radius)
    coming = _reserved_steps(_square_crossing(t, -speed, t[-1]))        # the same path backwards, arriving last
    assert np.array_equal(coming, leaving[::-1])
    assert not leaving[-1] and not coming[0]
    assert not _reserved_steps(_square_crossing(t, speed, 0.0), ignore=np.array([True])).any()
    assert np.array_equal(_reserved_steps(_square_crossing(t, speed, 0.0), ignore=np.array([False])), leaving)
    with pytest.raises(ValueError, match="ignore"):
        _reserved_steps(_square_crossing(t, speed, 0.0), ignore=np.array([True, False]))


def _wobbly_then_curving(wobble: float, radius: float) -> ReferencePath:
    """A 120 m straight whose centre line wobbles ``wobble`` m (20 m wavelength), then a circular arc of
    ``radius`` m entered through a 25 m clothoid."""
    x = np.arange(0.0, 120.0, 0.5)
    straight = np.stack([x, wobble * (1.0 - np.cos(2 * np.pi * x / 20.0))], -1)    # level, at its end
    s = np.arange(0.5, 80.0, 0.5)
    kappa = np.minimum(s / 25.0, 1.0) / radius
    heading = np.cumsum(kappa) * 0.5
    arc = straight[-1] + np.cumsum(0.5 * np.stack([np.cos(heading), np.sin(heading)], -1), 0)
    return reference_path_from_polyline(np.concatenate([straight, arc]), ds=0.5, smoothing=0.0)


def test_a_wobbling_straight_does_not_cap_the_cruise_speed_but_a_curve_entry_does():
    """Centre lines of recorded maps wobble (USA_US101-6_1: |κ| ≤ 0.0017 on a straight): their |dκ/ds| must not
    set the comfort curve speed; a real curve entry must, at cbrt(lat_jerk / |dκ/ds|)."""
    from ffjax.planner._scene import WOBBLE_LAT_ACC, _curve_speed

    config = PlannerConfig()
    comfort = config.comfort
    path = _wobbly_then_curving(wobble=0.015, radius=60.0)
    straight = (path.s > 10.0) & (path.s < 100.0)
    kappa, dkappa = np.abs(path.kappa), np.abs(np.gradient(path.kappa, path.s))
    # The wobble alone would cap the target well below the wobble's own lateral-acceleration bound.
    assert np.cbrt(comfort.lat_jerk / dkappa[straight].max()) < 20.0
    # On the straight, far from the curve: at least the speed at which the wobble swings WOBBLE_LAT_ACC.
    v_straight = _curve_speed(path, 10.0, 15.0, config, comfort)
    kappa_max = kappa[(path.s >= 10.0) & (path.s <= 70.0)].max()
    assert v_straight >= np.sqrt(WOBBLE_LAT_ACC / kappa_max) * (1 - 1e-6)
    assert v_straight > 25.0
    # Where the clothoid's curvature swings more than WOBBLE_LAT_ACC at it: the jerk of entering it at constant
    # speed, v³/(25 m · 60 m) = lat_jerk.
    v_entry = np.cbrt(comfort.lat_jerk * 25.0 * 60.0)
    entry = float(path.s[np.flatnonzero((path.s > 100.0) & (kappa >= WOBBLE_LAT_ACC / v_entry ** 2))[0]])
    assert _curve_speed(path, entry, 10.0, config, comfort) == pytest.approx(v_entry, rel=0.1)
    assert _curve_speed(path, entry - 30.0, 10.0, config, comfort) == pytest.approx(v_entry, rel=0.1)
    # Without comfort limits only the lateral acceleration bound of the arc.
    assert _curve_speed(path, entry, 10.0, config, None) == pytest.approx(np.sqrt(config.a_lat_max * 60.0), rel=0.02)
