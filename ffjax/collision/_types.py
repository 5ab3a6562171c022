"""Containers that cross ``jax.jit``: the checker's configuration, its obstacle input and its result.

Ego reference point: every ego pose handed to the checker is the **centre of
the footprint** (the middle of the rectangle, not the rear axle). Callers with
rear-axle states convert them with :func:`ffjax.collision.rear_axle_to_center`.
"""
from __future__ import annotations

import jax
from flax import struct

from ffjax._typing import HostOrDevice
from ffjax.vehicle import EGO_VEHICLE

#: ``num_modes`` value meaning "every prediction mode counts" (clipped to K).
ALL_MODES = 1 << 20


@struct.dataclass
class CollisionConfig:
    """Ego footprint, safety margins and mode selection (all traced).

    Changing any field keeps the compiled kernel: every field is a traced
    leaf, so a sweep over margins or modes does not recompile.

    Attributes:
      ego_length: ego footprint length, m (default: ``ffjax.vehicle.EGO_VEHICLE``, the CommonRoad BMW 320i).
      ego_width: ego footprint width, m.
      margin_lon: longitudinal inflation **per side**, m: the ego box becomes
        ``ego_length + 2 * margin_lon`` long.
      margin_lat: lateral inflation **per side**, m: the ego box becomes
        ``ego_width + 2 * margin_lat`` wide.
      num_modes: how many of each obstacle's most probable modes count
        (1 = top-1, 2 = top-2, ...; values >= K mean all K modes). Ties in
        probability go to the lower mode index.
      broad_phase_busy: (static) fraction of the M obstacles, those with the
        most near candidates, that the broad phase tests against every
        candidate (``ceil(busy * M)`` of them).
      broad_phase_tiers: (static) budgets for the other obstacles: each is
        tested exactly against at most ``ceil(t * N)`` compacted near
        candidates, for the smallest tier t that holds them all; if none
        does, every pair is tested (same answer, no saving).
    """

    ego_length: float = EGO_VEHICLE.length
    ego_width: float = EGO_VEHICLE.width
    margin_lon: float = 0.0
    margin_lat: float = 0.0
    num_modes: int = ALL_MODES
    broad_phase_busy: float = struct.field(pytree_node=False, default=0.25)
    broad_phase_tiers: tuple = struct.field(pytree_node=False, default=(1 / 16, 1 / 4))


@struct.dataclass
class CollisionResult:
    """Per (candidate, obstacle) answers of :func:`check_collisions`.

    Attributes:
      collision_free: ``[N,M]`` bool, True when the candidate's footprint
        overlaps none of the obstacle's selected modes at any step.
      first_collision_step: ``[N,M]`` int32, the first step index at which
        some selected mode overlaps the ego footprint; ``S`` where none does.
      min_distance: ``[N,M]`` float32, m, a distance proxy for costs: the
        minimum over steps and selected modes of (centre distance - ego
        bounding radius - obstacle bounding radius), clipped at 0. Bounding
        radii are half-diagonals of the (inflated) rectangles, so the proxy
        is a lower bound of the true clearance and 0 whenever boxes touch.
      exact_pairs: ``[]`` int32, how many (candidate, obstacle) pair slots the
        exact rectangle test ran on (busy obstacles times N plus the others
        times the chosen tier's capacity; N*M without the broad phase or when
        no tier holds the near pairs).
    """

    collision_free: jax.Array  # [N,M] bool
    first_collision_step: jax.Array  # [N,M] int32
    min_distance: jax.Array  # [N,M] float32
    exact_pairs: jax.Array  # [] int32


@struct.dataclass
class ObstacleWindow:
    """The predicted obstacles over the S checked steps (input of :func:`check_collisions`).

    Attributes:
      xy: ``[M,K,S,2]`` predicted footprint centres of M obstacles in K modes, m.
      yaw: ``[M,K,S]`` predicted headings, rad (see :func:`heading_from_positions`
        for predictors without yaw).
      prob: ``[M,K]`` mode probabilities (the most probable ``num_modes`` count).
      length, width: ``[M]`` obstacle footprint, m (0 is allowed: a point).
    """

    xy: HostOrDevice
    yaw: HostOrDevice
    prob: HostOrDevice
    length: HostOrDevice
    width: HostOrDevice

    @property
    def num_obstacles(self) -> int:
        """M."""
        return self.xy.shape[0]
