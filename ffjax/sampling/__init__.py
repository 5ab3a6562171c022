"""ffjax.sampling: JAX-vectorized Frenet candidate sampling (see DESIGN.md).

One jit-compiled call turns a start state, a reference path table and a grid
of end conditions into every candidate trajectory: quartic/quintic
polynomials, Frenet → Cartesian, constraint masks and the paper's cost J.
Knows nothing of CommonRoad; takes and returns arrays and small dataclasses.
"""
from ffjax.sampling._config import SamplingConfig
from ffjax.sampling._grid import (
    EndGrid,
    FrenetStart,
    concat_grids,
    position_grid,
    ramp_grid,
    select_grid,
    velocity_keeping_grid,
)
from ffjax.sampling._path import PathSample, PathTable, path_at
from ffjax.sampling._poly import evaluate, jerk_integral, quartic_coefficients, quintic_coefficients
from ffjax.sampling._ramp import RampProfile, ramp_profile, ramp_stop_acc
from ffjax.sampling._reference import sample_candidates_numpy
from ffjax.sampling._sampler import MASK_NAMES, Candidates, frenet_to_cartesian, sample_candidates

__all__ = [
    "Candidates",
    "EndGrid",
    "FrenetStart",
    "MASK_NAMES",
    "PathSample",
    "PathTable",
    "SamplingConfig",
    "concat_grids",
    "evaluate",
    "frenet_to_cartesian",
    "jerk_integral",
    "path_at",
    "position_grid",
    "quartic_coefficients",
    "quintic_coefficients",
    "RampProfile",
    "ramp_grid",
    "ramp_profile",
    "ramp_stop_acc",
    "sample_candidates",
    "sample_candidates_numpy",
    "select_grid",
    "velocity_keeping_grid",
]
