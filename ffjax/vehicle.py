"""The ego vehicle: CommonRoad vehicle type 2 (BMW 320i), the one place its footprint is written down.

Everything that needs the ego footprint (``WorldView`` defaults, ``CollisionConfig``, the
drivability-checker adapter, the motion-primitive baseline, the simulator) reads ``EGO_VEHICLE``.
It is a leaf module (no imports from the project) so that every layer, ``collision`` included,
can use it without an upward arrow.

The numbers are those of commonroad-vehicle-models' ``parameters_vehicle2`` (``l``, ``w``); they are
written here rather than read at import because reading that file costs a YAML parse on every
import (``tests/world/test_world_vehicle.py`` checks that both agree).
"""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["VehicleType", "EGO_VEHICLE"]


@dataclass(frozen=True)
class VehicleType:
    """A CommonRoad vehicle type: its id in commonroad-vehicle-models and its footprint.

    Attributes:
        name: the car it models.
        commonroad_id: the vehicle type id (``parameters_vehicle<id>``).
        length, width: footprint of the body rectangle, m.
    """

    name: str
    commonroad_id: int
    length: float
    width: float


#: The ego of every episode (the paper's CommonRoad vehicle: type 2, BMW 320i).
EGO_VEHICLE = VehicleType(name="BMW 320i", commonroad_id=2, length=4.508, width=1.610)
