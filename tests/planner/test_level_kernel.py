"""The level kernel's blocks: evaluating a level in blocks of candidates changes no decision.

Float results may differ in the last bit between block sizes (XLA:CPU's code for a loop over the candidate
axis depends on its length); masks and collision steps are exact."""
from __future__ import annotations

import numpy as np
from scenes import lane_pose, straight_prediction, view_of

from ffjax.collision import ObstacleWindow
from ffjax.planner import DEFAULT_LEVELS, LevelParams, PlannerConfig, StreamContext, prediction_window
from ffjax.planner._kernels import HEADWAY, block_size, evaluate_level
from ffjax.sampling import FrenetStart, PathTable
from ffjax.world import to_frenet


def test_block_size_divides_and_falls_back_to_one_block():
    assert block_size(12000, 2048) == 2000
    assert block_size(864, 2048) == 864
    assert block_size(864, 100) == 96
    assert block_size(2 * 4099, 2048) == 2 * 4099          # only tiny divisors: one block per start
    for n, limit in ((12000, 2048), (5000, 1024), (864, 100), (37056, 2048)):
        c = block_size(n, limit)
        assert n % c == 0 and (c <= limit or c == n)


def _level_inputs(cfg: PlannerConfig):
    """Two starts (the root and one 30 m on, chained at the grid horizon), obstacles in the ego's lane and
    the left one, a conflict zone reserved for the chained start's first 2 s, as the planner builds them."""
    view, _ = view_of("overtake", 12.0)
    route = view.lanes.path
    path = PathTable.from_arrays(route.s, route.x, route.y, route.theta, route.kappa)
    root = to_frenet(route, view.ego)
    starts = [(root.s, root.ds, 0.0, root.l, 0.0, 0.0), (root.s + 30.0, 11.0, -0.5, 0.3, 0.1, 0.0)]
    stack = lambda rows: np.asarray(rows, np.float32).T  # noqa: E731
    start = FrenetStart(*stack(starts))
    contexts = [StreamContext.create(s0=float(s), v0=float(v), lane_l=0.0, left_l=3.5, has_left=True,
                                     v_desired=view.v_desired, leader_s=float(s) + 25.0, leader_v=4.0,
                                     has_leader=True) for s, v, *_ in starts]
    ctx = StreamContext(**{k: np.stack([np.asarray(getattr(c, k)) for c in contexts])
                           for k in vars(contexts[0])})
    poses = [lane_pose(view.lanes, root.s + d, lane) for d, lane in ((25.0, "init"), (10.0, "left"),
                                                                       (60.0, "init"))]
    pred = straight_prediction(poses, [4.0, 14.0, 6.0])
    steps = cfg.sampling.num_steps + cfg.brake_steps

    def window(first_step):
        xy, yaw = prediction_window(pred, first_step, steps)
        return ObstacleWindow(xy, yaw, pred.prob.astype(np.float32), pred.length.astype(np.float32),
                              pred.width.astype(np.float32))

    zone_start = root.s + 90.0
    params = LevelParams.of(cfg, 2.3, 2, zone=(zone_start, zone_start + 15), stop_line=zone_start - 1.0,
                            stop_decel=[2.0, 4.0], reserved_from=[np.inf, 0.0], reserved_until=[3.0, 2.0])
    horizon = round(cfg.sampling.grid_horizon / cfg.sampling.dt)
    return (cfg.nominal_sampling, cfg.collision, path, start, ctx, window(0), window(horizon), params)


def test_blocks_change_no_decision():
    cfg = PlannerConfig()
    level = DEFAULT_LEVELS[1]
    args = _level_inputs(cfg)
    kw = dict(level=level, streams=cfg.registry, brake_steps=cfg.brake_steps)
    n = level.size * len(cfg.registry)
    whole = evaluate_level(*args, **kw, block_limit=n)            # one block per start
    blocked = evaluate_level(*args, **kw, block_limit=100)        # 96 candidates a block, 9 per start
    assert block_size(n, 100) < n
    for name, value in vars(whole).items():
        got, want = np.asarray(getattr(blocked, name)), np.asarray(value)
        if want.dtype.kind == "f":
            np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-6, err_msg=name)
        else:
            np.testing.assert_array_equal(got, want, err_msg=name)
    first, steps = np.asarray(whole.first), cfg.sampling.num_steps + cfg.brake_steps
    # Not a vacuous comparison: some candidates of each start collide, some do not, some are infeasible.
    for b in range(2):
        rows = first[b * n:(b + 1) * n]
        assert (rows < steps).any() and (rows == steps).all(axis=1).any()
    assert np.asarray(whole.feasible).any() and not np.asarray(whole.feasible).all()
    # The chained start is tested against its own window: against the root's, its answers differ.
    root_only = evaluate_level(*args[:6], args[5], args[7], **kw)
    assert not np.array_equal(np.asarray(root_only.first)[n:], first[n:])
    np.testing.assert_array_equal(np.asarray(root_only.first)[:n], first[:n])


def test_headway_is_the_mean_relative_shortfall_behind_the_leader_in_its_lane():
    """``_headway_stage`` against a loop: a leader 20 m ahead (bumper gap) at 5 m/s; the ego keeps 5 m/s
    (gap stays 20 m > 2 + 1·5: no shortfall), keeps 10 m/s (the gap closes, the shortfall grows), or keeps
    10 m/s while moving 3.5 m over into the next lane (counted only while within 1 m of its lane centre);
    a start without a leader has none."""
    import types

    from ffjax.planner._kernels import HEADWAY_LANE_HALF, _headway_stage
    t = 0.2 * np.arange(26, dtype=np.float32)
    s = np.stack([5.0 * t, 10.0 * t, 10.0 * t])[None]                          # [1,3,S]
    ds = np.stack([np.full_like(t, 5.0), np.full_like(t, 10.0), np.full_like(t, 10.0)])[None]
    lane_move = 3.5 * np.clip(t / 8.0, 0.0, 1.0)                              # leaves the lane at 2.3 s
    l = np.stack([0 * t, 0 * t, lane_move])[None]   # noqa: E741
    cand = types.SimpleNamespace(s=s, ds=ds, l=l)
    params = types.SimpleNamespace(dt=np.float32(0.2), headway=np.asarray(HEADWAY, np.float32))
    for has_leader in (True, False):
        ctx = types.SimpleNamespace(leader_s=np.array([20.0], np.float32), leader_v=np.array([5.0], np.float32),
                                    has_leader=np.array([has_leader]), lane_l=np.array([0.0], np.float32))
        got = np.asarray(_headway_stage(cand, ctx, params))[0]
        want = []
        for i in range(3):
            short = []
            for k in range(len(t)):
                gap = 20.0 + 5.0 * t[k] - s[0, i, k]
                need = HEADWAY[0] + HEADWAY[1] * ds[0, i, k]
                behind = has_leader and abs(l[0, i, k]) < HEADWAY_LANE_HALF
                short.append(min(max(1.0 - gap / need, 0.0), 1.0) if behind else 0.0)
            want.append(np.mean(short))
        np.testing.assert_allclose(got, want, atol=1e-6)
        if has_leader:
            assert got[0] == 0.0 and got[1] > 0.2 and 0.0 < got[2] < got[1]
        else:
            assert (got == 0.0).all()
