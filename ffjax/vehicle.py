"""The ego vehicle: CommonRoad vehicle type 2 (BMW 320i), the one place its footprint is written down.

Everything that needs the ego footprint (``WorldView`` defaults, ``CollisionConfig``, the
drivability-checker adapter, the motion-primitive baseline, the simulator) reads ``EGO_VEHICLE``.
It is a leaf module (no imports from the project) so that every layer, ``collision`` included,
can use it without an upward arrow.

The numbers are those of commonroad-vehicle-models' ``parameters_vehicle2`` (``l``, ``w``); they are
written here rather than read at import because reading that file costs a YAML parse on every
import (``tests/world/test_world_vehicle.py`` checks that both agree). The kinematic single-track
parameters (``bmw320i()``: wheelbase, steering and acceleration limits), which the motion-primitive
generator and the simulator's KS follower need, are read from that file on first use.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

__all__ = ["VehicleType", "EGO_VEHICLE", "KSParameters", "bmw320i"]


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


@dataclass(frozen=True)
class KSParameters:
    """The kinematic single-track parameters of a vehicle type (SI units)."""

    wheelbase: float       # l = a + b, m
    rear_to_center: float  # b, rear axle to the footprint centre, m
    steer_max: float       # rad
    steer_rate_max: float  # rad/s
    a_max: float           # m/s²
    v_switch: float        # m/s: above it the acceleration bound falls as a_max * v_switch / v
    v_min: float
    v_max: float
    length: float
    width: float


@functools.lru_cache(maxsize=1)
def bmw320i() -> KSParameters:
    """BMW 320i (commonroad-vehicle-models ``parameters_vehicle2``; read on first use, not at import)."""
    from vehiclemodels.parameters_vehicle2 import parameters_vehicle2  # noqa: PLC0415 - a YAML parse

    p = parameters_vehicle2()
    return KSParameters(p.a + p.b, p.b, p.steering.max, p.steering.v_max, p.longitudinal.a_max,
                        p.longitudinal.v_switch, p.longitudinal.v_min, p.longitudinal.v_max, p.l, p.w)
