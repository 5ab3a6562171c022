"""Primitive loading (counts of the shared sets), generation (constraints, agreement with the XMLs)."""
from __future__ import annotations

import numpy as np
import pytest
from _baseline_world import SET_167, SET_207, SET_524, primitive_file

from ffjax.baselines import (
    PrimitiveFileError,
    PrimitiveGrid,
    bmw320i,
    build_automaton,
    generate_primitives,
    load_primitives,
    read_primitive_file,
)

# Loaded counts after dedupe + successor pruning (commonroad-search's maneuver automaton).
SHARED_COUNTS = {SET_167: 167, SET_524: 524, SET_207: 207,
                 "V_10.0_10.0_Vstep_0_SA_-0.2_0.2_SAstep_0.4_T_0.5_Model_BMW320i.xml": 7,
                 "V_8.0_8.0_Vstep_0_SA_-0.2_0.2_SAstep_0.4_T_0.5_Model_BMW320i.xml": 7,
                 "V_9.0_9.0_Vstep_0_SA_-0.2_0.2_SAstep_0.2_T_0.5_Model_BMW_320i.xml": 7,
                 "V_9.0_9.0_Vstep_0_SA_-0.2_0.2_SAstep_0.4_T_0.5_Model_BMW320i.xml": 7}

# Grids of the shared sets: (num_v, num_steer, integrator, substeps). The 207 set was integrated with
# explicit Euler at 0.05 s (its stored x of a 0 -> 1 m/s primitive is 0.225 m, exact 0.25 m).
GRIDS = {SET_167: (6, 7, "rk4", 10), SET_524: (11, 7, "rk4", 10), SET_207: (21, 2, "euler", 2)}


@pytest.mark.parametrize("name", sorted(SHARED_COUNTS))
def test_loaded_counts_match_commonroad_search(shared_dir, name):
    prims = load_primitives(primitive_file(shared_dir, name))
    assert len(prims) == SHARED_COUNTS[name]
    assert prims.x.shape == (len(prims), 6)
    np.testing.assert_allclose(prims.x[:, 0], 0.0)
    np.testing.assert_allclose(prims.yaw[:, 0], 0.0)
    for i in range(len(prims)):            # every successor connects within 0.01 and none is missing
        succ = prims.successors(i)
        assert len(succ) > 0
        np.testing.assert_array_less(np.abs(prims.v[succ, 0] - prims.v[i, -1]), 0.01)
        np.testing.assert_array_less(np.abs(prims.steer[succ, 0] - prims.steer[i, -1]), 0.01)
        assert set(succ) == set(prims.starting_with(prims.v[i, -1], prims.steer[i, -1]))


def test_loader_errors_name_the_file(tmp_path):
    with pytest.raises(PrimitiveFileError, match="does not exist"):
        load_primitives(tmp_path / "missing.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<MotionPrimitiveFile><Trajectories>")
    with pytest.raises(PrimitiveFileError, match="bad.xml.*malformed"):
        load_primitives(bad)
    empty = tmp_path / "empty.xml"
    empty.write_text("<MotionPrimitiveFile><Trajectories/></MotionPrimitiveFile>")
    with pytest.raises(PrimitiveFileError, match="no <Trajectories>"):
        load_primitives(empty)
    state = "<x>0</x><y>0</y><orientation>0</orientation><steering_angle>0</steering_angle><time_step>0</time_step>"
    no_speed = tmp_path / "no_speed.xml"       # a state without <velocity>
    no_speed.write_text(f"<MotionPrimitiveFile><Trajectories><Trajectory><Initial>{state}</Initial>"
                        f"<Final>{state}</Final></Trajectory></Trajectories></MotionPrimitiveFile>")
    with pytest.raises(PrimitiveFileError, match="no_speed.xml.*lacks <velocity>"):
        load_primitives(no_speed)
    not_a_number = tmp_path / "nan_speed.xml"
    not_a_number.write_text(no_speed.read_text().replace("<time_step>", "<velocity>fast</velocity><time_step>"))
    with pytest.raises(PrimitiveFileError, match="<velocity> is not a number"):
        load_primitives(not_a_number)


def test_build_automaton_dedupes_and_prunes():
    # Two copies of a 0 -> 0 standstill primitive (one kept) and a 0 -> 1 m/s one without successor (pruned).
    z = np.zeros((3, 6))
    v = np.stack([np.zeros(6), np.zeros(6), np.linspace(0.0, 1.0, 6)])
    prims = build_automaton(z, z, z, v, z)
    assert len(prims) == 1 and list(prims.successors(0)) == [0]
    with pytest.raises(ValueError, match="no primitive has a successor"):
        build_automaton(z[2:], z[2:], z[2:], v[2:], z[2:])
    with pytest.raises(ValueError, match=r"\[N,6\]"):
        build_automaton(z[:, :5], z[:, :5], z[:, :5], v[:, :5], z[:, :5])


@pytest.mark.parametrize("name", sorted(GRIDS))
def test_generator_reproduces_shared_sets(shared_dir, name):
    num_v, num_steer, integrator, substeps = GRIDS[name]
    gen = generate_primitives(PrimitiveGrid(num_v=num_v, num_steer=num_steer, integrator=integrator,
                                            substeps=substeps))
    ref = load_primitives(primitive_file(shared_dir, name))
    assert len(gen) == len(ref)

    def key(p):
        return [tuple(np.round([p.v[i, 0], p.steer[i, 0], p.v[i, -1], p.steer[i, -1]], 3)) for i in range(len(p))]
    index = {k: i for i, k in enumerate(key(ref))}
    order = np.array([index[k] for k in key(gen)])           # every generated primitive exists in the file
    for field in ("x", "y", "yaw", "v", "steer"):
        np.testing.assert_allclose(getattr(gen, field), getattr(ref, field)[order], atol=1e-5, err_msg=field)
    assert gen.mean_successors == pytest.approx(ref.mean_successors)


def test_generated_primitives_satisfy_ks_constraints():
    prims = generate_primitives(PrimitiveGrid())              # the paper-like 21 speeds x 17 angles
    p, dt = bmw320i(), prims.dt
    assert np.all(np.abs(prims.steer) <= p.steer_max + 1e-9)
    steer_rate = np.diff(prims.steer, axis=1) / dt
    assert np.all(np.abs(steer_rate) <= p.steer_rate_max + 1e-9)
    accel = np.diff(prims.v, axis=1) / dt
    v_mid = 0.5 * (prims.v[:, 1:] + prims.v[:, :-1])
    pos_limit = np.where(v_mid > p.v_switch, p.a_max * p.v_switch / np.maximum(v_mid, 1e-9), p.a_max)
    assert np.all(accel <= pos_limit + 0.05) and np.all(accel >= -p.a_max - 1e-9)
    yaw_rate = prims.v * np.tan(prims.steer) / p.wheelbase
    assert np.all(accel ** 2 + (prims.v[:, :-1] * yaw_rate[:, :-1]) ** 2 <= p.a_max ** 2 + 1e-6)  # friction circle
    # KS kinematics: heading change = integral of v tan(steer) / l, displacement along the heading (trapezoid).
    np.testing.assert_allclose(np.diff(prims.yaw, axis=1), 0.5 * dt * (yaw_rate[:, 1:] + yaw_rate[:, :-1]), atol=2e-3)
    step = np.hypot(np.diff(prims.x, axis=1), np.diff(prims.y, axis=1))
    np.testing.assert_allclose(step, 0.5 * dt * (prims.v[:, 1:] + prims.v[:, :-1]), atol=2e-3)
    # Constant inputs over each primitive; mirrored set; every speed of the grid reachable.
    np.testing.assert_allclose(np.ptp(accel, axis=1)[np.all(v_mid <= p.v_switch, axis=1)], 0.0, atol=1e-6)
    np.testing.assert_allclose(np.ptp(steer_rate, axis=1), 0.0, atol=1e-6)
    ends = {tuple(np.round([prims.v[i, -1], prims.steer[i, -1], prims.y[i, -1]], 4)) for i in range(len(prims))}
    assert all((v, -s, -y) in ends for v, s, y in ends)
    np.testing.assert_allclose(np.unique(prims.initial_grid()[:, 0]), np.arange(21.0))
    assert len(np.unique(prims.initial_grid()[:, 1].round(4))) == 17


def test_paper_grid_count_and_cache():
    """The 21 x 17 grid: the count this generator gives (the paper reports 2697, see the report)."""
    grid = PrimitiveGrid()
    prims = generate_primitives(grid)
    assert generate_primitives(PrimitiveGrid()) is prims      # lru_cache per grid
    assert len(prims) == 2071
    assert 19.0 < prims.mean_successors < 21.0
    euler = generate_primitives(PrimitiveGrid(integrator="euler", substeps=2))
    assert len(euler) == 2083
    assert len(generate_primitives(PrimitiveGrid(original_quirk=False))) == 2925


def test_read_primitive_file_reports_short_primitives(shared_dir):
    raw, short = read_primitive_file(primitive_file(shared_dir, SET_167))
    assert raw.shape[1:] == (6, 5) and raw.shape[0] + short == 224 and short > 0
