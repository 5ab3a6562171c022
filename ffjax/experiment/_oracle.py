"""Comfort oracle: does *any* safe plan keep the ego within an OPM class's bounds, given the true future?

The ego follows its route's reference path in the Frenet frame: longitudinally a jerk-piecewise-constant
profile on the judge's 0.2 s grid from the episode's start (s0 = projection of the ego start, ds/dt =
``episode.ego_speed``, d²s/dt² = 0); laterally l = 0 on the intersections, and on the overtake one
quintic lane change to the left neighbour (width d, duration T in ``lane_change_durations``, starting on a
``lane_change_every`` grid) and one back (the goal lies on the ego's lane, so the return is needed), with
zero lateral speed/acceleration at both ends of each change.

Search: an exhaustive forward dynamic programme over time steps k ≤ time_limit / 0.2 on the discretised
state space (k, s bin, ds/dt bin, d²s/dt² (exact: the jerk choices put it on a lattice), lateral phase);
each step expands every kept state by every jerk choice (and lane-change start), keeps the candidates
that satisfy every constraint, and keeps one *actual* continuous state per cell (the one farthest
along). Every kept state is therefore reached by a real jerk sequence, so a profile the oracle returns is
exactly valid (it is re-simulated from the controls and can be re-judged); merging cells may lose
alternatives, so the oracle is **conservative**: "not solvable" means "not found at this discretisation".

Constraints, as the judge (``ffjax.sim``) computes them on the driven states every 0.2 s: the Cartesian
speed, tangential acceleration a and path curvature κ (``ffjax.world.to_cartesian``), a < acc, −a < dec,
|v²κ| < lat acc (each minus ``margin``); the judge's jerks are central differences of a and v²κ, so every
forward difference is bounded (which bounds the central ones too); v ≥ 0 throughout. Collisions: the
ego box (``EGO_VEHICLE``, centre on the path point, path heading) against every true obstacle box at
every 0.1 s step (the episode's ``JUDGE_DT``): on the intersections by a pre-computed blocked mask
``[0.1 s step, s]`` on a fine s grid with the ego box inflated by ``INFLATE`` (conservative lookup at the
nearest grid point); on the overtake by direct SAT with the same inflation. Goal: the ego centre in a
goal shape (the episode's test, pre-computed on the s grid; a state counts only when both neighbouring
grid points are inside), and where the set-up ``requires_passing``, the ego's rear ahead of that
obstacle's front at the goal step.

Default discretisation (``OracleGrid``): s bins 0.25 m, speed bins 0.1 m/s, 9 jerk choices evenly in
[−j, j] with j = bound − margin (so d²s/dt² lies on a lattice of 0.2·j/4 m/s²); 5 jerk choices missed the
comfortable left turn of seed 2 that 9 find (the turn's lateral-jerk bound is tight), finer s/v bins
did not. The overtake (more lateral phases, 200 steps) uses ``OVERTAKE_GRID``: s 1 m, speed 0.5 m/s,
3 jerk choices, lane-change starts every 2 s — coarser, so more conservative. The aggressive search
(for the record) runs on ``aggressive_grid`` (≤ 5 jerk choices, s ≥ 0.5 m, speed ≥ 0.2 m/s bins).
The overtake's passing rule is checked at the goal step only (the episode accepts a pass at any
earlier step; conservative).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ffjax.sim import OPM_THRESHOLDS, Episode
from ffjax.vehicle import EGO_VEHICLE
from ffjax.world import FrenetState, project, to_cartesian

__all__ = ["OracleBounds", "OracleGrid", "OracleProfile", "OracleResult", "COMFORT_BOUNDS", "AGGRESSIVE_BOUNDS",
           "OVERTAKE_GRID", "aggressive_grid", "default_grid", "solve_oracle", "blocked_mask", "box_gap",
           "dilate_in_time", "oracle_row"]

DT, JUDGE_DT = 0.2, 0.1           # s: the cycle (OPM sample) grid and the collision grid
INFLATE = 0.05                    # m added to the ego's half length and width in the collision tests
S_FINE = 0.05                     # m: s grid of the blocked mask and the goal test


@dataclass(frozen=True)
class OracleBounds:
    """OPM thresholds (strict) the profile must stay under, minus ``margin``: m/s², m/s³."""

    name: str
    acc: float
    dec: float
    lat_acc: float
    lon_jerk: float
    lat_jerk: float
    margin: float = 0.05

    @classmethod
    def of_class(cls, name: str, margin: float = 0.05) -> OracleBounds:
        return cls(name, *OPM_THRESHOLDS[name], margin=margin)


COMFORT_BOUNDS = OracleBounds.of_class("normal")
AGGRESSIVE_BOUNDS = OracleBounds.of_class("aggressive")


@dataclass(frozen=True)
class OracleGrid:
    """The discretisation: s and ds/dt bin sizes (m, m/s), jerk choices per bound, lane-change options."""

    s_bin: float = 0.25
    v_bin: float = 0.1
    jerk_levels: int = 9
    lane_change_durations: tuple[float, ...] = (6.0, 7.0, 8.0)
    lane_change_every: float = 1.0

    def jerks(self, bounds: OracleBounds) -> np.ndarray:
        return np.linspace(-1.0, 1.0, self.jerk_levels) * (bounds.lon_jerk - bounds.margin)


@dataclass(frozen=True)
class OracleProfile:
    """A found profile: samples every 0.2 s from t = 0 to the goal step (``[K+1]`` each) and the poses at
    every 0.1 s after t = 0 (``[2K,3]``: x, y, yaw), as the episode would log and judge them."""

    t: np.ndarray
    s: np.ndarray
    l: np.ndarray
    v: np.ndarray
    a: np.ndarray
    kappa: np.ndarray
    judge_t: np.ndarray
    judge_pose: np.ndarray


@dataclass(frozen=True)
class OracleResult:
    """``solvable``: a profile reaching the goal was found; ``goal_time`` (s, NaN if not) its earliest
    goal time at this discretisation; ``max_states``: the most states kept at one step."""

    bounds: str
    solvable: bool
    goal_time: float
    profile: OracleProfile | None
    max_states: int


OVERTAKE_GRID = OracleGrid(s_bin=1.0, v_bin=0.5, jerk_levels=3, lane_change_every=2.0)


def box_gap(ex, ey, eyaw, ehl, ehw, ox, oy, oyaw, ohl, ohw) -> np.ndarray:
    """Largest separating-axis gap between oriented boxes (centre, yaw, half extents; broadcast), m:
    > 0 iff disjoint."""
    dx, dy = ox - ex, oy - ey
    ca, sa, cb, sb = np.cos(eyaw), np.sin(eyaw), np.cos(oyaw), np.sin(oyaw)
    d1, d2 = dx * ca + dy * sa, dy * ca - dx * sa
    c, s = np.abs(ca * cb + sa * sb), np.abs(ca * sb - sa * cb)
    cs, ss = ca * cb + sa * sb, ca * sb - sa * cb
    g1 = np.abs(d1) - (ehl + ohl * c + ohw * s)
    g2 = np.abs(d2) - (ehw + ohl * s + ohw * c)
    g3 = np.abs(d1 * cs + d2 * ss) - (ohl + ehl * c + ehw * s)
    g4 = np.abs(d2 * cs - d1 * ss) - (ohw + ehl * s + ehw * c)
    return np.maximum(np.maximum(g1, g2), np.maximum(g3, g4))


def _obstacle_boxes(episode: Episode, times: np.ndarray) -> np.ndarray:
    """``[M,len(times),5]`` true obstacle centre x, y, yaw and half length, half width."""
    rows = [np.stack([np.interp(times, tr.t, tr.x), np.interp(times, tr.t, tr.y), np.interp(times, tr.t, tr.yaw),
                      np.full(len(times), tr.length / 2), np.full(len(times), tr.width / 2)], -1)
            for tr in episode.tracks]
    return np.stack(rows) if rows else np.zeros((0, len(times), 5))


def _collides(boxes_t: np.ndarray, x, y, yaw, inflate: float = INFLATE) -> np.ndarray:
    """Whether ego boxes at (x, y, yaw) (any shape) touch any obstacle box of ``boxes_t`` ``[M,5]``."""
    hit = np.zeros(np.shape(x), bool)
    for ob in boxes_t:
        hit |= box_gap(x, y, yaw, EGO_VEHICLE.length / 2 + inflate, EGO_VEHICLE.width / 2 + inflate, *ob) <= 0.0
    return hit


def blocked_mask(episode: Episode, s_grid: np.ndarray, times: np.ndarray, inflate: float = INFLATE) -> np.ndarray:
    """``[len(times), len(s_grid)]``: the ego box on the route's centre line at s (path heading) touches a
    true obstacle box at that time (ego half extents inflated by ``inflate``)."""
    x, y, yaw, _, _ = episode.lanes.path.interpolate(s_grid)
    boxes = _obstacle_boxes(episode, times)
    return np.stack([_collides(boxes[:, i], x, y, yaw, inflate) for i in range(len(times))]) \
        if len(times) else np.zeros((0, len(s_grid)), bool)


def dilate_in_time(blocked: np.ndarray, steps: int) -> np.ndarray:
    """``blocked`` ``[T, S]`` widened by ``steps`` time steps to each side: a cell is blocked when it was at
    any time within ``steps`` of it (a post-encroachment time gap of ``steps`` · the mask's step)."""
    if steps < 0:
        raise ValueError(f"dilate_in_time: steps must be >= 0, got {steps}")
    if steps == 0 or len(blocked) == 0:
        return blocked
    count = np.concatenate([np.zeros((1, blocked.shape[1]), np.int64), np.cumsum(blocked, axis=0)])
    i = np.arange(len(blocked))
    return (count[np.minimum(i + steps + 1, len(blocked))] - count[np.maximum(i - steps, 0)]) > 0


def _goal_mask(episode: Episode, s_grid: np.ndarray) -> np.ndarray:
    """Whether the route point at each s lies in a goal shape (the episode's ``_in_goal`` test)."""
    x, y, _, _, _ = episode.lanes.path.interpolate(s_grid)
    positions = (getattr(st, "position", None) for st in episode.setup.goal.state_list)
    shapes = [shape for shape in positions if shape is not None]
    return np.array([any(sh.contains_point(np.array([px, py])) for sh in shapes) for px, py in zip(x, y)])


def _quintic(u):
    """Normalised quintic q(u), q'(u), q''(u) with zero slope and curvature at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return 10 * u**3 - 15 * u**4 + 6 * u**5, 30 * u**2 - 60 * u**3 + 30 * u**4, 60 * u - 180 * u**2 + 120 * u**3


def _lateral_table(width: float | None, grid: OracleGrid):
    """Lateral phases and transitions. Returns ``lat [Z,3]`` (l, dl/dt, d²l/dt² at a phase's sample),
    ``trans [Z,O]`` (next phase per option, −1 = not allowed), ``half [Z,O,3]`` (lateral state half a step
    after leaving), ``starts [Z]`` (whether the options > 0 need a start step) and ``right [Z]`` (l = 0)."""
    lat = [[0.0, 0.0, 0.0]]
    if width is None:
        return (np.array(lat), np.zeros((1, 1), np.int64), np.zeros((1, 1, 3)), np.zeros(1, bool), np.ones(1, bool))
    ns = [round(T / DT) for T in grid.lane_change_durations]

    def state(sign, base, n, tau):
        q, q1, q2 = _quintic(tau / n)
        T = n * DT
        return [base + sign * width * q, sign * width * q1 / T, sign * width * q2 / T**2]
    index = {}
    for leg, (sign, base) in enumerate(((1.0, 0.0), (-1.0, width))):
        for c, n in enumerate(ns):
            for tau in range(1, n):
                index[(leg, c, tau)] = len(lat)
                lat.append(state(sign, base, n, tau))
        index[(leg, "idle")] = len(lat)
        lat.append([width, 0.0, 0.0] if leg == 0 else [0.0, 0.0, 0.0])
    Z, O = len(lat), 1 + len(ns)
    trans, half = np.full((Z, O), -1, np.int64), np.zeros((Z, O, 3))
    starts = np.zeros(Z, bool)
    trans[0, 0], half[0, 0] = 0, [0.0, 0.0, 0.0]
    for leg, (sign, base) in enumerate(((1.0, 0.0), (-1.0, width))):
        idle_from = 0 if leg == 0 else index[(0, "idle")]
        starts[idle_from] = True
        for c, n in enumerate(ns):
            first = index[(leg, c, 1)] if n > 1 else index[(leg, "idle")]
            trans[idle_from, 1 + c], half[idle_from, 1 + c] = first, state(sign, base, n, 0.5)
            for tau in range(1, n):
                z = index[(leg, c, tau)]
                trans[z, 0] = index[(leg, c, tau + 1)] if tau + 1 < n else index[(leg, "idle")]
                half[z, 0] = state(sign, base, n, tau + 0.5)
        z = index[(leg, "idle")]
        trans[z, 0], half[z, 0] = z, lat[z]
    right = np.abs(np.array(lat)[:, 0]) < 1e-12
    return np.array(lat), trans, half, starts, right


def _cartesian(path, s, sd, sdd, lat):
    st = to_cartesian(path, FrenetState(s=s, ds=sd, dds=sdd, l=lat[..., 0], dl=lat[..., 1], ddl=lat[..., 2]))
    return (np.asarray(st.x), np.asarray(st.y), np.asarray(st.yaw), np.asarray(st.v), np.asarray(st.a),
            np.asarray(st.kappa))


def _advance(s, sd, sdd, j, h):
    return s + sd * h + sdd * h**2 / 2 + j * h**3 / 6, sd + sdd * h + j * h**2 / 2, sdd + j * h


def _min_speed(sd, sdd, j):
    """Lowest ds/dt within one step of constant jerk ``j``."""
    end = sd + sdd * DT + j * DT**2 / 2
    t_star = np.where(j > 0, -sdd / np.where(j > 0, j, 1.0), -1.0)
    inside = (t_star > 0) & (t_star < DT)
    return np.minimum(np.minimum(sd, end), np.where(inside, sd + sdd * t_star + j * t_star**2 / 2, np.inf))


def solve_oracle(episode: Episode, bounds: OracleBounds = COMFORT_BOUNDS, grid: OracleGrid | None = None, *,
                 lane_change: bool | None = None, time_gap: float = 0.0) -> OracleResult:
    """Search a profile within ``bounds`` reaching the goal of ``episode`` without collision (module doc).

    ``lane_change`` (default: where the set-up ``requires_passing``) allows the lateral manoeuvre.
    ``time_gap`` (s, intersections only): the ego box at s must also stay clear of every obstacle for that long
    before and after (a post-encroachment time; 0 = touching only, which accepts passing a crossing car by
    a tenth of a second)."""
    path = episode.lanes.path
    grid = grid or default_grid(episode)
    if lane_change is None:
        lane_change = episode.setup.requires_passing is not None
    if time_gap < 0 or (time_gap > 0 and lane_change):
        raise ValueError(f"solve_oracle: time_gap must be >= 0 and is implemented for the intersections' blocked "
                         f"mask only (set-up {episode.setup.name!r}, lane_change={lane_change}), got {time_gap}")
    width = None
    if lane_change:
        if episode.lanes.left is None:
            raise ValueError(f"solve_oracle: set-up {episode.setup.name!r} has no left lane to change to")
        x0l, y0l = episode.lanes.left.x[0], episode.lanes.left.y[0]
        width = float(abs(project(path, x0l, y0l)[1]))
    lat_tab, trans, half, starts, right = _lateral_table(width, grid)
    jerks = grid.jerks(bounds)
    a_step = (jerks[1] - jerks[0]) * DT
    n_steps = int(round(episode.time_limit / DT))
    times = np.round(np.arange(2 * n_steps + 1) * JUDGE_DT, 6)
    boxes = _obstacle_boxes(episode, times)
    s0 = float(project(path, *episode.setup.ego_start[:2])[0])
    s_grid = np.arange(s0 - 1.0, path.s[-1] + 50.0, S_FINE)
    goal = _goal_mask(episode, s_grid)
    goal_ok = goal[:-1] & goal[1:]                          # both grid neighbours inside
    blocked = None if lane_change else dilate_in_time(blocked_mask(episode, s_grid, times),
                                                      int(round(time_gap / JUDGE_DT)))
    s_req = None
    if episode.setup.requires_passing is not None and episode.setup.requires_passing in episode.names:
        tr = episode.tracks[episode.names.index(episode.setup.requires_passing)]
        s_front = project(path, np.interp(times[::2], tr.t, tr.x), np.interp(times[::2], tr.t, tr.y))[0]
        s_req = s_front + tr.length / 2 + EGO_VEHICLE.length / 2
    every = max(int(round(grid.lane_change_every / DT)), 1)
    v0 = float(episode.ego_speed)
    _, _, _, _, _, k0 = _cartesian(path, np.array([s0]), np.array([v0]), np.zeros(1), lat_tab[[0]])
    # kept states: Frenet s, ds, dds, lateral phase, and the judge's a and v²κ at the last sample
    s, sd, sdd, z = np.array([s0]), np.array([v0]), np.zeros(1), np.zeros(1, np.int64)
    a_prev, lat_prev = np.zeros(1), np.array([v0**2 * float(k0[0])])
    history, max_states = [], 1
    J, O = len(jerks), trans.shape[1]

    def cell_index(sv):
        return np.clip(np.rint((sv - s_grid[0]) / S_FINE).astype(np.int64), 0, len(s_grid) - 1)
    for k in range(n_steps):
        opt = np.repeat(np.arange(O)[None], len(s), 0)
        allowed = trans[z[:, None], opt] >= 0
        if k % every != 0:
            allowed &= (opt == 0) | ~starts[z][:, None]
        parent, option = np.nonzero(allowed)
        parent, jerk = np.repeat(parent, J), np.tile(np.arange(J), len(parent))
        option = np.repeat(option, J)
        j = jerks[jerk]
        ps, psd, psdd = s[parent], sd[parent], sdd[parent]
        ns, nsd, nsdd = _advance(ps, psd, psdd, j, DT)
        nz = trans[z[parent], option]
        ok = (_min_speed(psd, psdd, j) >= 0.0)
        ms, msd, msdd = _advance(ps, psd, psdd, j, JUDGE_DT)
        x, y, yaw, v, a, kap = _cartesian(path, ns, np.maximum(nsd, 0.0), nsdd, lat_tab[nz])
        lat = v**2 * kap
        ok &= (a < bounds.acc - bounds.margin) & (-a < bounds.dec - bounds.margin) & (v >= 0.0)
        ok &= np.abs(lat) < bounds.lat_acc - bounds.margin
        ok &= np.abs(a - a_prev[parent]) / DT < bounds.lon_jerk - bounds.margin
        ok &= np.abs(lat - lat_prev[parent]) / DT < bounds.lat_jerk - bounds.margin
        if blocked is not None:
            ok &= ~blocked[2 * k + 1, cell_index(ms)] & ~blocked[2 * k + 2, cell_index(ns)]
        else:
            mx, my, myaw, _, _, _ = _cartesian(path, ms, np.maximum(msd, 0.0), msdd, half[z[parent], option])
            ok &= ~_collides(boxes[:, 2 * k + 1], mx, my, myaw) & ~_collides(boxes[:, 2 * k + 2], x, y, yaw)
        keep = np.flatnonzero(ok)
        if len(keep) == 0:
            return OracleResult(bounds.name, False, math.nan, None, max_states)
        # one state per cell (s bin, ds bin, dds lattice point, phase): the farthest along
        keep = keep[np.argsort(-ns[keep], kind="stable")]
        key = np.stack([np.floor(ns[keep] / grid.s_bin), np.floor(nsd[keep] / grid.v_bin),
                        np.rint(nsdd[keep] / a_step), nz[keep]], 1).astype(np.int64)
        _, first = np.unique(key, axis=0, return_index=True)
        keep = keep[first]
        s, sd, sdd, z = ns[keep], nsd[keep], nsdd[keep], nz[keep]
        a_prev, lat_prev = a[keep], lat[keep]
        history.append((parent[keep], jerk[keep], option[keep]))
        max_states = max(max_states, len(keep))
        gi = np.clip(np.floor((s - s_grid[0]) / S_FINE).astype(np.int64), 0, len(goal_ok) - 1)
        done = goal_ok[gi] & right[z]
        if s_req is not None:
            done &= s > s_req[k + 1]
        if done.any():
            best = int(np.flatnonzero(done)[0])
            profile = _replay(episode, history, best, jerks, trans, lat_tab, half, s0, v0)
            return OracleResult(bounds.name, True, round((k + 1) * DT, 6), profile, max_states)
    return OracleResult(bounds.name, False, math.nan, None, max_states)


def _replay(episode, history, last, jerks, trans, lat_tab, half, s0, v0) -> OracleProfile:
    """Re-simulate the control sequence that ends in state ``last`` of the final step."""
    controls = []
    for parent, jerk, option in reversed(history):
        controls.append((jerk[last], option[last]))
        last = parent[last]
    controls.reverse()
    path = episode.lanes.path
    s, sd, sdd, z = s0, v0, 0.0, 0
    frenet, judge = [(s, sd, sdd, lat_tab[0])], []
    for jerk, option in controls:
        j = jerks[jerk]
        judge.append((*_advance(s, sd, sdd, j, JUDGE_DT), half[z, option]))
        s, sd, sdd = _advance(s, sd, sdd, j, DT)
        z = int(trans[z, option])
        frenet.append((s, sd, sdd, lat_tab[z]))
        judge.append(frenet[-1])

    def carts(rows):
        arr = [np.array([r[i] for r in rows]) for i in range(4)]
        return _cartesian(path, arr[0], np.maximum(arr[1], 0.0), arr[2], arr[3]), arr
    (_, _, _, v, a, kap), arr = carts(frenet)
    (jx, jy, jyaw, _, _, _), _ = carts(judge)
    return OracleProfile(t=np.round(np.arange(len(frenet)) * DT, 6), s=arr[0], l=arr[3][:, 0], v=v, a=a,
                         kappa=kap, judge_t=np.round(np.arange(1, len(judge) + 1) * JUDGE_DT, 6),
                         judge_pose=np.stack([jx, jy, jyaw], 1))


def default_grid(episode: Episode) -> OracleGrid:
    """``OVERTAKE_GRID`` where the set-up needs a lane change, else ``OracleGrid()``."""
    return OVERTAKE_GRID if episode.setup.requires_passing is not None else OracleGrid()


def aggressive_grid(grid: OracleGrid) -> OracleGrid:
    """The record-only aggressive search's grid: at most 5 jerk choices, s bins ≥ 0.5 m, speed bins ≥ 0.2 m/s
    (its wider bounds reach many more states; coarser = more conservative)."""
    return dataclasses.replace(grid, s_bin=max(grid.s_bin, 0.5), v_bin=max(grid.v_bin, 0.2),
                               jerk_levels=min(grid.jerk_levels, 5))


def _grid_record(grid: OracleGrid) -> dict:
    return dict(s_bin=grid.s_bin, v_bin=grid.v_bin, jerk_levels=grid.jerk_levels,
                lane_change_durations=list(grid.lane_change_durations), lane_change_every=grid.lane_change_every)


def oracle_row(episode: Episode, grid: OracleGrid | None = None, *, time_gap: float = 0.0) -> dict:
    """One JSON row: the comfortable search of ``episode`` on ``grid`` (default: ``default_grid``) and the
    aggressive one on ``aggressive_grid(grid)``, both with ``time_gap`` (``solve_oracle``)."""
    grid = grid or default_grid(episode)
    comfort = solve_oracle(episode, COMFORT_BOUNDS, grid, time_gap=time_gap)
    aggressive = solve_oracle(episode, AGGRESSIVE_BOUNDS, aggressive_grid(grid), time_gap=time_gap)
    return dict(setup=episode.setup.name, seed=episode.seed, ego_speed=episode.ego_speed,
                comfortably_solvable=comfort.solvable, comfort_goal_time=comfort.goal_time,
                aggressive_solvable=aggressive.solvable, aggressive_goal_time=aggressive.goal_time,
                max_states=max(comfort.max_states, aggressive.max_states),
                grid=_grid_record(grid), aggressive_grid=_grid_record(aggressive_grid(grid)),
                margin=COMFORT_BOUNDS.margin, inflate=INFLATE, time_gap=time_gap)
