"""Plain-numpy, per-candidate reference of `sample_candidates` (float64, Python loop).

Written independently of the JAX path, for cross-validation and as the
benchmark baseline: coefficients by ``np.linalg.solve``, evaluation by
``numpy.polynomial``, path lookup by ``np.interp``, Werling et al. (2010)
arclength formulas for the Cartesian state, and Gauss-Legendre quadrature
(exact for these degrees) for the jerk integral. Slow on purpose: loops
over candidates, vectorized only over one candidate's S points, like the
CommonRoad reactive planner.
"""
from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as npoly

from ffjax.sampling._config import SamplingConfig
from ffjax.sampling._grid import EndGrid, FrenetStart
from ffjax.sampling._path import PathTable

_GAUSS_POINTS = 5  # Gauss-Legendre nodes: exact for polynomials up to degree 9


def _solve_tail(initial, T, ends, quintic: bool) -> np.ndarray:
    """Coefficients c0..c5 from a linear solve for the free tail (c3, c4[, c5])."""
    x0, v0, a0 = initial
    head = np.array([x0, v0, 0.5 * a0])
    rows = [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    base = [npoly.polyval(T, npoly.polyder(head, m)) for m in range(3)]
    if quintic:
        rhs = np.array(ends) - np.array(base)
        return np.concatenate([head, np.linalg.solve(np.array(rows), rhs)])
    rhs = np.array(ends) - np.array(base[1:])
    tail = np.linalg.solve(np.array(rows)[1:, :2], rhs)
    return np.concatenate([head, tail, [0.0]])


def _ramp_phases(v0: float, a0: float, v1: float, jerk: float, acc: float) -> list[tuple[float, float]]:
    """(duration s, jerk m/s³) of the jerk-limited speed change's phases, by bisection on the peak
    acceleration (not the JAX path's closed form): the speed a peak p reaches through a0 → p → 0 at full
    jerk (plus a plateau at the capped peak) is monotone in p."""
    def reached(p: float) -> float:
        return v0 + 0.5 * (a0 + p) * abs(p - a0) / jerk + 0.5 * p * abs(p) / jerk
    settle = v0 + 0.5 * a0 * abs(a0) / jerk
    sign = 1.0 if v1 >= settle else -1.0
    lo, hi = (0.0, acc) if sign > 0 else (-acc, 0.0)
    if sign * reached(sign * acc) <= sign * v1:          # capped: the rest is a plateau at the cap
        peak = sign * acc
        plateau = (v1 - reached(peak)) / peak
    else:
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if sign * reached(mid) < sign * v1:
                lo, hi = (mid, hi) if sign > 0 else (lo, mid)
            else:
                lo, hi = (lo, mid) if sign > 0 else (mid, hi)
        peak, plateau = 0.5 * (lo + hi), 0.0
    return [(abs(peak - a0) / jerk, np.sign(peak - a0) * jerk), (max(plateau, 0.0), 0.0),
            (abs(peak) / jerk, -np.sign(peak) * jerk), (np.inf, 0.0)]


def _ramp_samples(s0: float, v0: float, a0: float, phases, t: np.ndarray) -> dict:
    """s, ṡ, s̈, s‴ at ``t``: each phase a cubic in its own time, evaluated with ``numpy.polynomial``."""
    out = {k: np.zeros_like(t) for k in ("s", "ds", "dds", "ddds")}
    begin, state = 0.0, (s0, v0, a0)
    for duration, j in phases:
        c = np.array([state[0], state[1], 0.5 * state[2], j / 6.0])
        inside = (t >= begin) & (t < begin + duration)
        for m, key in enumerate(("s", "ds", "dds", "ddds")):
            out[key] = np.where(inside, npoly.polyval(t - begin, npoly.polyder(c, m)), out[key])
        if np.isfinite(duration):
            state = tuple(npoly.polyval(duration, npoly.polyder(c, m)) for m in range(3))
            begin += duration
    return out


def _path_lookup(path: dict, s: np.ndarray) -> dict:
    grid = path["s"]
    sc = np.clip(s, grid[0], grid[-1])
    out = {k: np.interp(sc, grid, path[k]) for k in ("x", "y", "theta", "kappa", "dkappa")}
    past = s - sc
    out["x"] = out["x"] + past * np.cos(out["theta"])
    out["y"] = out["y"] + past * np.sin(out["theta"])
    out["kappa"] = np.where(past == 0, out["kappa"], 0.0)
    out["dkappa"] = np.where(past == 0, out["dkappa"], 0.0)
    return out


def _werling(ref: dict, fr: dict, v_stopped: float) -> dict:
    """Werling's arclength-domain formulas; the stopped rule as in the JAX version."""
    sd, sdd, l, ld, ldd = fr["ds"], fr["dds"], fr["l"], fr["dl"], fr["ddl"]  # noqa: E741
    kr, dkr = ref["kappa"], ref["dkappa"]
    one_m = 1 - kr * l
    with np.errstate(divide="ignore", invalid="ignore"):
        lp = ld / sd
        lpp = (ldd - lp * sdd) / sd**2
        dtheta = np.arctan(lp / one_m)
        cos_d, tan_d = np.cos(dtheta), np.tan(dtheta)
        kx = ((lpp + (dkr * l + kr * lp) * tan_d) * cos_d**2 / one_m + kr) * cos_d / one_m
        a = (sdd * one_m / cos_d + sd**2 / cos_d
             * (one_m * tan_d * (kx * one_m / cos_d - kr) - (dkr * l + kr * lp)))
    v = np.hypot(sd * one_m, ld)
    stopped = v <= v_stopped
    a_frame = sdd * one_m - sd * (dkr * sd * l + kr * ld) - ld * kr * sd
    undefined = ~stopped & (sd <= 0)  # Werling's form needs ṡ > 0
    yaw = np.where(stopped, ref["theta"], ref["theta"] + dtheta)
    a = np.where(stopped, a_frame, np.where(undefined, np.nan, a))
    kx = np.where(stopped, kr / np.where(one_m > 0, one_m, 1.0), np.where(undefined, np.nan, kx))
    return dict(x=ref["x"] - l * np.sin(ref["theta"]), y=ref["y"] + l * np.cos(ref["theta"]),
                yaw=np.where(undefined, np.nan, yaw), v=v, a=a, kappa=kx, one_m=one_m)


def _samples(c_lon, c_lat, T, T_lat, t) -> dict:
    out = {}
    for prefix, c, end in (("s", c_lon, T), ("l", c_lat, T_lat)):
        for m in range(4):
            out["d" * m + prefix] = np.where(t > end, 0.0, npoly.polyval(t, npoly.polyder(c, m)))
    past = t > T
    v_T = npoly.polyval(T, npoly.polyder(c_lon))
    out["s"] = np.where(past, npoly.polyval(T, c_lon) + v_T * (t - T), out["s"])
    out["ds"] = np.where(past, v_T, out["ds"])
    out["l"] = np.where(t > T_lat, npoly.polyval(T_lat, c_lat), out["l"])
    return out


def _lateral_duration(cfg: SamplingConfig, T: float, dist: float) -> float:
    """The lateral quintic's duration: T, or longer so its rest-to-rest peak jerk
    60·dist/T_lat³ is cfg.lat_jerk_target, capped at cfg.lat_duration_max."""
    target = float(cfg.lat_jerk_target)
    stretch = 0.0 if np.isinf(target) else (60.0 * dist / target) ** (1.0 / 3.0)
    return max(T, min(stretch, float(cfg.lat_duration_max)))


def _spatial_lateral(cfg: SamplingConfig, st: dict, l_end: float, fr: dict, e_fr: dict, t) -> tuple:
    """The low-speed lateral motion (``SamplingConfig.lat_spatial_speed``): L(σ) on [0, 1] from a 6 × 6
    linear solve, σ = (s − s0)/(s(T) − s0); the time derivatives by the chain rule. Returns (samples, end
    state at T, L's coefficients, travel s(T) − s0, Σ l‴²·dt)."""
    from ffjax.sampling._sampler import SPATIAL_MAX_SLOPE, SPATIAL_MIN_TRAVEL, SPATIAL_SLOPE_SPEED  # noqa: PLC0415

    travel = float(e_fr["s"] - st["s"])
    span = max(travel, SPATIAL_MIN_TRAVEL)
    moving = st["ds"] > SPATIAL_SLOPE_SPEED
    speed = max(st["ds"], SPATIAL_SLOPE_SPEED)
    slope = float(np.clip(st["dl"] / speed, -SPATIAL_MAX_SLOPE, SPATIAL_MAX_SLOPE)) if moving else 0.0
    bend = float(np.clip((st["ddl"] - slope * st["dds"]) / speed**2, -cfg.kappa_max, cfg.kappa_max)) \
        if moving else 0.0
    rows = [[npoly.polyval(x, npoly.polyder(np.eye(6)[k], m)) for k in range(6)]
            for x, m in ((0.0, 0), (0.0, 1), (0.0, 2), (1.0, 0), (1.0, 1), (1.0, 2))]
    coeff = np.linalg.solve(np.array(rows), [st["l"], slope * span, bend * span**2, l_end, 0.0, 0.0])

    def chain(s, ds, dds, ddds):
        raw = (np.asarray(s, float) - st["s"]) / span
        sigma = np.clip(raw, 0.0, 1.0)
        d = [npoly.polyval(sigma, npoly.polyder(coeff, m)) for m in range(4)]
        r1, r2, r3 = (np.asarray(x, float) / span for x in (ds, dds, ddds))
        inside = raw < 1.0
        return (d[0], np.where(inside, d[1] * r1, 0.0), np.where(inside, d[2] * r1**2 + d[1] * r2, 0.0),
                np.where(inside, d[3] * r1**3 + 3 * d[2] * r1 * r2 + d[1] * r3, 0.0))

    l, dl, ddl, dddl = chain(fr["s"], fr["ds"], fr["dds"], fr["ddds"])
    end = chain(e_fr["s"], e_fr["ds"], e_fr["dds"], 0.0)
    return (dict(l=l, dl=dl, ddl=ddl, dddl=dddl), dict(l=float(end[0]), dl=float(end[1]), ddl=float(end[2])),
            coeff, travel, float(cfg.dt) * float(np.sum(dddl**2)))


def _one_candidate(cfg: SamplingConfig, path: dict, st: dict, end: dict, t) -> dict:
    T = end["T"]
    ends = [end["s_end"], end["v_end"], end["a_end"]] if end["quintic_lon"] else [end["v_end"],
                                                                                  end["a_end"]]
    c_lon = _solve_tail((st["s"], st["ds"], st["dds"]), T, ends, bool(end["quintic_lon"]))
    T_lat = _lateral_duration(cfg, T, abs(end["l_end"] - st["l"])) if end["lat_stretch"] else T
    c_lat = _solve_tail((st["l"], st["dl"], st["ddl"]), T_lat, [end["l_end"], 0.0, 0.0], True)
    fr = _samples(c_lon, c_lat, T, T_lat, t)
    nodes, weights = np.polynomial.legendre.leggauss(_GAUSS_POINTS)
    jerk = sum(0.5 * D * np.sum(weights * npoly.polyval(0.5 * D * (nodes + 1),
                                                         npoly.polyder(c, 3)) ** 2)
               for c, D in ((c_lon, T), (c_lat, T_lat)))
    e_fr = {k: npoly.polyval(T, npoly.polyder(c, m))
            for k, c, m in (("s", c_lon, 0), ("ds", c_lon, 1), ("dds", c_lon, 2),
                            ("l", c_lat, 0), ("dl", c_lat, 1), ("ddl", c_lat, 2))}
    if end["ramp_lon"]:
        acc = min(end["ramp_acc"], cfg.a_max - 1e-3)
        phases = _ramp_phases(st["ds"], st["dds"], end["v_end"], end["ramp_jerk"], acc)
        fr.update(_ramp_samples(st["s"], st["ds"], st["dds"], phases, t))
        at_T = _ramp_samples(st["s"], st["ds"], st["dds"], phases, np.array([T]))
        e_fr.update(s=at_T["s"][0], ds=at_T["ds"][0], dds=at_T["dds"][0])
        jerk_lon = sum(j * j * max(0.0, min(T, b + d) - b) for (d, j), b in
                       zip(phases, np.concatenate([[0.0], np.cumsum([d for d, _ in phases[:-1]])])))
        jerk = jerk_lon + 0.5 * T_lat * np.sum(weights * npoly.polyval(0.5 * T_lat * (nodes + 1),
                                                                       npoly.polyder(c_lat, 3)) ** 2)
    lat_jerk = 0.5 * T_lat * np.sum(weights * npoly.polyval(0.5 * T_lat * (nodes + 1), npoly.polyder(c_lat, 3)) ** 2)
    spatial = st["ds"] < float(cfg.lat_spatial_speed)
    travel = np.inf
    if spatial:
        low, low_end, c_lat, travel, low_jerk = _spatial_lateral(cfg, st, end["l_end"], fr, e_fr, t)
        fr.update(low)
        e_fr.update(low_end)
        jerk, T_lat = jerk - lat_jerk + low_jerk, T
    cart = _werling(_path_lookup(path, fr["s"]), fr, cfg.v_stopped)
    e_cart = _werling(_path_lookup(path, np.array([e_fr["s"]])),
                      {k: np.array([v]) for k, v in e_fr.items()}, cfg.v_stopped)
    out = dict(coeff_lon=c_lon, coeff_lat=c_lat, T=T, T_lat=T_lat, cost_jerk=cfg.w_jerk * jerk,
               cost_time=cfg.w_time * T,
               cost_err=cfg.w_err * ((e_fr["l"] - end["l_desired"]) ** 2
                                     + (e_fr["ds"] - end["v_desired"]) ** 2))
    out["cost"] = out["cost_jerk"] + out["cost_time"] + out["cost_err"]
    # A start beyond a_max may keep its excess if it shrinks linearly to 0 by a_release_time (0: never).
    release = float(getattr(cfg, "a_release_time", 0.0))
    share = np.clip(1.0 - t / release, 0.0, 1.0) if release > 0 else np.zeros_like(t)
    excess = max(abs(fr["dds"][0]), abs(cart["a"][0])) - cfg.a_max
    bound = cfg.a_max + max(excess, 0.0) * share + np.where(share > 0, 1e-4, 0.0)
    out.update(ok_acc=bool(np.all(np.abs(fr["dds"]) <= bound)
                           and np.all(np.abs(cart["a"]) <= bound)),
               ok_speed=bool(np.all(cart["v"] <= cfg.v_max)),
               ok_curvature=bool(np.all((np.abs(cart["kappa"]) <= cfg.kappa_max)
                                        | (cart["v"] < cfg.kappa_min_speed))
                                 and not (travel < 1e-3 and abs(end["l_end"] - st["l"]) > 1e-3)),
               ok_forward=bool(np.all(fr["ds"] >= -cfg.reverse_tol)),
               ok_corridor=bool(np.all((fr["l"] >= cfg.l_min) & (fr["l"] <= cfg.l_max))),
               ok_frame=bool(np.all(cart["one_m"] > 0)))
    out["feasible"] = all(out[k] for k in ("ok_acc", "ok_speed", "ok_curvature", "ok_forward",
                                           "ok_corridor", "ok_frame"))
    out.update({k: fr[k] for k in ("s", "ds", "dds", "ddds", "l", "dl", "ddl", "dddl")})
    out.update({k: cart[k] for k in ("x", "y", "yaw", "v", "a", "kappa")})
    out.update({f"end_{k}": v for k, v in e_fr.items()})
    out.update({f"end_{k}": e_cart[k][0] for k in ("x", "y", "yaw", "v")})
    return out


def sample_candidates_numpy(config: SamplingConfig, path: PathTable, start: FrenetStart,
                            grid: EndGrid) -> dict[str, np.ndarray]:
    """Reference outputs, a dict with the `Candidates` field names, float64/bool numpy arrays.

    Same shapes as `sample_candidates` (``[N, S]``, ``[N]``, ``[N, 6]``, t ``[S]``).
    Where Werling's arclength form is undefined (moving with ṡ ≤ 0) yaw, a and
    kappa are NaN, and masks on them count NaN as a violation.
    """
    config.check_lateral_duration()
    t = config.times().astype(np.float64)
    p = {k: np.asarray(getattr(path, k), np.float64)
         for k in ("x", "y", "theta", "kappa", "dkappa")}
    p["s"] = float(path.s0) + float(path.ds) * np.arange(p["x"].shape[0])
    st = {k: float(getattr(start, k)) for k in ("s", "ds", "dds", "l", "dl", "ddl")}
    cols = {k: np.asarray(getattr(grid, k)) for k in ("T", "quintic_lon", "s_end", "v_end", "a_end", "l_end",
                                                       "v_desired", "l_desired", "lat_stretch", "ramp_lon",
                                                       "ramp_jerk", "ramp_acc")}
    rows = [_one_candidate(config, p, st, {k: v[i].item() for k, v in cols.items()}, t)
            for i in range(cols["T"].shape[0])]
    out = {k: np.stack([np.asarray(r[k]) for r in rows]) for k in rows[0]}
    out["t"] = t
    return out
