"""Sampling configuration: the paper's weights and limits as a jit-friendly pytree."""
from __future__ import annotations

import jax.core
import numpy as np
from flax import struct


@struct.dataclass
class SamplingConfig:
    """Weights, limits and the planning time grid of one sampler.

    The grid fields are static (``pytree_node=False``): changing them changes
    array shapes and recompiles. Every other field is a traced scalar, so a new
    weight or limit reuses the compiled sampler. Override by keyword, e.g.
    ``dataclasses.replace(SamplingConfig(), w_jerk=0.5)`` or ``cfg.replace(...)``.

    Defaults are the paper's parameter table (DESIGN.md).

    Attributes:
      num_steps: S, points of the planning grid t_k = k·dt, k = 0..S-1 (static).
      dt: grid step, s (static).
      w_jerk: weight of ∫₀ᵀ (s‴² + l‴²) dt, 1/(m²/s⁵).
      w_time: weight of the horizon T, 1/s.
      w_err: weight of the squared end errors in l (m²) and s′ (m²/s²).
      a_max: bound on |s̈| and on the Cartesian tangential acceleration |a|, m/s².
      v_max: bound on the Cartesian speed v, m/s.
      kappa_max: bound on the Cartesian curvature |κ|, 1/m.
      kappa_min_speed: the curvature bound is checked only where the Cartesian speed
        v ≥ this, m/s (0 = everywhere, the paper). Near a standstill κ of a Frenet
        trajectory is the ratio of two vanishing terms (a stop with a lateral
        correction still settling has κ → ∞ as v → 0) while v²κ stays small.
      l_min: lower edge of the drivable corridor in the Frenet offset l, m.
      l_max: upper edge of the drivable corridor in l, m.
      reverse_tol: ṡ ≥ -reverse_tol everywhere, else the candidate reverses, m/s.
      v_stopped: below this Cartesian speed the vehicle counts as stopped:
        yaw is the reference heading and curvature that of the offset curve
        κ_ref/(1 − κ_ref·l) (see `frenet_to_cartesian`), m/s.
      lat_jerk_target: peak lateral jerk a lane change aims for, m/s³ (> 0). Each
        candidate's lateral quintic reaches (l_end, 0, 0) at its own duration
        ``T_lat = max(T, min(cbrt(60·|l_end − l0| / lat_jerk_target), lat_duration_max))``
        (l0 = the start's l), which may exceed T and the grid horizon: 60·d/T³ is
        the peak jerk of a rest-to-rest quintic over d, so from lateral rest the
        peak |l‴| is exactly the target unless clamped (a start with l̇, l̈ ≠ 0
        may exceed it). The default inf gives T_lat = T (every lane change ends
        with the longitudinal horizon).
      a_release_time: a start whose acceleration is beyond ``a_max`` (hard braking
        before this cycle, a recorded initial state) may keep that excess at t = 0
        if it shrinks linearly to 0 by this time, s: the bound on |s̈| and |a| at
        t is a_max + e0·max(0, 1 − t/a_release_time), e0 = the start's excess. 0
        (the paper's): every sample within a_max, so no candidate from such a
        start is feasible.
      lat_spatial_speed: below this start speed ṡ0 (m/s) the lateral motion is a quintic in
        the distance driven, not in time (Werling et al. 2010's low-speed mode): l = L(σ),
        σ = (s(t) − s0)/(s(T) − s0) ∈ [0, 1], L(0) = l0 with the start's slope dl/ds and
        bend d²l/ds² (|bend| ≤ kappa_max), L(1) = l_end at rest. Its heading and curvature then stay
        bounded as ṡ → 0, where a time quintic's lateral motion outruns the longitudinal one
        (κ of 4–300 1/m in the first step from 0.01 m/s: no candidate that drives off from a standstill
        with a lateral correction was feasible). T_lat = T; the lateral jerk cost is the grid's
        Σ l‴²·dt up to T; ``coeff_lat`` holds L's coefficients in σ. 0 (the paper's): never.
      lat_duration_max: upper bound of T_lat from the jerk target, s (> 0), so a
        tiny target or a far l_end never stretches a change absurdly (T_lat
        still ≥ T); a clamped change exceeds the jerk target.
    """

    num_steps: int = struct.field(pytree_node=False, default=26)
    dt: float = struct.field(pytree_node=False, default=0.2)
    w_jerk: float = 0.1
    w_time: float = 0.1
    w_err: float = 1.0
    a_max: float = 2.0
    v_max: float = 57.6
    kappa_max: float = 1.0
    kappa_min_speed: float = 0.0
    l_min: float = -1e3
    l_max: float = 1e3
    reverse_tol: float = 1e-3
    v_stopped: float = 1e-2
    lat_jerk_target: float = float("inf")
    lat_duration_max: float = 8.0
    a_release_time: float = 0.0
    lat_spatial_speed: float = 0.0

    def __post_init__(self) -> None:
        # Only static fields are checked: traced fields may be tracers here.
        if not isinstance(self.num_steps, (int, np.integer)) or self.num_steps < 2:
            raise ValueError(f"num_steps must be an int >= 2, got {self.num_steps!r}")
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive and finite, got {self.dt!r}")

    def check_lateral_duration(self) -> None:
        """Raises ValueError naming the field unless ``lat_jerk_target`` and
        ``lat_duration_max`` are > 0 (inf allowed); skipped for traced values."""
        for name in ("lat_jerk_target", "lat_duration_max"):
            value = getattr(self, name)
            if isinstance(value, jax.core.Tracer):
                continue
            if not np.asarray(value, np.float64) > 0:  # NaN fails too
                raise ValueError(f"SamplingConfig: {name} must be > 0 (inf allowed), got {value!r}")

    @property
    def grid_horizon(self) -> float:
        """Last time of the planning grid, (S − 1)·dt, s."""
        return (self.num_steps - 1) * self.dt

    def times(self) -> np.ndarray:
        """The planning grid t_k = k·dt, ``[S]`` float32, s."""
        return (np.arange(self.num_steps) * self.dt).astype(np.float32)
