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
4. The original generator aborts the remaining end states of a start state
   once a candidate fails at its very first step (its feasibility check
   raises on a one-state trajectory and the loop ``break``s). That quirk
   decides which primitives exist, so it is reproduced (``original_quirk``).
5. Mirror (y, yaw, steer -> -y, -yaw, -steer) unless the mirror is identical,
   then filter like the loader (dedupe, successors, prune; primitives cut
   short are dropped, they end off the grid).

States are rear-axle referenced, starting at x = y = yaw = 0.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Literal

import numpy as np
from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

from ._primitives import STATES_PER_PRIMITIVE, MotionPrimitives, build_automaton

__all__ = ["PrimitiveGrid", "generate_primitives", "simulate_ks", "KSParameters", "bmw320i"]


@dataclass(frozen=True)
class KSParameters:
    """The kinematic single-track parameters the generator and planner need (SI units)."""

    wheelbase: float       # l = a + b, m
    rear_to_center: float  # b, rear axle to the footprint centre, m
    steer_max: float       # rad
    steer_rate_max: float  # rad/s
    a_max: float           # m/s²
    v_switch: float        # m/s
    v_min: float
    v_max: float
    length: float
    width: float


@functools.lru_cache(maxsize=1)
def bmw320i() -> KSParameters:
    """BMW 320i (commonroad-vehicle-models ``parameters_vehicle2``; read on first use, not at import)."""
    p = parameters_vehicle2()
    return KSParameters(p.a + p.b, p.b, p.steering.max, p.steering.v_max, p.longitudinal.a_max,
                        p.longitudinal.v_switch, p.longitudinal.v_min, p.longitudinal.v_max, p.l, p.w)


@dataclass(frozen=True)
class PrimitiveGrid:
    """Sampling grid of a primitive set (commonroad-search's generator configuration).

    The paper's 2697 set is ``PrimitiveGrid(num_v=21, num_steer=9)``; the shared XML sets are
    ``num_v`` 6 / 11 / 21 with ``num_steer`` 7 / 7 / 2.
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
                vehicle: KSParameters | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Integrate N KS trajectories with constant inputs and DC's per-step validity test.

    Args:
        state0: ``[N,5]`` rear-axle states (x m, y m, steer rad, v m/s, yaw rad).
        steer_rate, accel: ``[N]`` constant inputs, rad/s and m/s².
        num_steps: steps of ``dt`` seconds.
        vehicle: KS parameters (default: :func:`bmw320i`).

    Returns:
        ``states [N,num_steps+1,5]`` and ``valid_steps [N]`` int: how many states (including the
        initial one) are valid before the first step whose start state fails the friction circle.
    """
    vehicle = vehicle if vehicle is not None else bmw320i()
    state = np.asarray(state0, dtype=np.float64)
    out = [state]
    ok = np.ones(len(state), dtype=bool)
    valid = np.ones(len(state), dtype=np.int64)
    h = dt / substeps
    for _ in range(num_steps):
        yaw_rate = state[:, 3] / vehicle.wheelbase * np.tan(state[:, 2])
        ok &= accel ** 2 + (state[:, 3] * yaw_rate) ** 2 <= vehicle.a_max ** 2
        for _ in range(substeps):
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


@functools.lru_cache(maxsize=16)
def generate_primitives(grid: PrimitiveGrid = PrimitiveGrid()) -> MotionPrimitives:
    """Generate, mirror and filter a BMW 320i KS primitive set (cached per grid, in memory).

    Returns the automaton (see :func:`ffjax.baselines.build_automaton`); ``len()`` of the
    default grid (21 speeds x 17 steering angles) is the size of the paper's set.
    """
    p = bmw320i()
    pairs, owner = _candidates(grid, p)
    accel = (pairs[:, 2] - pairs[:, 0]) / grid.duration
    rate = (pairs[:, 3] - pairs[:, 1]) / grid.duration
    state0 = np.zeros((len(pairs), 5))
    state0[:, 2], state0[:, 3] = pairs[:, 1], pairs[:, 0]
    states, valid = simulate_ks(state0, rate, accel, num_steps=grid.num_steps, dt=grid.dt,
                                substeps=grid.substeps, integrator=grid.integrator, vehicle=p)
    keep = _apply_quirk(valid, owner) if grid.original_quirk else np.ones(len(valid), dtype=bool)
    keep &= valid == STATES_PER_PRIMITIVE          # cut-short primitives end off the grid
    s = states[keep]
    x, y, steer, v, yaw = (s[..., i] for i in range(5))
    mirror = ~(np.isclose(y, -y).all(1) & np.isclose(steer, -steer).all(1) & np.isclose(yaw, -yaw).all(1))
    x = np.concatenate([x, x[mirror]])
    y, yaw, steer = (np.concatenate([a, -a[mirror]]) for a in (y, yaw, steer))
    v = np.concatenate([v, v[mirror]])
    return build_automaton(x, y, yaw, v, steer, dt=grid.dt, source=f"generated {grid}")
