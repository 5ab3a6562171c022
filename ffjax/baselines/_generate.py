"""Motion primitive generation with the kinematic single-track model (commonroad-vehicle-models).

The procedure is commonroad-search's generator, vectorised in numpy:

1. Sample ``num_v`` speeds in ``[v_min, v_max]`` and ``num_steer`` steering angles in
   ``[0, steer_max]`` (one side; ``steer_max`` = the vehicle limit by default).
2. Every ordered pair (v0, d0) -> (v1, d1) is a candidate with constant inputs
   a = (v1 - v0) / T and d_dot = (d1 - d0) / T (T = 0.5 s); reject it when
   ``|a| > a_max`` or ``|d_dot| > d_dot_max``.
3. Simulate 5 steps of 0.1 s. Each step first applies the DC feasibility
   test of the step's start state (input bounds and the friction circle
   ``a^2 + (v * yaw_rate)^2 <= a_max^2``) and stops the primitive where it
   fails, then integrates ``vehicle_dynamics_ks`` (with its input clipping:
   steering limits, the ``a_max * v_switch / v`` acceleration limit above
   ``v_switch``) by classic RK4 with ``substeps`` sub-steps (matches scipy's
   odeint, which DC uses, to ~1e-6 m).
   ``friction_check="substep"`` applies the test at every integrator sub-step instead (the old
   2019 generator notebook, commonroad-search's GSMP layout).
4. The original generator aborts the remaining end states of a start state
   once a candidate fails at its very first step (its feasibility check
   raises on a one-state trajectory and the loop ``break``s). That quirk
   decides which primitives exist, so it is reproduced (``original_quirk``).
5. ``validator="position_fit"`` adds the old GSMP solution checker: every 0.1 s transition's
   end position must be reachable from its start state by the exact KS model with some
   inputs in the box ``|d_dot| <= d_dot_max, |a| <= a_max``, within 0.02 m per axis
   (it was a SLSQP fit per transition; here a vectorised bounded Gauss-Newton fit).
6. Mirror (y, yaw, steer -> -y, -yaw, -steer) unless the mirror is identical,
   then filter like the loader (dedupe, successors, prune; primitives cut
   short are dropped, they end off the grid).

Steering changes by at most one grid step per primitive on the 17-angle grid:
``d_dot_max * T`` = 0.2 rad < two steps (0.2665 rad). Accelerations are only checked against
``a_max`` when sampling; above ``v_switch`` the dynamics clip them, so e.g. 4 -> 9 m/s ends at
8.995 m/s, off the grid; such primitives have no successor and the loader prunes them.

Two rule sets matter for the paper's 21 x 17 BMW 320i grid (``experiments/count_primitives.py``):
``PrimitiveGrid()`` (the tutorial generator: RK4 ~ odeint, per-step check, quirk) gives 2071
primitives; ``PrimitiveGrid.gsmp()`` (the 2019 generator that made the published 2697 file:
Euler at 0.05 s, per-sub-step check, position-fit validator, no quirk) gives 2709, and is the set the
baseline planner uses by default.

States are rear-axle referenced, starting at x = y = yaw = 0.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np

from ffjax.vehicle import KSParameters, bmw320i

from ._primitives import STATES_PER_PRIMITIVE, SUCCESSOR_TOLERANCE, MotionPrimitives, build_automaton

__all__ = ["PrimitiveGrid", "PrimitiveCounts", "generate_primitives", "count_primitives", "simulate_ks"]


@dataclass(frozen=True)
class PrimitiveGrid:
    """Sampling grid of a primitive set (commonroad-search's generator configuration).

    The paper's 2697 set was sampled on ``num_v=21, num_steer=9`` (the default grid) with the
    rules of :meth:`gsmp`; the shared XML sets are ``num_v`` 6 / 11 / 21 with ``num_steer``
    7 / 7 / 2. The default rules (the tutorial generator) give 2071 on the default grid.
    """

    v_min: float = 0.0        # m/s
    v_max: float = 20.0       # m/s
    num_v: int = 21
    steer_max: float = 0.0    # rad, one side; 0 = the vehicle limit (1.066)
    num_steer: int = 9        # one-sided samples in [0, steer_max]
    duration: float = 0.5     # s
    dt: float = 0.1           # s
    substeps: int = 10        # integrator sub-steps per dt
    integrator: Literal["rk4", "euler"] = "rk4"
    original_quirk: bool = True
    friction_check: Literal["step", "substep"] = "step"   # where the friction circle is tested
    validator: Literal["none", "position_fit"] = "none"    # the old GSMP solution checker (step 5)

    @classmethod
    def gsmp(cls, **overrides) -> PrimitiveGrid:
        """The rules of the 2019 GSMP generator notebook, which made the published 2697 file:
        explicit Euler at 0.05 s, the friction circle at every sub-step, the position-fit
        validator, and no first-failure quirk (it ``continue``s)."""
        rules = dict(integrator="euler", substeps=2, friction_check="substep", validator="position_fit",
                     original_quirk=False)
        return cls(**{**rules, **overrides})

    @property
    def num_steps(self) -> int:
        return int(round(self.duration / self.dt))

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """``[num_v]`` speeds and ``[num_steer]`` one-sided steering angles."""
        steer_max = self.steer_max if self.steer_max > 0 else bmw320i().steer_max
        return (np.linspace(self.v_min, self.v_max, self.num_v), np.linspace(0.0, steer_max, self.num_steer))


def _ks_rhs(state: np.ndarray, steer_rate: np.ndarray, accel: np.ndarray, p: KSParameters) -> np.ndarray:
    """``vehicle_dynamics_ks`` for ``[N,5]`` states (x, y, steer, v, yaw) with its input constraints."""
    steer, v, yaw = state[:, 2], state[:, 3], state[:, 4]
    rate = np.clip(steer_rate, -p.steer_rate_max, p.steer_rate_max)
    rate = np.where(((steer <= -p.steer_max) & (rate <= 0)) | ((steer >= p.steer_max) & (rate >= 0)), 0.0, rate)
    pos_limit = np.where(v > p.v_switch, p.a_max * p.v_switch / np.maximum(v, 1e-9), p.a_max)
    acc = np.clip(accel, -p.a_max, pos_limit)
    acc = np.where(((v <= p.v_min) & (accel <= 0)) | ((v >= p.v_max) & (accel >= 0)), 0.0, acc)
    return np.stack([v * np.cos(yaw), v * np.sin(yaw), rate, acc, v / p.wheelbase * np.tan(steer)], axis=1)


def simulate_ks(state0: np.ndarray, steer_rate: np.ndarray, accel: np.ndarray, *, num_steps: int,
                dt: float = 0.1, substeps: int = 10, integrator: Literal["rk4", "euler"] = "rk4",
                friction_check: Literal["step", "substep"] = "step",
                vehicle: KSParameters | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Integrate N KS trajectories with constant inputs and DC's per-step validity test.

    Args:
        state0: ``[N,5]`` rear-axle states (x m, y m, steer rad, v m/s, yaw rad).
        steer_rate, accel: ``[N]`` constant inputs, rad/s and m/s².
        num_steps: steps of ``dt`` seconds.
        friction_check: test the friction circle at each step's start state (``"step"``, DC) or at
            every sub-step's start state (``"substep"``, the old GSMP generator).
        vehicle: KS parameters (default: :func:`bmw320i`).

    Returns:
        ``states [N,num_steps+1,5]`` and ``valid_steps [N]`` int: how many states (including the
        initial one) are valid before the first step in which a tested state fails the friction circle.
    """
    vehicle = vehicle if vehicle is not None else bmw320i()
    state = np.asarray(state0, dtype=np.float64)
    out = [state]
    ok = np.ones(len(state), dtype=bool)
    valid = np.ones(len(state), dtype=np.int64)
    h = dt / substeps
    for _ in range(num_steps):
        for sub in range(substeps):
            if sub == 0 or friction_check == "substep":
                yaw_rate = state[:, 3] / vehicle.wheelbase * np.tan(state[:, 2])
                ok &= accel ** 2 + (state[:, 3] * yaw_rate) ** 2 <= vehicle.a_max ** 2
            k1 = _ks_rhs(state, steer_rate, accel, vehicle)
            if integrator == "euler":
                state = state + h * k1
                continue
            k2 = _ks_rhs(state + 0.5 * h * k1, steer_rate, accel, vehicle)
            k3 = _ks_rhs(state + 0.5 * h * k2, steer_rate, accel, vehicle)
            k4 = _ks_rhs(state + h * k3, steer_rate, accel, vehicle)
            state = state + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        valid += ok
        out.append(state)
    return np.stack(out, axis=1), valid


def _candidates(grid: PrimitiveGrid, p: KSParameters) -> tuple[np.ndarray, np.ndarray]:
    """``[C,4]`` (v0, d0, v1, d1) in the original's loop order and ``[C]`` start-state index."""
    vs, ds = grid.samples()
    start = np.stack(np.meshgrid(vs, ds, indexing="ij"), axis=-1).reshape(-1, 2)
    pairs = np.concatenate([np.repeat(start, len(start), axis=0), np.tile(start, (len(start), 1))], axis=1)
    owner = np.repeat(np.arange(len(start)), len(start))
    accel = (pairs[:, 2] - pairs[:, 0]) / grid.duration
    rate = (pairs[:, 3] - pairs[:, 1]) / grid.duration
    keep = (np.abs(accel) <= p.a_max) & (np.abs(rate) <= p.steer_rate_max)
    return pairs[keep], owner[keep]


def _apply_quirk(valid: np.ndarray, owner: np.ndarray) -> np.ndarray:
    """Keep mask: drop each start state's candidates from its first one that fails at step one on."""
    keep = np.ones(len(valid), dtype=bool)
    failed = np.flatnonzero(valid <= 1)
    first_fail = {}
    for i in failed:                      # candidates are in loop order; first failure per owner
        first_fail.setdefault(int(owner[i]), int(i))
    for o, i in first_fail.items():
        keep[i:][owner[i:] == o] = False
    return keep


def _position_fit_ok(states: np.ndarray, p: KSParameters, *, margin: float = 0.02, iters: int = 6) -> np.ndarray:
    """The old GSMP solution checker on ``[N,S,5]`` states: ``[N]`` True where every 0.1 s transition's
    end position is matched within ``margin`` m per axis by the exact KS model (RK4, 10 sub-steps)
    from its start state with some inputs in the box (the original fitted them by SLSQP)."""
    lo = np.array([-p.steer_rate_max, -p.a_max])
    hi = -lo
    eps = np.array([1e-3, 1e-2])                               # finite-difference steps, rad/s and m/s²
    x0, x1 = states[:, :-1].reshape(-1, 5), states[:, 1:].reshape(-1, 5)

    def residual(u):                                           # [M,2] position misfit, m
        end, _ = simulate_ks(x0, u[:, 0], u[:, 1], num_steps=1, dt=0.1, substeps=10, vehicle=p)
        return x1[:, :2] - end[:, -1, :2]

    u = np.zeros((len(x0), 2))
    for _ in range(iters):                                     # bounded Gauss-Newton on a near-linear 2x2 fit
        r = residual(u)
        jac = np.stack([(residual(u + np.eye(2)[k] * eps[k]) - r) / eps[k] for k in range(2)], axis=2)
        free = u - np.linalg.solve(jac + 1e-12 * np.eye(2), r[..., None])[..., 0]
        candidates = [np.clip(free, lo, hi)]
        for k in range(2):                                     # or one input at a bound, the other fitted
            o = 1 - k
            for bound in (lo[k], hi[k]):
                c = u.copy()
                c[:, k] = bound
                r_k = r + jac[:, :, k] * (bound - u[:, k])[:, None]
                step = -(jac[:, :, o] * r_k).sum(1) / np.maximum((jac[:, :, o] ** 2).sum(1), 1e-18)
                c[:, o] = np.clip(u[:, o] + step, lo[o], hi[o])
                candidates.append(c)
        predicted = np.stack([np.linalg.norm(r + np.einsum("nij,nj->ni", jac, c - u), axis=1) for c in candidates], 1)
        u = np.stack(candidates, 1)[np.arange(len(u)), predicted.argmin(1)]
    fits = (np.abs(residual(u)) < margin).all(axis=1)
    return np.asarray(fits.reshape(states.shape[0], -1).all(axis=1), dtype=bool)


def _raw_primitives(grid: PrimitiveGrid) -> np.ndarray:
    """``[R,6,5]`` (x, y, steer, v, yaw) of the accepted primitives and their mirrors, before the loader."""
    p = bmw320i()
    pairs, owner = _candidates(grid, p)
    accel = (pairs[:, 2] - pairs[:, 0]) / grid.duration
    rate = (pairs[:, 3] - pairs[:, 1]) / grid.duration
    state0 = np.zeros((len(pairs), 5))
    state0[:, 2], state0[:, 3] = pairs[:, 1], pairs[:, 0]
    states, valid = simulate_ks(state0, rate, accel, num_steps=grid.num_steps, dt=grid.dt, substeps=grid.substeps,
                                integrator=grid.integrator, friction_check=grid.friction_check, vehicle=p)
    keep = _apply_quirk(valid, owner) if grid.original_quirk else np.ones(len(valid), dtype=bool)
    keep &= valid == STATES_PER_PRIMITIVE          # cut-short primitives end off the grid
    s = states[keep]
    if grid.validator == "position_fit":
        s = s[_position_fit_ok(s, p)]
    flip = np.array([1.0, -1.0, -1.0, 1.0, -1.0])
    identical = np.asarray(np.isclose(s, s * flip).all(axis=(1, 2)), dtype=bool)
    if grid.validator == "position_fit":           # GSMP appended every mirror, straight ones too
        identical = np.zeros(len(s), dtype=bool)
    return np.concatenate([s, s[~identical] * flip])


@dataclass(frozen=True)
class PrimitiveCounts:
    """Counts through the pipeline: ``raw`` generated (mirrors included), ``unique`` after the
    loader's dedupe, ``loaded`` after pruning, ``off_grid`` raw primitives whose end speed misses
    the speed grid by more than the successor tolerance (v_switch saturation)."""

    raw: int
    unique: int
    loaded: int
    off_grid: int
    mean_successors: float


def count_primitives(grid: PrimitiveGrid = PrimitiveGrid()) -> PrimitiveCounts:
    """The pipeline counts of :func:`generate_primitives` for ``grid``."""
    raw = _raw_primitives(grid)
    ends = raw[:, [0, -1]].reshape(len(raw), -1)
    speeds = grid.samples()[0]
    off_grid = np.abs(raw[:, -1, 3, None] - speeds[None, :]).min(axis=1) >= SUCCESSOR_TOLERANCE
    prims = generate_primitives(grid)
    return PrimitiveCounts(len(raw), len(np.unique(ends, axis=0)), len(prims), int(off_grid.sum()),
                           prims.mean_successors)


@functools.lru_cache(maxsize=16)
def generate_primitives(grid: PrimitiveGrid = PrimitiveGrid()) -> MotionPrimitives:
    """Generate, mirror and filter a BMW 320i KS primitive set (cached per grid, in memory).

    Returns the automaton (see :func:`ffjax.baselines.build_automaton`); the default grid
    (21 speeds x 17 steering angles) is the paper's, with the tutorial generator's rules (2071
    primitives); ``PrimitiveGrid.gsmp()`` applies the rules that made the paper's 2697 file.
    """
    raw = _raw_primitives(grid)
    x, y, steer, v, yaw = (raw[..., i] for i in range(5))
    return build_automaton(x, y, yaw, v, steer, dt=grid.dt, source=f"generated {grid}")
