"""ffjax.collision: batched ego-vs-prediction collision checks in JAX.

The JAX core (:func:`check_collisions`, exact separating-axis rectangle tests
with a broad phase) takes ego pose arrays and an :class:`ObstacleWindow` and
returns arrays; the drivability-checker adapter (:func:`dc_collision_free`, :func:`boxes_collide_dc`,
:class:`RoadBoundaryChecker`) is the independent ground truth used by tests
and the simulator, and the only place that imports ``commonroad_dc``.

Ego poses are the **centre** of the footprint (see :func:`rear_axle_to_center`).
"""
from ffjax.collision._check import check_collisions, fusion_barrier
from ffjax.collision._drivability import DCHit, RoadBoundaryChecker, boxes_collide_dc, dc_collision_free
from ffjax.collision._geometry import heading_from_positions, rear_axle_to_center, select_modes
from ffjax.collision._sat import CONTACT_TOLERANCE, boxes_overlap
from ffjax.collision._types import ALL_MODES, CollisionConfig, CollisionResult, ObstacleWindow

__all__ = [
    "ALL_MODES",
    "CONTACT_TOLERANCE",
    "CollisionConfig",
    "CollisionResult",
    "fusion_barrier",
    "DCHit",
    "ObstacleWindow",
    "RoadBoundaryChecker",
    "boxes_collide_dc",
    "boxes_overlap",
    "check_collisions",
    "dc_collision_free",
    "heading_from_positions",
    "rear_axle_to_center",
    "select_modes",
]
