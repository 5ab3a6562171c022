"""CommonRoad solutions of scenario runs: the driven trajectory as a KS / BMW 320i ``PlanningProblemSolution``,
judged by the drivability checker's ``valid_solution`` checks one by one (so the failing check is named; the
road boundary one asked of the simulator's road boundary, ``_boundary_ok``), written as a CommonRoad solution XML.

KS states are (position, steering angle, velocity, orientation, time step); the position is the footprint
centre like the planning problem's initial state (the checker compares the first state with it), the
steering angle ``atan(kappa * wheelbase)`` with the BMW 320i's wheelbase. Runs driven by the KS follower
(``_ks_follow``) are written as *input-vector* solutions (steering angle speed, acceleration per step), which
the checker simulates from the initial state: its state-trajectory check reconstructs each step's input by
an optimisation over position and orientation only, which misses steering rates near the 0.4 rad/s limit
and rejected KS-exact trajectories (BEL_Putte-10_2: 5 of 33 transitions). The check runs against the
scenario without the obstacles the run dropped as the ego's own recorded vehicle, and against a problem set
holding only the solved problem (``solved_all_problems`` asks for every problem of the set).
"""
from __future__ import annotations

import copy
import math
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from ffjax.vehicle import bmw320i

__all__ = ["SolutionVerdict", "check_solution", "ks_trajectory", "make_solution", "write_solution"]


@dataclass(frozen=True)
class SolutionVerdict:
    """The solution checker's verdict: valid, and the first failing check with its message ('' when valid)."""

    valid: bool
    failed_check: str = ""
    message: str = ""


def ks_trajectory(states: list[dict], first_step: int):
    """A CommonRoad ``Trajectory`` of ``KSState`` from driven states (dicts with x, y, yaw, v, kappa), one
    per scenario time step from ``first_step``."""
    from commonroad.scenario.state import KSState  # noqa: PLC0415
    from commonroad.scenario.trajectory import Trajectory  # noqa: PLC0415

    wheelbase = bmw320i().wheelbase
    ks = [KSState(time_step=first_step + k, position=np.array([st["x"], st["y"]]),
                  steering_angle=float(math.atan(st["kappa"] * wheelbase)), velocity=float(st["v"]),
                  orientation=float(st["yaw"])) for k, st in enumerate(states)]
    return Trajectory(first_step, cast(Any, ks))      # list invariance: a KSState list is a TraceState list


def input_trajectory(states: list[dict], first_step: int):
    """A CommonRoad ``Trajectory`` of ``InputState`` (steering angle speed, acceleration) from the inputs the
    KS follower applied (``states[1:]`` hold the inputs that led to them), from ``first_step``."""
    from commonroad.scenario.state import InputState  # noqa: PLC0415
    from commonroad.scenario.trajectory import Trajectory  # noqa: PLC0415

    inputs = [InputState(time_step=first_step + k, steering_angle_speed=float(st["steering_rate"]),
                         acceleration=float(st["a"])) for k, st in enumerate(states[1:])]
    return Trajectory(first_step, cast(Any, inputs))


def make_solution(scenario, problem_id: int, states: list[dict], first_step: int, *, inputs: bool = False):
    """The CommonRoad ``Solution`` (KS, BMW 320i, cost JB1) of one planning problem: the driven states, or
    with ``inputs`` the KS inputs that drove them (the checker then simulates them)."""
    from commonroad.common.solution import (  # noqa: PLC0415
        CostFunction,
        PlanningProblemSolution,
        Solution,
        VehicleModel,
        VehicleType,
    )

    trajectory = input_trajectory(states, first_step) if inputs else ks_trajectory(states, first_step)
    pps = PlanningProblemSolution(planning_problem_id=problem_id, vehicle_model=VehicleModel.KS,
                                  vehicle_type=VehicleType.BMW_320i, cost_function=CostFunction.JB1,
                                  trajectory=trajectory)
    return Solution(scenario.scenario_id, [pps])


def _checked_scenario(scenario, dropped: list[int]):
    if not dropped:
        return scenario
    scenario = copy.deepcopy(scenario)
    for obstacle_id in dropped:
        obstacle = scenario.obstacle_by_id(obstacle_id)
        if obstacle is not None:
            scenario.remove_obstacle(obstacle)
    return scenario


def _boundary_ok(scenario, problems, solution) -> bool:
    """``boundary_collision``, asked of ``ffjax.collision.RoadBoundaryChecker`` (the road boundary the simulator
    judges off-road with) on the states the solution's inputs give, in every installation. The checker's own
    test triangulates the boundary with the (non-free) ``triangle`` package, which only the ``peers`` extra
    brings: with it installed, the same runs were judged by another boundary (and the triangulation raised on
    DEU_AachenBendplatz-1_80), and the reactive peer, which needs that extra, would have been judged
    differently from a base installation's ffjax."""
    from ffjax.collision import RoadBoundaryChecker  # noqa: PLC0415
    from ffjax.vehicle import EGO_VEHICLE  # noqa: PLC0415

    pps = solution.planning_problem_solutions[0]
    if pps.trajectory_type.name in ("Input", "PMInput"):
        from commonroad_dc.feasibility.vehicle_dynamics import VehicleDynamics  # noqa: PLC0415

        dynamics = VehicleDynamics.from_model(pps.vehicle_model, pps.vehicle_type)
        problem = problems.planning_problem_dict[pps.planning_problem_id]
        trajectory = dynamics.simulate_trajectory(problem.initial_state, pps.trajectory, scenario.dt)
    else:
        trajectory = pps.trajectory
    states = [] if trajectory is None else trajectory.state_list[1:]
    if not states:
        return True
    xy = np.array([getattr(st, "position") for st in states])       # KS states: every one has both
    yaw = np.array([getattr(st, "orientation") for st in states])
    hits = RoadBoundaryChecker(scenario.lanelet_network).collides(xy[:, 0], xy[:, 1], yaw, EGO_VEHICLE.length,
                                                                  EGO_VEHICLE.width)
    return not bool(np.asarray(hits).any())


def check_solution(scenario, problem, solution, *, dropped: tuple[int, ...] | list[int] = ()) -> SolutionVerdict:
    """Run ``valid_solution``'s checks in its order; the first that fails (returns False or raises) is named."""
    from commonroad.planning.planning_problem import PlanningProblemSet  # noqa: PLC0415
    from commonroad_dc.feasibility import solution_checker as sc  # noqa: PLC0415

    scenario = _checked_scenario(scenario, list(dropped))
    problems = PlanningProblemSet([problem])
    checks = [
        ("solved_all_problems", lambda: sc.solved_all_problems(problems, solution)),
        ("starts_at_correct_state", lambda: sc.starts_at_correct_state(solution, problems)),
        ("goal_reached", lambda: sc.goal_reached(scenario, problems, solution)),
        ("obstacle_collision", lambda: not sc.obstacle_collision(scenario, problems, solution)),
        ("boundary_collision", lambda: _boundary_ok(scenario, problems, solution)),
        ("feasibility", lambda: all(r[0] for r in sc.solution_feasible(solution, scenario.dt, problems).values())),
    ]
    for name, check in checks:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ok = bool(check())
        except Exception as err:  # noqa: BLE001 - the checker raises its own exception per failed check
            return SolutionVerdict(False, name, f"{type(err).__name__}: {err}"[:300])
        if not ok:
            return SolutionVerdict(False, name, "check returned False")
    return SolutionVerdict(True)


def write_solution(solution, folder: str | Path) -> Path:
    """Write ``solution`` as CommonRoad solution XML into ``folder`` (overwrites); returns the file,
    ``solution_<benchmark id>_<planning problem ids>.xml`` (a file with several planning problems gets one
    solution file per problem run)."""
    from commonroad.common.solution import CommonRoadSolutionWriter  # noqa: PLC0415

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    writer = CommonRoadSolutionWriter(solution)
    problems = "_".join(str(p.planning_problem_id) for p in solution.planning_problem_solutions)
    name = f"solution_{solution.benchmark_id}_{problems}.xml"
    writer.write_to_file(output_path=str(folder), filename=name, overwrite=True)
    return folder / name
