"""The ego vehicle: one footprint, the CommonRoad vehicle type's, used by every default."""
from __future__ import annotations

import inspect

from vehiclemodels.parameters_vehicle2 import parameters_vehicle2

from ffjax.baselines import SearchProblem, bmw320i
from ffjax.collision import CollisionConfig, boxes_collide_dc
from ffjax.interface import WorldView
from ffjax.vehicle import EGO_VEHICLE


def test_ego_vehicle_is_commonroad_vehicle_type_2():
    p = parameters_vehicle2()
    assert EGO_VEHICLE.commonroad_id == 2
    assert (EGO_VEHICLE.length, EGO_VEHICLE.width) == (float(p.l), float(p.w)) == (4.508, 1.610)
    assert (bmw320i().length, bmw320i().width) == (EGO_VEHICLE.length, EGO_VEHICLE.width)


def test_every_footprint_default_is_the_ego_vehicle():
    defaults = [
        (WorldView.__dataclass_fields__["ego_length"].default, WorldView.__dataclass_fields__["ego_width"].default),
        (CollisionConfig().ego_length, CollisionConfig().ego_width),
        (SearchProblem.__dataclass_fields__["ego_length"].default,
         SearchProblem.__dataclass_fields__["ego_width"].default),
        tuple(inspect.signature(boxes_collide_dc).parameters[k].default for k in ("ego_length", "ego_width")),
    ]
    assert all(d == (EGO_VEHICLE.length, EGO_VEHICLE.width) for d in defaults), defaults
