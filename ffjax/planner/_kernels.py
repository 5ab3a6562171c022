"""The planner's jit-compiled pieces.

``evaluate_level`` is one call per planning level: build every start's stream grids, sample them,
add the braking tail, and test all footprints against the prediction windows, returning only the
per-candidate scalars the certification needs (a ``LevelResult``: cost, masks, first collision step).
It runs over blocks of at most ``BLOCK_CANDIDATES`` candidates of one start, one block after the other, so
that a block's ``[C,S]`` intermediates stay in the caches and the scratch memory stays small.
The handful of certified candidates is then re-sampled by ``resample_picks`` for their full
trajectories, so the ``[N,S]`` arrays of thousands of candidates are never written out.

Shapes: B starts (the first is the root, the rest chained starts), N candidates per start (the
registry's streams of ``LevelGrid.size`` each, in registry order), S grid steps, E braking steps,
M obstacles, P picks.
"""
from __future__ import annotations

import dataclasses
import functools
import types
from collections.abc import Callable
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.typing import ArrayLike

from ffjax._typing import HostOrDevice
from ffjax.collision import ObstacleWindow, check_collisions, fusion_barrier
from ffjax.sampling import MASK_NAMES, Candidates, FrenetStart, path_at, sample_candidates

from ._streams import MARGINS, stream_grids

if TYPE_CHECKING:
    from ._config import PlannerConfig

__all__ = ["BLOCK_CANDIDATES", "KernelStage", "LevelParams", "LevelResult", "block_size", "evaluate_level",
           "level_stages", "resample_picks", "stopping_distance", "TRAJECTORY_FIELDS"]

MAX_HEADING_TAN = 0.27          # tan(15°)
TRAJECTORY_FIELDS = ("x", "y", "yaw", "v", "a", "kappa", "s", "ds", "dds", "l", "dl", "ddl")
#: The ``Candidates`` fields the level kernel reads after sampling.
_CONSUMED = ("x", "y", "yaw", "s", "ds", "dds", "l", "dl", "v", "a", "kappa", "cost", "T", "feasible") + MASK_NAMES
END_FIELDS = ("T", "cost", "end_s", "end_ds", "end_dds", "end_l", "end_dl", "end_ddl", "end_x", "end_y", "end_yaw")


@struct.dataclass
class LevelParams:
    """The traced scalars of one level's call (float32).

    Attributes:
        dt: grid step, s.
        decel: deceleration of the braking tail after the grid, m/s².
        a_lat_max: bound on |v²κ|, m/s².
        zone: ``[2]`` arclength range (start, end) of the conflict zone, m ((inf, inf) where none).
        ego_half: half the ego length, m.
        stop_line, stop_decel, stop_jerk: while the conflict zone is reserved, the ego must be able to stop with
            its front before ``stop_line`` (m along the route) at ``stop_decel`` (``[B]``, per start) m/s² (inf
            where there is no zone), reached from its acceleration at ``stop_jerk`` m/s³ (``stopping_distance``).
        reserved_from, reserved_until: ``[B]`` the first and last time (s from each start) at which the zone is
            reserved (inf, -inf: never).
        comfort: ``[5]`` the comfort bounds (acceleration, deceleration, |lateral acceleration| m/s²,
            |longitudinal jerk|, |lateral jerk| m/s³) a candidate's ``discomfort`` is measured against
            (inf: every candidate is comfortable).
        headway: ``[2]`` the following distance behind the start's leader: standstill gap m, time gap s
            (``_headway_stage``).
    """

    dt: ArrayLike
    decel: ArrayLike
    a_lat_max: ArrayLike
    zone: HostOrDevice
    ego_half: ArrayLike
    stop_line: ArrayLike
    stop_decel: HostOrDevice
    stop_jerk: ArrayLike
    reserved_from: HostOrDevice
    reserved_until: HostOrDevice
    comfort: HostOrDevice
    headway: HostOrDevice

    @classmethod
    def of(cls, config: PlannerConfig, ego_half: float, num_starts: int, *, zone=None, stop_line: float = np.inf,
           stop_decel=None, reserved_from=None, reserved_until=None) -> LevelParams:
        """One level call's params: the grid step, braking tail, a_lat_max, stop jerk and comfort bounds from
        ``config``, ``HEADWAY``, ``ego_half`` (m) and the conflict-zone fields (``[B]`` each, ``num_starts`` = B),
        which default to "no zone, nothing reserved"."""
        per_start = lambda value, default: np.asarray(  # noqa: E731
            np.full(num_starts, default) if value is None else value, np.float32)
        return cls(dt=np.float32(config.sampling.dt), decel=np.float32(config.brake_decel),
                   a_lat_max=np.float32(config.a_lat_max),
                   zone=np.asarray((np.inf, np.inf) if zone is None else zone, np.float32),
                   ego_half=np.float32(ego_half), stop_line=np.float32(stop_line),
                   stop_decel=per_start(stop_decel, np.inf), stop_jerk=np.float32(config.reservation_stop_jerk),
                   reserved_from=per_start(reserved_from, np.inf), reserved_until=per_start(reserved_until, -np.inf),
                   comfort=np.asarray(config.comfort_bounds, np.float32), headway=np.asarray(HEADWAY, np.float32))


@struct.dataclass
class LevelResult:
    """What certification needs of every candidate of a level, all ``[B·N]`` (start-major, then the
    registry's streams in order) unless noted.

    Attributes:
        cost, T: the cost J and the horizon, s.
        feasible: sampler masks, |v²κ| ≤ a_lat_max and no sideways motion (|l̇| ≤ tan 15°·ṡ + 0.01).
        zone_ok: the braking tail does not come to rest inside the conflict zone.
        discomfort: how far the candidate's grid exceeds the comfort bounds: the largest ratio of an OPM
            quantity to its bound, minus 1, clipped at 0 (0 = comfortable; see ``_comfort_stage``).
        headway: how far the candidate falls short of the following distance behind its start's leader, the
            mean over the grid of the relative shortfall (0 = keeps it; see ``_headway_stage``).
        in_lane: the candidate keeps its centre within ``HEADWAY_LANE_HALF`` of its start's lane centre over
            the grid (and so over the braking tail, which holds l): an obstacle behind it in that lane can
            only run into it from behind.
        l_end: the lateral offset the candidate's grid ends at (its ``EndGrid.l_end``), m.
        first: ``[B·N, M]`` int32 first colliding step of grid + tail (S+E where none).
        rejected: ``[len(MASK_NAMES)]`` int32, how many candidates each sampler mask rejects.
    """

    cost: jax.Array
    T: jax.Array
    feasible: jax.Array
    zone_ok: jax.Array
    discomfort: jax.Array
    headway: jax.Array
    in_lane: jax.Array
    l_end: jax.Array
    first: jax.Array
    rejected: jax.Array


def _footprint_with_brake_tail(cand: Candidates | types.SimpleNamespace, path, dt, decel, steps: int):
    """Footprint centres ``[..., S+E]``: the grid, then braking at ``decel`` along the path holding l."""
    s_last, v_last, l_last = cand.s[..., -1:], jnp.maximum(cand.ds[..., -1:], 0.0), cand.l[..., -1:]
    tau = dt * jnp.arange(1, steps + 1, dtype=jnp.float32)
    t_stop = v_last / decel
    travelled = jnp.where(tau < t_stop, v_last * tau - 0.5 * decel * tau ** 2, 0.5 * v_last * t_stop)
    ref = path_at(path, s_last + travelled)
    x = jnp.concatenate([cand.x, ref.x - l_last * ref.sin_theta], axis=-1)
    y = jnp.concatenate([cand.y, ref.y + l_last * ref.cos_theta], axis=-1)
    yaw = jnp.concatenate([cand.yaw, jnp.broadcast_to(cand.yaw[..., -1:], travelled.shape)], axis=-1)
    return x, y, yaw, s_last[..., 0] + travelled[..., -1]


def _sample_stage(sampling, path, starts: FrenetStart, contexts, *, level, streams) -> Candidates:
    """Stage 1: every start's stream grids, sampled (``[B,N,...]``)."""
    return jax.vmap(lambda st, ctx: sample_candidates(sampling, path, st, stream_grids(ctx, level, streams),
                                                      check=False))(starts, contexts)


def _consumed_samples(sampling, path, starts: FrenetStart, contexts, *, level, streams) -> dict:
    """Stage 1 reduced to the ``Candidates`` fields the later stages read (``_CONSUMED``)."""
    cand = _sample_stage(sampling, path, starts, contexts, level=level, streams=streams)
    return {k: getattr(cand, k) for k in _CONSUMED}


def stopping_distance(v, a, jerk, decel, xp=jnp):
    """Distance (m) to rest from speed ``v`` (m/s, clipped at 0) and acceleration ``a`` (m/s²) when the
    deceleration ramps from ``a`` to ``decel`` (> 0) at ``jerk`` m/s³ and then holds (a start braking harder
    than ``decel`` holds ``decel`` at once); ``jerk`` = inf: v²/(2·decel). Elementwise; ``xp`` = jnp or numpy."""
    v = xp.maximum(v, 0.0)
    jerk = xp.minimum(jerk, 1e6)                    # inf: a step (τ = 0), without inf·0 below
    tau = xp.maximum(a + decel, 0.0) / jerk
    v_tau = v + tau * (a - 0.5 * jerk * tau)
    d_tau = tau * (v + tau * (0.5 * a - jerk * tau / 6.0))
    t_rest = (a + xp.sqrt(a * a + 2.0 * jerk * v)) / jerk          # at rest before the ramp ends
    d_rest = t_rest * (v + t_rest * (0.5 * a - jerk * t_rest / 6.0))
    return xp.where(v_tau >= 0.0, d_tau + v_tau * v_tau / (2.0 * decel), d_rest)


def _mask_stage(cand: Candidates | types.SimpleNamespace, s_rest, params: LevelParams):
    """Stage 2: the planner's own masks, ``lat_ok`` and ``zone_ok`` ``[B,N]``.

    ``lat_ok`` also holds the stopping invariant before a reserved conflict zone: at every step while the
    zone is reserved, unless the ego's rear has left the zone (it went first, before the reservation), its
    front is before ``stop_line`` with its ``stopping_distance`` at ``stop_decel`` (ramped at ``stop_jerk``)
    within the gap to it, so that a reservation that grows (a prediction that changes) never finds the ego
    too close to stop."""
    zone, half = params.zone, params.ego_half
    steps = cand.s.shape[-1]
    t = params.dt * jnp.arange(steps, dtype=jnp.float32)
    gap = params.stop_line - (cand.s + half)
    stoppable = (gap >= 0.0) & (stopping_distance(cand.ds, cand.dds, params.stop_jerk, params.stop_decel[:, None, None])
                                <= gap)
    reserved = (t[None, None, :] >= params.reserved_from[:, None, None]) \
        & (t[None, None, :] <= params.reserved_until[:, None, None]) & (cand.s - half < zone[1])
    lat_ok = jnp.all((jnp.abs(cand.v ** 2 * cand.kappa) <= params.a_lat_max)
                     & (jnp.abs(cand.dl) <= MAX_HEADING_TAN * jnp.maximum(cand.ds, 0.0) + 0.01)
                     & (stoppable | ~reserved), axis=-1)
    zone_ok = (s_rest + half <= zone[0]) | (s_rest - half >= zone[1])
    return lat_ok, zone_ok


def _comfort_stage(cand: Candidates | types.SimpleNamespace, params: LevelParams):
    """Stage 2b: ``discomfort`` ``[B,N]`` of each candidate's grid (the braking tail is not driven).

    The quantities are the judge's (``ffjax.sim._opm``) on the planner grid: tangential acceleration a,
    lateral acceleration v²κ, and their step-to-step differences over dt as jerks. The step from t = 0
    counts, so a re-plan that steps the acceleration at the seam is uncomfortable. Forward differences
    bound the judge's central ones, so a comfortable plan followed for one cycle stays comfortable."""
    lat = cand.v ** 2 * cand.kappa
    lon_jerk = jnp.abs(jnp.diff(cand.a, axis=-1)) / params.dt
    lat_jerk = jnp.abs(jnp.diff(lat, axis=-1)) / params.dt
    bound = params.comfort
    ratio = jnp.stack([jnp.max(cand.a, axis=-1) / bound[0], jnp.max(-cand.a, axis=-1) / bound[1],
                       jnp.max(jnp.abs(lat), axis=-1) / bound[2], jnp.max(lon_jerk, axis=-1) / bound[3],
                       jnp.max(lat_jerk, axis=-1) / bound[4]])
    return jnp.maximum(jnp.max(ratio, axis=0) - 1.0, 0.0)


#: m: a candidate whose offset is within this of its start's lane centre is still behind that lane's leader
HEADWAY_LANE_HALF = 1.0
#: ``LevelParams.headway``: the following distance the streams' margins set (standstill gap m, time gap s)
HEADWAY = (MARGINS.yield_gap, MARGINS.follow_time_gap)


def _headway_stage(cand: Candidates | types.SimpleNamespace, ctx, params: LevelParams):
    """Stage 2c: ``headway`` ``[B,N]``, the mean over the grid of max(0, 1 − gap/need) while the candidate is
    in its start's lane behind the leader: gap = the bumper gap to the leader (at its speed: ``ctx.leader_s``
    is where the ego's centre would touch it), need = ``headway[0]`` + ``headway[1]``·ṡ. The collision test
    keeps only the 0.5 m margin: a cost for following closer makes the ego hang back like a driver, which
    also leaves room to pull out and pass."""
    steps = cand.s.shape[-1]
    t = params.dt * jnp.arange(steps, dtype=jnp.float32)
    gap = ctx.leader_s[:, None, None] + ctx.leader_v[:, None, None] * t - cand.s
    need = params.headway[0] + params.headway[1] * jnp.maximum(cand.ds, 0.0)
    behind = ctx.has_leader[:, None, None] & (jnp.abs(cand.l - ctx.lane_l[:, None, None]) < HEADWAY_LANE_HALF)
    short = jnp.where(behind, jnp.clip(1.0 - gap / need, 0.0, 1.0), 0.0)
    return jnp.mean(short, axis=-1)


def _collision_stage(collision, x, y, yaw, root_window: ObstacleWindow, chain_window: ObstacleWindow, n: int):
    """Stage 4: first colliding steps ``[B·N, M]``; the first ``n`` footprints (the root start's) against the
    root window, the rest against the chained one."""
    first = [check_collisions(collision, x[:n], y[:n], yaw[:n], root_window).first_collision_step]
    if x.shape[0] > n:
        first.append(check_collisions(collision, x[n:], y[n:], yaw[n:], chain_window).first_collision_step)
    return jnp.concatenate(first)


def _flat(a):
    """``[B,N,...]`` -> ``[B·N,...]``."""
    return a.reshape((-1,) + a.shape[2:])


#: LevelParams fields with one value per start (``[B]``)
PER_START_PARAMS = ("stop_decel", "reserved_from", "reserved_until")

#: Largest block of candidates (of one start) the level kernel evaluates at a time. A block's ``[C,S]``
#: intermediates stay in the caches, and the kernel's scratch buffer stays well under glibc's 32 MiB cap on
#: its mmap threshold: above it every call maps fresh pages and faults each one in (the 12 000-candidate
#: dense level faulted ~9 000 pages per call, a third of its time).
BLOCK_CANDIDATES = 2048


def block_size(n: int, limit: int = BLOCK_CANDIDATES) -> int:
    """C: the largest divisor of ``n`` (candidates per start) that is at most ``limit``; ``n`` itself if
    ``n`` ≤ limit or if no divisor lies above limit / 8 (a start's candidates in one block, rather than
    many tiny blocks)."""
    c = max(c for c in range(1, min(n, limit) + 1) if n % c == 0)
    return c if c == n or 8 * c > limit else n


def _evaluate_block(sampling, collision, path, start: FrenetStart, grid, window: ObstacleWindow,
                    params: LevelParams, ctx, brake_steps: int):
    """``evaluate_level`` on one block: ``C`` candidates of one start (``start`` scalars, ``grid`` ``[C]``,
    ``params``' per-start fields and the start's stream context ``ctx`` ``[1]``); returns the ``LevelResult``
    fields ``[C]`` (``first`` ``[C,M]``) and the per-mask rejection counts of the block."""
    sample = lambda sp, p, st, g: {k: getattr(c, k) for c in [sample_candidates(sp, p, st, g, check=False)]  # noqa: E731
                                   for k in _CONSUMED}
    # Materialize the sampler's [C,S] outputs once: fused, XLA:CPU recomputes them inside the braking tail,
    # the masks and the collision test.
    fields = fusion_barrier(sample, params.dt == params.dt, sampling, path, start, grid)
    cand = _as_candidates({k: v[None] for k, v in fields.items()})           # [1,C,...]: the stages' [B,N,...]
    x, y, yaw, s_rest = _footprint_with_brake_tail(cand, path, params.dt, params.decel, brake_steps)
    lat_ok, zone_ok = _mask_stage(cand, s_rest, params)
    discomfort = _comfort_stage(cand, params)
    headway = _headway_stage(cand, ctx, params)
    in_lane = jnp.all(jnp.abs(cand.l - ctx.lane_l[:, None, None]) < HEADWAY_LANE_HALF, axis=-1)
    first = check_collisions(collision, x[0], y[0], yaw[0], window).first_collision_step
    rejected = jnp.stack([jnp.sum(~fields[m], dtype=jnp.int32) for m in MASK_NAMES])
    return (fields["cost"], fields["T"], (cand.feasible & lat_ok)[0], zone_ok[0], discomfort[0], headway[0],
            in_lane[0], first), rejected


@functools.partial(jax.jit, static_argnames=("level", "streams", "brake_steps", "block_limit"))
def evaluate_level(sampling, collision, path, starts: FrenetStart, contexts, root_window: ObstacleWindow,
                   chain_window: ObstacleWindow, params: LevelParams, *, level, streams, brake_steps: int,
                   block_limit: int = BLOCK_CANDIDATES) -> LevelResult:
    """Sample, filter and collision-test every candidate of one level.

    The B·N candidates are evaluated in blocks of ``block_size(N, block_limit)`` candidates of one start
    each, one after the other (``lax.map``); every candidate's numbers are its own, so blocking changes no
    decision (floats may differ in the last bit between block sizes: XLA:CPU's code for a loop over the
    candidate axis depends on its length; levels of at most ``BLOCK_CANDIDATES`` per start are one block each).

    Args:
        root_window, chain_window: the prediction over the S+E steps from t = 0 (the root start is
            tested against it) and from the grid horizon on (the chained starts).
        params: the level's traced scalars.
        level, streams: the ``LevelGrid`` and the stream registry (static: they fix the shapes).
    """
    grids = jax.vmap(lambda ctx: stream_grids(ctx, level, streams))(contexts)          # [B,N]
    num_starts, n = grids.T.shape
    c = block_size(n, block_limit)
    per_start = n // c
    block_grids = jax.tree.map(lambda a: a.reshape((num_starts * per_start, c)), grids)
    block_start = jnp.repeat(jnp.arange(num_starts, dtype=jnp.int32), per_start)

    def block(xs):
        b, grid = xs
        start = jax.tree.map(lambda a: a[b], starts)
        window = jax.tree.map(lambda r, ch: jnp.where(b == 0, r, ch), root_window, chain_window)
        prm = dataclasses.replace(params, **{k: getattr(params, k)[b][None] for k in PER_START_PARAMS})
        ctx = jax.tree.map(lambda a: a[b][None], contexts)
        return _evaluate_block(sampling, collision, path, start, grid, window, prm, ctx, brake_steps)

    (cost, T, feasible, zone_ok, discomfort, headway, in_lane, first), rejected = jax.lax.map(
        block, (block_start, block_grids))
    flat = lambda a: a.reshape((num_starts * n,) + a.shape[2:])  # noqa: E731
    return LevelResult(cost=flat(cost), T=flat(T), feasible=flat(feasible), zone_ok=flat(zone_ok),
                       discomfort=flat(discomfort), headway=flat(headway), in_lane=flat(in_lane),
                       l_end=grids.l_end.reshape(-1), first=flat(first), rejected=jnp.sum(rejected, axis=0))


@functools.partial(jax.jit, static_argnames=("level", "streams"))
def resample_picks(sampling, path, starts: FrenetStart, contexts, flat_index, *, level, streams):
    """Full trajectories ``[P,S]`` and end states ``[P]`` of the candidates at ``flat_index`` (into B·N)."""
    grids = jax.vmap(lambda ctx: stream_grids(ctx, level, streams))(contexts)
    n = grids.T.shape[1]
    b, i = flat_index // n, flat_index % n
    start = jax.tree.map(lambda a: a[b], starts)
    grid = jax.tree.map(lambda a: a[b, i], grids)
    one = lambda st, g: sample_candidates(sampling, path, st, jax.tree.map(lambda a: a[None], g), check=False)  # noqa: E731
    # One pick after the other, not vmapped: each pick's start stays unbatched, so the sampler's per-start
    # lax.cond (the low-speed lateral form) stays a conditional. Under vmap it became a select whose two forms
    # XLA fused into every consumer: this kernel's compilation grew from 16-18 s to 23-24 s (DEU_A9-2_1's
    # six levels); the loop costs ~0.1-0.2 ms a call.
    cand = jax.lax.map(lambda pick: one(*pick), (start, grid))
    out = {k: getattr(cand, k)[:, 0] for k in TRAJECTORY_FIELDS + END_FIELDS}
    return out


# -- the level kernel's stages, one jit each (for the roofline of ``experiments/bench_cycle.py``) ---------
def _as_candidates(fields: dict) -> types.SimpleNamespace:
    """The consumed ``Candidates`` fields as an attribute namespace (what the later stages read)."""
    return types.SimpleNamespace(**fields)


@dataclasses.dataclass(frozen=True)
class KernelStage:
    """One stage of the level kernel, for timing and cost analysis.

    Attributes:
        name: the stage ("sampling", "braking tail", "masks", "collision", "fused level").
        fn, args: the jitted function and the arguments it is timed on (``fn(*args)``).
        cost_fn, cost_args, cost_repeats: what XLA's cost analysis is run on and how many times it runs
            per call of ``fn``: the fused kernel loops over its blocks (``lax.map``), and XLA counts a loop's
            body once, so its cost is one block's times the number of blocks.
    """

    name: str
    fn: Callable
    args: tuple
    cost_fn: Callable
    cost_args: tuple
    cost_repeats: int = 1


def level_stages(sampling, collision, path, starts: FrenetStart, contexts, root_window: ObstacleWindow,
                 chain_window: ObstacleWindow, params: LevelParams, *, level, streams, brake_steps: int
                 ) -> list[KernelStage]:
    """``evaluate_level``'s four stages as separate jit calls, each on the previous stage's (materialized)
    outputs over the whole level (sampling, braking tail, masks and collision), then the fused
    ``evaluate_level`` itself. Same arguments as ``evaluate_level``; runs each stage once to produce the next
    one's inputs. For cost analysis and timing only (the planner calls the fused kernel).
    """
    sample = jax.jit(functools.partial(_consumed_samples, level=level, streams=streams))
    tail = jax.jit(lambda c, p, prm: _footprint_with_brake_tail(_as_candidates(c), p, prm.dt, prm.decel,
                                                                brake_steps))
    masks = jax.jit(lambda c, s_rest, prm: (_mask_stage(_as_candidates(c), s_rest, prm),
                                            _comfort_stage(_as_candidates(c), prm)))
    collide = jax.jit(lambda col, x, y, yaw, rw, cw, n_root: _collision_stage(
        col, _flat(x), _flat(y), _flat(yaw), rw, cw, n_root), static_argnums=6)
    fused = jax.jit(lambda *a: evaluate_level(*a, level=level, streams=streams, brake_steps=brake_steps))
    args_sample = (sampling, path, starts, contexts)
    cand = sample(*args_sample)
    args_tail = (cand, path, params)
    x, y, yaw, s_rest = tail(*args_tail)
    args_masks = (cand, s_rest, params)
    args_collide = (collision, x, y, yaw, root_window, chain_window, cand["T"].shape[1])
    args_fused = (sampling, collision, path, starts, contexts, root_window, chain_window, params)
    # One block of the fused kernel: the root start's first block_size(N) candidates.
    grids = jax.vmap(lambda ctx: stream_grids(ctx, level, streams))(contexts)
    num_starts, n = grids.T.shape
    c = block_size(n)
    first_start = jax.tree.map(lambda a: a[0], starts)
    first_params = dataclasses.replace(params, **{k: getattr(params, k)[:1] for k in PER_START_PARAMS})
    block = jax.jit(functools.partial(_evaluate_block, brake_steps=brake_steps))
    args_block = (sampling, collision, path, first_start, jax.tree.map(lambda a: a[0, :c], grids), root_window,
                  first_params, jax.tree.map(lambda a: a[:1], contexts))
    plain = lambda name, fn, args: KernelStage(name, fn, args, fn, args)  # noqa: E731
    return [plain("sampling", sample, args_sample), plain("braking tail", tail, args_tail),
            plain("masks", masks, args_masks), plain("collision", collide, args_collide),
            KernelStage("fused level", fused, args_fused, block, args_block, num_starts * (n // c))]
