"""The batched sampler: polynomials → Frenet samples → Cartesian → masks → cost, in one jit."""
from __future__ import annotations

import dataclasses
import functools

import jax
import jax.core
import jax.numpy as jnp
import numpy as np
from flax import struct

from ffjax.sampling._config import SamplingConfig
from ffjax.sampling._fastmath import atan2
from ffjax.sampling._grid import EndGrid, FrenetStart
from ffjax.sampling._path import PathSample, PathTable, lookup, segment_table
from ffjax.sampling._poly import evaluate, jerk_integral, quartic_coefficients, quintic_coefficients
from ffjax.sampling._ramp import ramp_jerk_integral, ramp_profile, ramp_state

_FRENET = ("s", "ds", "dds", "ddds", "l", "dl", "ddl", "dddl")
_CARTESIAN = ("x", "y", "yaw", "v", "a", "kappa")
_TRACED_FIELDS = ("w_jerk", "w_time", "w_err", "a_max", "v_max", "kappa_max", "l_min", "l_max",
                  "reverse_tol", "v_stopped", "lat_jerk_target", "lat_duration_max", "kappa_min_speed",
                  "a_release_time", "lat_spatial_speed")
#: m/s²: how far inside ``a_max`` a ramp candidate's acceleration limit stays (``EndGrid.ramp_acc``)
RAMP_ACC_ROOM = 1e-3
#: m: a low-speed candidate (``SamplingConfig.lat_spatial_speed``) that drives less than this far moves no
#: further sideways than this much of its lateral change; one whose change is larger is infeasible (a sideways
#: move without forward motion has an unbounded curvature)
SPATIAL_MIN_TRAVEL = 1e-3
#: m/s: below this start speed the start's lateral slope dl/ds counts as 0 (the heading is lost in the noise)
SPATIAL_SLOPE_SPEED = 1e-3
#: largest |dl/ds| of a low-speed start (45°)
SPATIAL_MAX_SLOPE = 1.0
#: The constraint masks of `Candidates`, in the order reports list them; ``feasible`` is their AND.
MASK_NAMES = ("ok_acc", "ok_speed", "ok_curvature", "ok_forward", "ok_corridor", "ok_frame")


@struct.dataclass
class Candidates:
    """Every sampled candidate of one call. Float32 unless noted; SI units.

    Frenet samples are time derivatives; past T the motion continues at ṡ(T)
    with s̈ = s‴ = 0 (a ramp candidate, ``EndGrid.ramp_lon``, follows its profile over
    the whole grid; its ``coeff_lon`` is the unused quartic's); the lateral quintic runs to its own duration T_lat ≥ T
    (``SamplingConfig.lat_jerk_target``), past it l = l_end, l̇ = l̈ = l‴ = 0.
    End states ``end_*`` are at the longitudinal T, so with T_lat > T a lane
    change ends mid-way (``end_dl`` ≠ 0). Cartesian ``yaw`` is the
    direction of motion (continuous, not wrapped). Masks are ``[N]`` bool and
    are evaluated on the S grid points; ``feasible`` is their AND.
    """

    coeff_lon: jax.Array  # [N,6] s(t) = Σ c_k t^k, m/s^k
    coeff_lat: jax.Array  # [N,6] l(t), 0 ≤ t ≤ T_lat
    T: jax.Array  # [N] s, longitudinal horizon (the candidate's duration)
    T_lat: jax.Array  # [N] s, lateral duration ≥ T (== T with the default lat_jerk_target)
    t: jax.Array  # [S] s
    s: jax.Array  # [N,S] m
    ds: jax.Array  # [N,S] m/s
    dds: jax.Array  # [N,S] m/s²
    ddds: jax.Array  # [N,S] m/s³
    l: jax.Array  # [N,S] m  # noqa: E741
    dl: jax.Array  # [N,S] m/s
    ddl: jax.Array  # [N,S] m/s²
    dddl: jax.Array  # [N,S] m/s³
    x: jax.Array  # [N,S] m
    y: jax.Array  # [N,S] m
    yaw: jax.Array  # [N,S] rad
    v: jax.Array  # [N,S] m/s
    a: jax.Array  # [N,S] m/s², tangential (dv/dt)
    kappa: jax.Array  # [N,S] 1/m
    cost_jerk: jax.Array  # [N] w_jerk·(∫₀ᵀ s‴² dt + ∫₀^T_lat l‴² dt)
    cost_time: jax.Array  # [N] w_time·T
    cost_err: jax.Array  # [N] w_err·((l(T) − l_des)² + (ṡ(T) − v_des)²)
    cost: jax.Array  # [N] sum of the three terms
    ok_acc: jax.Array  # [N] |s̈| ≤ a_max and |a| ≤ a_max
    ok_speed: jax.Array  # [N] v ≤ v_max
    ok_curvature: jax.Array  # [N] |κ| ≤ κ_max
    ok_forward: jax.Array  # [N] ṡ ≥ −reverse_tol
    ok_corridor: jax.Array  # [N] l_min ≤ l ≤ l_max
    ok_frame: jax.Array  # [N] 1 − κ_ref·l > 0 (Frenet frame valid)
    feasible: jax.Array  # [N] AND of the ok_* masks
    end_s: jax.Array  # [N] state at exactly t = T ...
    end_ds: jax.Array  # [N]
    end_dds: jax.Array  # [N]
    end_l: jax.Array  # [N]
    end_dl: jax.Array  # [N]
    end_ddl: jax.Array  # [N]
    end_x: jax.Array  # [N]
    end_y: jax.Array  # [N]
    end_yaw: jax.Array  # [N]
    end_v: jax.Array  # [N]

    @property
    def num_candidates(self) -> int:
        """N."""
        return self.T.shape[0]


def frenet_to_cartesian(ref: PathSample, frenet: dict, v_stopped) -> dict:
    """Cartesian x, y, yaw, v, a, kappa of Frenet samples (Werling et al. 2010).

    Written in time derivatives: the velocity in the reference frame is
    (v_t, v_n) = (ṡ(1 − κ_r l), l̇), its rate follows from dt̂/dt = κ_r ṡ n̂,
    dn̂/dt = −κ_r ṡ t̂; then v = |(v_t, v_n)|, a = (v·acc)/v, κ = (v × acc)/v³.
    For ṡ > 0 this equals Werling's arclength formulas (tested against them)
    and has no 1/ṡ, so it stays finite when stopping. Below ``v_stopped``
    (heading undefined): yaw = θ_r, a = the acceleration along the reference
    tangent and κ = κ_r/(1 − κ_r l), the curvature of the offset curve. Requires
    1 − κ_r l > 0; elsewhere values are finite but meaningless (see ``ok_frame``).
    Inputs broadcast elementwise; returns a dict of arrays plus ``one_m`` = 1 − κ_r l.
    """
    s_dot, s_ddot = frenet["ds"], frenet["dds"]
    l, l_dot, l_ddot = frenet["l"], frenet["dl"], frenet["ddl"]  # noqa: E741
    one_m = 1.0 - ref.kappa * l
    v_t = s_dot * one_m
    v_n = l_dot
    turn = ref.kappa * s_dot  # rotation rate of the reference frame, rad/s
    acc_t = s_ddot * one_m - s_dot * (ref.dkappa * s_dot * l + ref.kappa * l_dot) - v_n * turn
    acc_n = l_ddot + v_t * turn
    v = jnp.sqrt(v_t * v_t + v_n * v_n)
    moving = v > v_stopped
    inv_v = 1.0 / jnp.where(moving, v, 1.0)
    safe_one_m = jnp.where(one_m > 0, one_m, 1.0)
    cos_t, sin_t = ref.cos_theta, ref.sin_theta
    return dict(
        x=ref.x - l * sin_t, y=ref.y + l * cos_t, v=v,
        yaw=ref.theta + jnp.where(moving, atan2(v_n, v_t), 0.0),
        a=jnp.where(moving, (v_t * acc_t + v_n * acc_n) * inv_v, acc_t),
        kappa=jnp.where(moving, (v_t * acc_n - v_n * acc_t) * inv_v * inv_v * inv_v,
                        ref.kappa / safe_one_m),
        one_m=one_m)


def _derivative_basis(t: np.ndarray) -> np.ndarray:
    """``[6, 4S]``: column block m holds d^m/dt^m of t^k (rows k = 0..5) at the times t."""
    k = np.arange(6)[:, None]
    blocks = []
    for m in range(4):
        factor = np.prod([np.maximum(k - j, 0) for j in range(m)], axis=0) if m else np.ones_like(k)
        blocks.append(factor * np.where(k >= m, t[None, :] ** np.maximum(k - m, 0), 0.0))
    return np.concatenate(blocks, axis=1).astype(np.float32)


def _frenet_samples(c_lon, c_lat, start: FrenetStart, end: EndGrid, T_lat,
                    t: np.ndarray) -> dict:
    """Frenet samples ``[S]`` of one candidate at the grid times ``t`` (numpy ``[S]``, s),
    with the constant-speed tail past T and the constant-offset tail past T_lat.

    Both polynomials are evaluated in one ``[2, 6] × [6, 4S]`` coefficient ×
    derivative-basis product (a dot under vmap): XLA:CPU materializes a dot once,
    whereas elementwise Horner chains are re-fused into, and recomputed by, every
    consumer. The tail starts from the end conditions themselves (ṡ(T) = v_end,
    l(T) = l_end, and s(T) = s_end or, for the quartic, its exact displacement
    T(v0 + v1)/2 + T²(a0 − a1)/12), so it needs no coefficients either.
    """
    num = t.shape[0]
    basis = jnp.asarray(_derivative_basis(t.astype(np.float64)))
    lon, lat = jnp.stack([c_lon, c_lat]) @ basis
    T = end.T
    quartic_travel = T * (0.5 * (start.ds + end.v_end) + T * (start.dds - end.a_end) / 12.0)
    s_T = jnp.where(end.quintic_lon, end.s_end, start.s + quartic_travel)
    past, past_lat = t > T, t > T_lat
    zero = jnp.zeros_like(t)
    part = lambda x, m: x[m * num:(m + 1) * num]  # noqa: E731
    return dict(s=jnp.where(past, s_T + end.v_end * (t - T), part(lon, 0)),
                ds=jnp.where(past, end.v_end, part(lon, 1)),
                dds=jnp.where(past, zero, part(lon, 2)), ddds=jnp.where(past, zero, part(lon, 3)),
                l=jnp.where(past_lat, end.l_end, part(lat, 0)),
                dl=jnp.where(past_lat, zero, part(lat, 1)),
                ddl=jnp.where(past_lat, zero, part(lat, 2)),
                dddl=jnp.where(past_lat, zero, part(lat, 3)))


def _spatial_lateral(config: SamplingConfig, start: FrenetStart, l_end, lon: dict, s_T, lon_T: tuple) -> dict:
    """The low-speed lateral motion (``SamplingConfig.lat_spatial_speed``) of one candidate.

    ``lon``: its longitudinal samples ``[S]`` (s, ds, dds, ddds); ``s_T``: s at T; ``lon_T``: (ṡ, s̈) at T.
    Returns the lateral samples l, dl, ddl, dddl ``[S]`` (chain rule through σ(t)), L's coefficients ``[6]``
    (in σ), the end state (l, l̇, l̈) at T, the travel s(T) − s0 (m) and Σ l‴²·dt up to T.
    """
    travel = s_T - start.s
    span = jnp.maximum(travel, SPATIAL_MIN_TRAVEL)
    moving = jnp.asarray(start.ds) > SPATIAL_SLOPE_SPEED
    speed = jnp.maximum(start.ds, SPATIAL_SLOPE_SPEED)
    slope = jnp.where(moving, jnp.clip(start.dl / speed, -SPATIAL_MAX_SLOPE, SPATIAL_MAX_SLOPE), 0.0)
    bend = jnp.where(moving, jnp.clip((start.ddl - slope * start.dds) / (speed * speed),
                                      -config.kappa_max, config.kappa_max), 0.0)
    coeff = quintic_coefficients((start.l, slope * span, bend * span * span), (l_end, 0.0, 0.0), 1.0)

    def chain(s, ds, dds, ddds):
        raw = (s - start.s) / span
        inside = raw < 1.0
        big_l, d1, d2, d3 = evaluate(coeff, jnp.clip(raw, 0.0, 1.0))
        rate, rate2, rate3 = ds / span, dds / span, ddds / span
        zero = jnp.zeros_like(big_l)
        return (big_l, jnp.where(inside, d1 * rate, zero), jnp.where(inside, d2 * rate * rate + d1 * rate2, zero),
                jnp.where(inside, d3 * rate ** 3 + 3.0 * d2 * rate * rate2 + d1 * rate3, zero))

    l, dl, ddl, dddl = chain(lon["s"], lon["ds"], lon["dds"], lon["ddds"])
    end_l, end_dl, end_ddl, _ = chain(s_T, lon_T[0], lon_T[1], 0.0)
    jerk = config.dt * jnp.sum(dddl * dddl)      # l‴ = 0 past σ = 1 (past T)
    return dict(l=l, dl=dl, ddl=ddl, dddl=dddl, coeff=coeff, end=(end_l, end_dl, end_ddl), travel=travel,
                jerk=jerk)


def _lateral_duration(config: SamplingConfig, T, l0, l_end, stretch_allowed: jax.Array | bool = True):
    """T_lat = max(T, min(cbrt(60·|l_end − l0| / lat_jerk_target), lat_duration_max)) where
    ``stretch_allowed`` (``EndGrid.lat_stretch``), else T, s.

    60·d/T³ is the peak jerk of a rest-to-rest quintic over d; with the default
    target inf the cube root is 0 and T_lat is exactly T. Broadcasts elementwise.
    """
    stretch = jnp.cbrt(60.0 * jnp.abs(l_end - l0) / config.lat_jerk_target)
    return jnp.where(stretch_allowed, jnp.maximum(T, jnp.minimum(stretch, config.lat_duration_max)), T)


def _costs(config: SamplingConfig, end: EndGrid, e_fr: dict, c_lon, c_lat, T_lat) -> dict:
    """The cost terms and their sum J of one candidate (``e_fr``: its Frenet state at T)."""
    cost_jerk = config.w_jerk * (jerk_integral(c_lon, end.T) + jerk_integral(c_lat, T_lat))
    cost_time = config.w_time * end.T
    cost_err = config.w_err * ((e_fr["l"] - end.l_desired) ** 2 + (e_fr["ds"] - end.v_desired) ** 2)
    return dict(cost_jerk=cost_jerk, cost_time=cost_time, cost_err=cost_err,
                cost=cost_jerk + cost_time + cost_err)


def _acceleration_bound(config: SamplingConfig, a0, t):
    """``[S]`` the bound on |s̈| and |a| at the grid times ``t``: ``a_max``, plus the start's excess over it
    (``a0`` = its larger |acceleration|) shrinking linearly to 0 at ``a_release_time`` (``SamplingConfig``)."""
    release = config.a_release_time
    share = jnp.where(release > 0, jnp.clip(1.0 - t / jnp.where(release > 0, release, 1.0), 0.0, 1.0), 0.0)
    # 1e-4 m/s²: the samples at t = 0 recompute the start's acceleration in float32
    return config.a_max + jnp.maximum(a0 - config.a_max, 0.0) * share + jnp.where(share > 0, 1e-4, 0.0)


def _candidate(config: SamplingConfig, path: PathTable, table, start: FrenetStart,
               end: EndGrid, *, t) -> dict:
    """All outputs of one candidate (scalars and ``[S]`` arrays); vmapped over ``end``."""
    lon0 = (start.s, start.ds, start.dds)
    c_lon = jnp.where(end.quintic_lon,
                      quintic_coefficients(lon0, (end.s_end, end.v_end, end.a_end), end.T),
                      quartic_coefficients(lon0, (end.v_end, end.a_end), end.T))
    T_lat = _lateral_duration(config, end.T, start.l, end.l_end, end.lat_stretch)
    c_lat = quintic_coefficients((start.l, start.dl, start.ddl), (end.l_end, 0.0, 0.0), T_lat)
    fr = _frenet_samples(c_lon, c_lat, start, end, T_lat, t)
    # A ramp candidate's speed change runs over the whole grid (no constant-speed tail past T); its
    # acceleration limit stays RAMP_ACC_ROOM inside a_max (float32 rounding of a plateau at exactly a_max
    # failed ok_acc), so the emergency level's larger a_max lets it brake harder.
    ramp = ramp_profile(start.ds, start.dds, end.v_end, end.ramp_jerk,
                        jnp.minimum(end.ramp_acc, config.a_max - RAMP_ACC_ROOM))
    for key, value in zip(("s", "ds", "dds", "ddds"), ramp_state(ramp, start.s, jnp.asarray(t))):
        fr[key] = jnp.where(end.ramp_lon, value, fr[key])
    e_lon, e_lat = evaluate(c_lon, end.T), evaluate(c_lat, end.T)
    e_lon = tuple(jnp.where(end.ramp_lon, r, p) for r, p in zip(ramp_state(ramp, start.s, end.T), e_lon))
    # Below lat_spatial_speed the lateral motion follows the distance driven (SamplingConfig).
    # A cond, not a select: one start's candidates share the branch (the start is not batched in the level
    # kernel), so only one lateral form is computed there.
    spatial = jnp.asarray(start.ds) < config.lat_spatial_speed
    timed = dict(l=fr["l"], dl=fr["dl"], ddl=fr["ddl"], dddl=fr["dddl"], coeff=c_lat, end=tuple(e_lat[:3]),
                 travel=jnp.full((), jnp.inf, fr["s"].dtype), jerk=jerk_integral(c_lat, T_lat))
    low = jax.lax.cond(spatial, lambda: _spatial_lateral(config, start, end.l_end, fr, e_lon[0],
                                                         (e_lon[1], e_lon[2])), lambda: timed)
    for key in ("l", "dl", "ddl", "dddl"):
        fr[key] = low[key]
    e_lat = low["end"]
    cart = frenet_to_cartesian(lookup(path, table, fr["s"]), fr, config.v_stopped)
    e_fr = dict(s=e_lon[0], ds=e_lon[1], dds=e_lon[2], l=e_lat[0], dl=e_lat[1], ddl=e_lat[2])
    e_cart = frenet_to_cartesian(lookup(path, table, e_fr["s"]), e_fr, config.v_stopped)
    a_bound = _acceleration_bound(config, jnp.maximum(jnp.abs(fr["dds"][0]), jnp.abs(cart["a"][0])), t)
    masks = dict(
        ok_acc=jnp.all((jnp.abs(fr["dds"]) <= a_bound) & (jnp.abs(cart["a"]) <= a_bound)),
        ok_speed=jnp.all(cart["v"] <= config.v_max),
        ok_curvature=jnp.all((jnp.abs(cart["kappa"]) <= config.kappa_max) | (cart["v"] < config.kappa_min_speed))
        & ~(spatial & (low["travel"] < SPATIAL_MIN_TRAVEL) & (jnp.abs(end.l_end - start.l) > SPATIAL_MIN_TRAVEL)),
        ok_forward=jnp.all(fr["ds"] >= -config.reverse_tol),
        ok_corridor=jnp.all((fr["l"] >= config.l_min) & (fr["l"] <= config.l_max)),
        ok_frame=jnp.all(cart["one_m"] > 0))
    # Scored twice, once with today's expressions (lateral quintic and jerk over
    # T): XLA:CPU contracts mul+add into FMAs per fusion, so only the verbatim
    # expressions keep the default (T_lat == T) costs bit-for-bit (scalar work).
    c_lat_T = quintic_coefficients((start.l, start.dl, start.ddl), (end.l_end, 0.0, 0.0), end.T)
    costs = jax.tree.map(functools.partial(jnp.where, T_lat == end.T),
                         _costs(config, end, e_fr, c_lon, c_lat_T, end.T),
                         _costs(config, end, e_fr, c_lon, c_lat, T_lat))
    ramp_jerk_cost = config.w_jerk * (ramp_jerk_integral(ramp, end.T) + jerk_integral(c_lat, T_lat))
    costs["cost_jerk"] = jnp.where(end.ramp_lon, ramp_jerk_cost, costs["cost_jerk"])
    costs["cost"] = jnp.where(end.ramp_lon, costs["cost_jerk"] + costs["cost_time"] + costs["cost_err"],
                              costs["cost"])
    spatial_jerk = costs["cost_jerk"] + config.w_jerk * (low["jerk"] - jerk_integral(c_lat, T_lat))
    costs["cost_jerk"] = jnp.where(spatial, spatial_jerk, costs["cost_jerk"])
    costs["cost"] = jnp.where(spatial, costs["cost_jerk"] + costs["cost_time"] + costs["cost_err"], costs["cost"])
    out = dict(coeff_lon=c_lon, coeff_lat=low["coeff"], T=end.T,
               T_lat=jnp.where(spatial, end.T, T_lat), **costs,
               feasible=functools.reduce(jnp.logical_and, (masks[k] for k in MASK_NAMES)), **masks)
    out.update({k: fr[k] for k in _FRENET})
    out.update({k: cart[k] for k in _CARTESIAN})
    out.update({f"end_{k}": v for k, v in e_fr.items()})
    out.update(end_x=e_cart["x"], end_y=e_cart["y"], end_yaw=e_cart["yaw"], end_v=e_cart["v"])
    return out


@jax.jit
def _sample_jit(config: SamplingConfig, path: PathTable, start: FrenetStart,
                grid: EndGrid) -> Candidates:
    times = config.times()  # numpy [S]: the basis of `_frenet_samples` is a constant
    table = segment_table(path)
    per_candidate = functools.partial(_candidate, config, path, table, start, t=times)
    out = jax.vmap(per_candidate, in_axes=(0,))(grid)
    return Candidates(t=jnp.asarray(times), **out)


def _is_concrete(tree) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(tree))


def _check_inputs(start: FrenetStart, grid: EndGrid) -> None:
    for name in ("s", "ds", "dds", "l", "dl", "ddl"):
        value = np.asarray(getattr(start, name))
        if value.shape != ():
            raise ValueError(f"sample_candidates: start.{name} must be a scalar, got shape "
                             f"{value.shape} (jax.vmap over a stacked start for a batch)")
        if not np.isfinite(value):
            raise ValueError(f"sample_candidates: start.{name} is not finite")
    shapes = {name: np.shape(value) for name, value in vars(grid).items()}
    if len(set(shapes.values())) != 1 or len(shapes["T"]) != 1:
        raise ValueError(f"sample_candidates: grid fields must share one shape [N], got {shapes}")
    horizon = np.asarray(grid.T)
    if not np.all(np.isfinite(horizon) & (horizon > 0)):
        raise ValueError("sample_candidates: grid has a non-positive or non-finite horizon T")


def sample_candidates(config: SamplingConfig, path: PathTable, start: FrenetStart,
                      grid: EndGrid, *, check: bool = True) -> Candidates:
    """Samples, converts, filters and scores all N candidates of ``grid`` in one jit call.

    Args:
      config: weights, limits (traced) and the grid S, dt (static).
      path: reference path table (P points).
      start: initial Frenet state (scalar fields; ``jax.vmap`` over a stacked
        start for a batch, e.g. ``jax.vmap(sample_candidates, (None, None, 0, None))``).
      grid: end conditions ``[N]``.
      check: with concrete inputs, reject NaN/inf starts, T ≤ 0 and a
        ``lat_jerk_target`` or ``lat_duration_max`` ≤ 0 with a ValueError
        (skipped automatically under an outer jit/vmap).

    Returns:
      `Candidates` with ``[N, S]`` samples and ``[N]`` costs and masks. One
      compilation per (N, S, P) and static config; weights and limits are traced.
    """
    if check and _is_concrete((start, grid)):
        _check_inputs(start, grid)
    if check:
        config.check_lateral_duration()
    if _is_concrete(config):
        # One dtype for every traced field, so a Python float and a jnp scalar
        # (weak vs strong type) never cause a second compilation.
        config = dataclasses.replace(config, **{f: np.float32(getattr(config, f)) for f in _TRACED_FIELDS})
    return _sample_jit(config, path, start, grid)
