"""Windows from a folder of CommonRoad scenarios, split by scenario family; the kind of a map.

Windows of one recording are correlated, so train and validation are split by
*family* (one map/recording, as listed in the folder's ``MANIFEST.md``, else the
file name's prefix), never by window. ``VALIDATION_FAMILIES`` is the documented
held-out set: four NGSIM US-101 maps and one highD recording (highway), and two
recorded intersections (inD Heckstrasse, SinD). The *kind* of a file (highway /
intersection) comes from its map and traffic alone (``map_kind``), never from a
manifest. Files whose recorded speeds disagree with their positions (the shipped
SinD files and the drivability-checker highD windows state 0.2–0.5 × the
positions' speed) get speeds derived from positions by ``load_windows`` (counted
in ``ScenarioWindows.speed_derived``), unless asked to skip them.
"""
from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from commonroad.scenario.lanelet import LaneletNetwork

from ffjax.world import (
    SPEED_TOLERANCE,
    MapFeatures,
    ObstacleTrack,
    ScenarioError,
    derived_speed,
    load_scenario,
    map_features,
    obstacle_tracks,
    speed_consistency,
    speeds_disagree,
)

from ._config import QCNetConfig
from ._features import Window, make_windows

log = logging.getLogger(__name__)

__all__ = ["VALIDATION_FAMILIES", "HIGHWAY_DATASETS", "ScenarioWindows", "scenario_index", "split_families",
           "load_windows", "speed_consistency", "map_kind", "crossing_lanelets", "KINDS"]

KINDS = ("highway", "intersection")
# CommonRoad lanelet types (LaneletType values) that mark each kind
HIGHWAY_LANELET_TYPES = frozenset({"highway", "interstate", "mainCarriageWay", "accessRamp", "exitRamp", "shoulder"})
JUNCTION_LANELET_TYPES = frozenset({"intersection", "crosswalk"})
# m/s: a map without junctions reads as highway unless its moving traffic is slower than this
# (congested NGSIM US-101 runs at a median 11 m/s; urban streets without junctions are slower)
HIGHWAY_TYPICAL_SPEED = 6.0

VALIDATION_FAMILIES = ("USA_US101-9", "USA_US101-15", "USA_US101-22", "USA_US101-26", "highD-LocationC-rec06",
                       "inD-Heckstrasse", "SinD-834")
HIGHWAY_DATASETS = ("NGSIM US-101", "highD", "exiD")


@dataclass(frozen=True, eq=False)
class ScenarioWindows:
    """All windows of one scenario file, with its family, dataset (manifest label, informational),
    kind (``map_kind``), map features, and whether its speeds were derived from positions."""

    path: Path
    family: str
    dataset: str
    map: MapFeatures
    windows: list[Window]
    kind: str = "intersection"
    speed_derived: bool = False


def crossing_lanelets(network: LaneletNetwork, *, min_angle: float = 0.35) -> int:
    """Pairs of lanelets whose centre lines cross at ≥ ``min_angle`` rad without being linked
    (predecessor/successor/adjacent): the conflict points of an at-grade junction."""
    from shapely.geometry import LineString
    from shapely.strtree import STRtree

    lanelets = [ll for ll in network.lanelets if len(ll.center_vertices) >= 2]
    lines = [LineString(ll.center_vertices) for ll in lanelets]
    tree = STRtree(lines)
    count = 0
    for i, ll in enumerate(lanelets):
        linked = set(ll.predecessor) | set(ll.successor) | {ll.adj_left, ll.adj_right}
        for j in tree.query(lines[i]):
            other = lanelets[j]
            if j <= i or other.lanelet_id in linked or ll.lanelet_id in set(other.predecessor) | set(other.successor):
                continue
            if not lines[i].crosses(lines[j]):
                continue
            pt = lines[i].intersection(lines[j])
            pt = pt if pt.geom_type == "Point" else pt.centroid
            a, b = (_direction_at(line, pt) for line in (lines[i], lines[j]))
            angle = abs((a - b + np.pi) % (2 * np.pi) - np.pi)
            if min(angle, np.pi - angle) >= min_angle:
                count += 1
    return count


def _direction_at(line, pt) -> float:
    s = line.project(pt)
    p0, p1 = line.interpolate(max(s - 0.5, 0.0)), line.interpolate(min(s + 0.5, line.length))
    return float(np.arctan2(p1.y - p0.y, p1.x - p0.x))


def map_kind(network: LaneletNetwork, tracks: Sequence[ObstacleTrack] = ()) -> str:
    """``"highway"`` or ``"intersection"`` from the map itself.

    Evidence, in order: an intersection element, intersection/crosswalk lanelet types or
    lanelets whose centre lines cross (``crossing_lanelets``) → intersection; highway lanelet
    types (highway, interstate, main carriageway, ramps) → highway; else (a road without
    junctions) highway unless the typical speed (median over moving states of ``tracks``) is
    below ``HIGHWAY_TYPICAL_SPEED`` or there is no moving traffic. (The "urban" lanelet type is
    not used: converted recordings carry it on highways too, e.g. the NGSIM US-101 maps.)
    """
    types = {t.value for ll in network.lanelets for t in (ll.lanelet_type or ())}
    if network.intersections or types & JUNCTION_LANELET_TYPES or crossing_lanelets(network):
        return "intersection"
    if types & HIGHWAY_LANELET_TYPES:
        return "highway"
    speeds = np.concatenate([np.asarray(tr.v, float) for tr in tracks]) if len(tracks) else np.zeros(0)
    speeds = np.abs(speeds[np.isfinite(speeds)])
    moving = speeds[speeds > 1.0]
    return "highway" if len(moving) and np.median(moving) >= HIGHWAY_TYPICAL_SPEED else "intersection"


def scenario_index(data_dir: str | Path) -> dict[str, tuple[str, str]]:
    """File name → (family, dataset) from ``data_dir/MANIFEST.md``; raises when the folder is absent."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise FileNotFoundError(f"scenario folder {data_dir} does not exist (pass --data or place ../shared/scenarios)")
    index = {}
    manifest = data_dir / "MANIFEST.md"
    if manifest.is_file():
        for line in manifest.read_text().splitlines():
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if len(cells) > 4 and cells[0].endswith(".xml"):
                index[cells[0]] = (cells[3], cells[2])
    for path in sorted(data_dir.glob("*.xml")):
        if path.name not in index:
            index[path.name] = (re.split(r"_\d+_", path.stem)[0], "unknown")
    return index


def split_families(data_dir: str | Path, *, validation=VALIDATION_FAMILIES) -> tuple[list[Path], list[Path]]:
    """(train files, validation files) of ``data_dir`` split by family."""
    data_dir = Path(data_dir)
    index = scenario_index(data_dir)
    val = [data_dir / n for n, (fam, _) in sorted(index.items()) if fam in validation]
    train = [data_dir / n for n, (fam, _) in sorted(index.items()) if fam not in validation]
    return train, val


def load_windows(paths: list[Path], cfg: QCNetConfig, *, stride: float = 1.0, max_agents: int = 16,
                 min_future_steps: int = 10, speed_tolerance: float = SPEED_TOLERANCE,
                 inconsistent_speed: str = "derive") -> list[ScenarioWindows]:
    """Windows of every readable file in ``paths`` (tracks resampled to the model's 10 Hz grid).

    Files whose ``speed_consistency`` is off 1 by more than ``speed_tolerance`` get their
    speeds derived from positions (``inconsistent_speed="derive"``, flagged ``speed_derived``)
    or are skipped (``"skip"``); both are logged. Unreadable files are skipped (logged).
    """
    if inconsistent_speed not in ("derive", "skip"):
        raise ValueError(f"inconsistent_speed must be 'derive' or 'skip', got {inconsistent_speed!r}")
    if not paths:
        return []
    index = scenario_index(Path(paths[0]).parent)
    out = []
    for path in paths:
        try:
            loaded = load_scenario(path)
            tracks = [tr for tr in obstacle_tracks(loaded.scenario, dt=cfg.step_dt) if len(tr.t) > 1]
        except ScenarioError as err:
            log.warning("skipping %s: %s", Path(path).name, err)
            continue
        ratio = speed_consistency(tracks)
        derived = speeds_disagree(ratio, speed_tolerance)
        if derived and inconsistent_speed == "skip":
            log.warning("skipping %s: recorded speed is %.2f x the positions' speed", Path(path).name, ratio)
            continue
        if derived:
            log.warning("%s: recorded speed is %.2f x the positions' speed: speeds derived from positions",
                        Path(path).name, ratio)
            tracks = [derived_speed(tr) for tr in tracks]
        wins = make_windows(tracks, cfg, stride=stride, max_agents=max_agents, min_future_steps=min_future_steps)
        family, dataset = index.get(Path(path).name, (Path(path).stem, "unknown"))
        network = loaded.scenario.lanelet_network
        out.append(ScenarioWindows(Path(path), family, dataset, map_features(network), wins,
                                   kind=map_kind(network, tracks), speed_derived=derived))
    return out
