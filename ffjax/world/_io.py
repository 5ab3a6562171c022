"""Reading and writing CommonRoad XML with commonroad-io, with clear errors."""
from __future__ import annotations

import logging
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.scenario.scenario import Scenario

from ._errors import ScenarioError

log = logging.getLogger(__name__)

__all__ = ["LoadedScenario", "load_scenario", "write_scenario"]


@dataclass(frozen=True)
class LoadedScenario:
    """A CommonRoad scenario with its planning problems and where it came from."""

    scenario: Scenario
    planning_problems: PlanningProblemSet
    source: str

    @property
    def dt(self) -> float:
        return float(self.scenario.dt)

    def planning_problem(self, problem_id: int | None = None) -> PlanningProblem:
        """The planning problem with ``problem_id`` (the first one when None)."""
        problems = self.planning_problems.planning_problem_dict
        if not problems:
            raise ScenarioError(self.source, "scenario has no planning problem")
        if problem_id is None:
            return problems[min(problems)]
        if problem_id not in problems:
            raise ScenarioError(self.source, f"no planning problem with id {problem_id} "
                                             f"(has {sorted(problems)})")
        return problems[problem_id]


def load_scenario(path: str | Path, *, require_planning_problem: bool = False) -> LoadedScenario:
    """Read any CommonRoad XML file and check what the planner relies on.

    Raises ``ScenarioError`` naming the file for: a missing file, malformed
    XML, a file commonroad-io cannot read, lanelets with fewer than two
    vertices, and (when ``require_planning_problem``) no planning problem.
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(path, "file does not exist")
    try:
        ET.parse(path)
    except ET.ParseError as err:
        raise ScenarioError(path, f"malformed XML ({err})") from err
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scenario, problems = CommonRoadFileReader(str(path)).open()
    except AssertionError as err:
        # commonroad-io asserts on polylines with fewer than two vertices while reading.
        if "polyline" in str(err):
            raise ScenarioError(path, f"a lanelet bound has fewer than two vertices ({err})") from err
        raise ScenarioError(path, f"commonroad-io cannot read it (AssertionError: {err})") from err
    except (ValueError, KeyError, AttributeError, TypeError, IndexError) as err:
        raise ScenarioError(path, f"commonroad-io cannot read it ({type(err).__name__}: {err})") from err
    for lanelet in scenario.lanelet_network.lanelets:
        for side in ("left_vertices", "center_vertices", "right_vertices"):
            vertices = getattr(lanelet, side)
            if vertices is None or len(vertices) < 2:
                raise ScenarioError(path, f"lanelet {lanelet.lanelet_id} has fewer than two {side}")
    loaded = LoadedScenario(scenario, problems, str(path))
    if require_planning_problem:
        loaded.planning_problem()
    return loaded


def write_scenario(loaded: LoadedScenario, path: str | Path) -> Path:
    """Write a scenario and its planning problems to CommonRoad XML (overwrites)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = CommonRoadFileWriter(loaded.scenario, loaded.planning_problems, author="ffjax",
                                  affiliation="ffjax", source="ffjax built-in map", tags=set())
    writer.write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path
