"""The primitive counts of the documented generator rules (the 2697 account) and of the shared XMLs.

The published 2697 file (commonroad-search's BMW320i Vstep 1.0 "SAstep 0.27" set, spec section 1) is
3066 raw -> 2858 unique -> 2697 loaded. ``PrimitiveGrid.gsmp()`` regenerates all of its 2697 primitives
(bit-identical against the SM pickle, checked by hand: that pickle is not in the repository) plus 12,
which hang on two 0.1 s transitions within 1.2 mm of the old checker's 0.02 m margin.
"""
from __future__ import annotations

import numpy as np
import pytest
from _baseline_world import SET_167, SET_207, SET_524, primitive_file

from ffjax.baselines import (
    PrimitiveCounts,
    PrimitiveGrid,
    count_primitives,
    generate_primitives,
    load_primitives,
    read_primitive_file,
    simulate_ks,
)

STEER_STEP = 1.066 / 8          # rad, the 17-angle grid


def _counts(c: PrimitiveCounts) -> tuple[int, int, int, int]:
    return c.raw, c.unique, c.loaded, c.off_grid


def test_default_rules_count_is_unchanged():
    """The baseline's default set (tutorial generator rules) stays 2071; without its quirk 2925."""
    c = count_primitives(PrimitiveGrid())
    assert _counts(c) == (2559, 2552, 2071, 92)
    assert c.loaded == len(generate_primitives(PrimitiveGrid()))
    assert count_primitives(PrimitiveGrid(original_quirk=False)).loaded == 2925


def test_gsmp_rules_count_next_to_the_published_set():
    c = count_primitives(PrimitiveGrid.gsmp())
    assert _counts(c) == (3070, 2862, 2709, 100)     # published: 3066 / 2858 / 2697
    assert c.mean_successors == pytest.approx(21.22, abs=0.01)    # published 21.24
    # Each rule matters: without the position fit or with exact integration the counts move far away.
    assert count_primitives(PrimitiveGrid.gsmp(validator="none")).loaded == 2899
    assert count_primitives(PrimitiveGrid.gsmp(integrator="rk4", substeps=10)).loaded == 2837


def test_gsmp_set_has_the_published_numbers():
    prims = generate_primitives(PrimitiveGrid.gsmp())
    steer_steps = (prims.steer[:, -1] - prims.steer[:, 0]) / STEER_STEP
    np.testing.assert_allclose(steer_steps, np.round(steer_steps), atol=1e-9)
    assert set(np.round(steer_steps).astype(int)) == {-1, 0, 1}        # at most one grid step per primitive
    straight = np.flatnonzero(np.isclose(prims.v[:, 0], 5.0) & np.isclose(prims.v[:, -1], 6.0)
                              & (prims.steer == 0).all(1))
    assert len(straight) == 1
    assert prims.x[straight[0], -1] == pytest.approx(2.725, abs=1e-9)    # Euler 0.05 s; exact 2.75
    ends = {(v, s, y) for v, s, y in np.round(np.stack([prims.v[:, -1], prims.steer[:, -1], prims.y[:, -1]], 1), 6)}
    assert all((v, -s + 0.0, -y + 0.0) in ends for v, s, y in ends)     # mirrored


def test_v_switch_saturation_ends_off_the_grid():
    """4 -> 9 m/s asks for 10 m/s²; above v_switch (7.319 m/s) the KS model clips it: 8.995 m/s."""
    state0 = np.array([[0.0, 0.0, 0.0, 4.0, 0.0]])
    states, valid = simulate_ks(state0, np.zeros(1), np.full(1, 10.0), num_steps=5, dt=0.1, substeps=2,
                                integrator="euler")
    assert valid[0] == 6 and states[0, -1, 3] == pytest.approx(8.995, abs=5e-4)
    exact, _ = simulate_ks(state0, np.zeros(1), np.full(1, 8.0), num_steps=5)
    assert exact[0, -1, 3] == pytest.approx(8.0, abs=1e-9)            # below the limit: on the grid


def test_substep_friction_check_and_position_fit_reject_more():
    """(4, 1.066) -> (4, 1.066): 11.3 m/s² lateral passes the friction circle, but its Euler positions
    miss the exact model by more than 0.02 m in a 0.1 s step, so the old checker rejects it."""
    def has(prims, v0, d0, v1, d1):
        return len(np.flatnonzero((np.abs(prims.v[:, 0] - v0) < 1e-6) & (np.abs(prims.steer[:, 0] - d0) < 1e-3)
                                  & (np.abs(prims.v[:, -1] - v1) < 1e-6) & (np.abs(prims.steer[:, -1] - d1) < 1e-3)))
    kept = generate_primitives(PrimitiveGrid.gsmp(validator="none"))
    fitted = generate_primitives(PrimitiveGrid.gsmp())
    assert has(kept, 4.0, 1.066, 4.0, 1.066) == 1 and has(fitted, 4.0, 1.066, 4.0, 1.066) == 0
    assert has(fitted, 4.0, 0.9328, 4.0, 0.9328) == 1
    step = count_primitives(PrimitiveGrid.gsmp(validator="none", friction_check="step"))
    assert step.raw > count_primitives(PrimitiveGrid.gsmp(validator="none")).raw


# Spec table (section 1): raw <Trajectory> elements and loaded counts of the shared files.
SPEC = {SET_167: (224, 167), SET_524: (685, 524), SET_207: (235, 207)}


@pytest.mark.parametrize("name", sorted(SPEC))
def test_shared_files_match_the_spec_table(shared_dir, name):
    raw, short = read_primitive_file(primitive_file(shared_dir, name))
    assert (len(raw) + short, len(load_primitives(primitive_file(shared_dir, name)))) == SPEC[name]
