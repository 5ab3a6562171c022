"""Reading and writing CommonRoad XML with commonroad-io, with clear errors."""
from __future__ import annotations

import logging
import warnings
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from commonroad.common.file_reader import CommonRoadFileReader
from commonroad.common.file_writer import CommonRoadFileWriter, OverwriteExistingFile
from commonroad.planning.planning_problem import PlanningProblem, PlanningProblemSet
from commonroad.scenario.scenario import Scenario

from ._errors import ScenarioError

log = logging.getLogger(__name__)

__all__ = ["LoadedScenario", "load_scenario", "write_scenario", "MAX_COORDINATE"]

#: Largest |coordinate| of a lanelet vertex, m: real maps span a few km around their origin; 1e8 m
#: coordinates made later stages allocate GiBs or overflow.
MAX_COORDINATE = 1e6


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

    Raises ``ScenarioError`` naming the file (and the lanelet and field where one is at fault) for: a
    missing file or a directory, malformed XML, a root that is not ``<commonRoad>``, no lanelets, duplicate
    lanelet ids, a file commonroad-io cannot read, lanelets with fewer than two vertices, non-finite
    vertices or vertices beyond ±``MAX_COORDINATE`` m, successors / predecessors / adjacent lanelets that
    do not exist, and (when ``require_planning_problem``) no planning problem.
    """
    path = Path(path)
    if path.is_dir():
        raise ScenarioError(path, "is a directory, not a CommonRoad XML file")
    if not path.is_file():
        raise ScenarioError(path, "file does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise ScenarioError(path, f"malformed XML ({err})") from err
    _check_xml(path, root)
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
    _check_lanelets(path, scenario.lanelet_network)
    loaded = LoadedScenario(scenario, problems, str(path))
    if require_planning_problem:
        loaded.planning_problem()
    return loaded


def _check_xml(path: Path, root: ET.Element) -> None:
    """The root is ``<commonRoad>`` with at least one lanelet, and no two lanelets share an id."""
    if root.tag != "commonRoad":
        raise ScenarioError(path, f"not a CommonRoad file (root element <{root.tag}>, expected <commonRoad>)")
    ids = [e.get("id") for e in root.iter("lanelet") if e.get("id") is not None]
    if not ids:
        raise ScenarioError(path, "no lanelets (empty <commonRoad> or no lanelet network)")
    repeated = sorted({i for i, n in Counter(ids).items() if n > 1}, key=lambda i: ids.index(i))
    if repeated:
        raise ScenarioError(path, f"lanelet id {repeated[0]} is used {ids.count(repeated[0])} times "
                                  f"(duplicate lanelet ids: {repeated})")


def _check_lanelets(path: Path, network) -> None:
    """Vertex counts, finite coordinates within ±``MAX_COORDINATE``, references to existing lanelets."""
    have = {lanelet.lanelet_id for lanelet in network.lanelets}
    for lanelet in network.lanelets:
        lid = lanelet.lanelet_id
        for side in ("left_vertices", "center_vertices", "right_vertices"):
            vertices = getattr(lanelet, side)
            if vertices is None or len(vertices) < 2:
                raise ScenarioError(path, f"lanelet {lid} has fewer than two {side}")
            vertices = np.asarray(vertices, dtype=np.float64)
            if not np.isfinite(vertices).all():
                k = int(np.argmin(np.isfinite(vertices).all(axis=1)))
                raise ScenarioError(path, f"lanelet {lid}: {side}[{k}] = {vertices[k].tolist()} is not finite")
            if np.abs(vertices).max() > MAX_COORDINATE:
                k = int(np.argmax(np.abs(vertices).max(axis=1)))
                raise ScenarioError(path, f"lanelet {lid}: {side}[{k}] = {vertices[k].tolist()} lies beyond "
                                          f"±{MAX_COORDINATE:.0e} m (a sane map extent)")
        refs = [("successor", r) for r in lanelet.successor] + [("predecessor", r) for r in lanelet.predecessor] \
            + [(side, getattr(lanelet, side)) for side in ("adj_left", "adj_right")
               if getattr(lanelet, side) is not None]
        for field, ref in refs:
            if ref not in have:
                raise ScenarioError(path, f"lanelet {lid}: {field} {ref} does not exist in the lanelet network")


def write_scenario(loaded: LoadedScenario, path: str | Path) -> Path:
    """Write a scenario and its planning problems to CommonRoad XML (overwrites)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = CommonRoadFileWriter(loaded.scenario, loaded.planning_problems, author="ffjax",
                                  affiliation="ffjax", source="ffjax built-in map", tags=set())
    writer.write_to_file(str(path), OverwriteExistingFile.ALWAYS)
    return path
