"""Motion primitives: the container, CommonRoad XML loading, and the automaton filter.

A primitive is a short kinematic single-track (KS) trajectory in its own local
frame: it starts at the rear axle at x = y = yaw = 0, t = 0, and holds
``STATES_PER_PRIMITIVE`` (6) states spaced ``dt`` = 0.1 s apart (0.5 s). Arrays
are ``[N,6]`` with N primitives (the DESIGN.md letter for candidates).

Filtering follows commonroad-search's maneuver automaton: (a) drop exact
duplicates (same initial and final state), (b) B is a successor of A iff
``|v_final(A) - v_init(B)| < tol`` and ``|steer_final(A) - steer_init(B)| < tol``
(tol = 0.01), (c) repeatedly drop primitives that have no successor.
Primitives cut short by the generator (fewer than 6 states, where its
simulation became invalid) end off the (v, steer) grid; they are dropped on
loading, which gives the published counts (167 / 524 / 207 for the shared sets).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["MotionPrimitives", "PrimitiveFileError", "build_automaton", "load_primitives", "read_primitive_file",
           "STATES_PER_PRIMITIVE", "SUCCESSOR_TOLERANCE"]

STATES_PER_PRIMITIVE = 6       # t = 0 .. 0.5 s at 0.1 s
SUCCESSOR_TOLERANCE = 0.01     # m/s and rad, commonroad-search's connectivity test
_FIELDS = ("x", "y", "orientation", "velocity", "steering_angle")


class PrimitiveFileError(ValueError):
    """A motion primitive XML file cannot be used; the message names the file and the problem."""

    def __init__(self, source: object, problem: str):
        super().__init__(f"{source}: {problem}")


@dataclass(frozen=True, eq=False)
class MotionPrimitives:
    """A filtered, connected set of N motion primitives (the maneuver automaton).

    Attributes:
        x, y: ``[N,6]`` rear-axle position in the primitive's frame, m (x[:,0] = y[:,0] = 0).
        yaw: ``[N,6]`` heading, rad (yaw[:,0] = 0).
        v: ``[N,6]`` speed, m/s.
        steer: ``[N,6]`` front steering angle, rad.
        succ_ptr: ``[N+1]`` int, CSR offsets: the successors of primitive i are
            ``succ_idx[succ_ptr[i]:succ_ptr[i+1]]`` (never empty).
        succ_idx: ``[E]`` int, successor primitive indices.
        dt: time between states, s (0.1).
        source: where the set came from (file path or generator grid).
    """

    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    steer: np.ndarray
    succ_ptr: np.ndarray
    succ_idx: np.ndarray
    dt: float = 0.1
    source: str = ""

    def __len__(self) -> int:
        return self.x.shape[0]

    def successors(self, i: int) -> np.ndarray:
        """Indices of the primitives that may follow primitive ``i``."""
        return self.succ_idx[self.succ_ptr[i]:self.succ_ptr[i + 1]]

    @property
    def max_successors(self) -> int:
        return int(np.diff(self.succ_ptr).max(initial=0))

    @property
    def mean_successors(self) -> float:
        return float(np.diff(self.succ_ptr).mean()) if len(self) else 0.0

    def starting_with(self, v: float, steer: float, *, tol: float = SUCCESSOR_TOLERANCE) -> np.ndarray:
        """Indices of the primitives whose initial state is (``v``, ``steer``) within ``tol``."""
        mask = (np.abs(self.v[:, 0] - v) < tol) & (np.abs(self.steer[:, 0] - steer) < tol)
        return np.flatnonzero(mask)

    def initial_grid(self) -> np.ndarray:
        """``[G,2]`` the distinct (v, steer) initial states, sorted."""
        return np.unique(np.round(np.stack([self.v[:, 0], self.steer[:, 0]], axis=1), 6), axis=0)


def _successor_matrix(v_final, s_final, v_init, s_init, tol: float) -> np.ndarray:
    return ((np.abs(v_final[:, None] - v_init[None, :]) < tol)
            & (np.abs(s_final[:, None] - s_init[None, :]) < tol))


def build_automaton(x, y, yaw, v, steer, *, tol: float = SUCCESSOR_TOLERANCE, dt: float = 0.1,
                    source: str = "") -> MotionPrimitives:
    """Dedupe, link successors and prune dead ends of raw ``[N,6]`` primitives (see module doc).

    Raises:
        ValueError: when the arrays do not share one ``[N,6]`` shape or nothing survives pruning.
    """
    arrays = [np.asarray(a, dtype=np.float64) for a in (x, y, yaw, v, steer)]
    shape = arrays[0].shape
    if len(shape) != 2 or shape[1] != STATES_PER_PRIMITIVE or any(a.shape != shape for a in arrays):
        raise ValueError(f"primitive arrays must all be [N,{STATES_PER_PRIMITIVE}], got "
                         f"{[a.shape for a in arrays]}")
    ends = np.stack([a[:, [0, -1]] for a in arrays], axis=1).reshape(shape[0], -1)
    _, first = np.unique(ends, axis=0, return_index=True)
    keep = np.sort(first)                                   # (a) exact duplicates, first occurrence wins
    x, y, yaw, v, steer = (a[keep] for a in arrays)
    succ = _successor_matrix(v[:, -1], steer[:, -1], v[:, 0], steer[:, 0], tol)
    alive = np.ones(len(keep), dtype=bool)
    while True:                                             # (c) iterative pruning of dead ends
        dead = alive & ~(succ[:, alive].any(axis=1))
        if not dead.any():
            break
        alive &= ~dead
    if not alive.any():
        raise ValueError(f"{source or 'primitives'}: no primitive has a successor after pruning")
    x, y, yaw, v, steer = (a[alive] for a in (x, y, yaw, v, steer))
    succ = succ[np.ix_(alive, alive)]
    rows, cols = np.nonzero(succ)
    ptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=len(x)))])
    return MotionPrimitives(x, y, yaw, v, steer, ptr.astype(np.int64), cols.astype(np.int64), dt, source)


def _state_values(element: ET.Element, path: Path) -> list[float]:
    values = []
    for name in _FIELDS + ("time_step",):
        node = element.find(name)
        if node is None or node.text is None:
            raise PrimitiveFileError(path, f"a state lacks <{name}> (needs all of {_FIELDS + ('time_step',)})")
        try:
            values.append(float(node.text))
        except ValueError as err:
            raise PrimitiveFileError(path, f"a state's <{name}> is not a number ({node.text!r})") from err
    return values


def read_primitive_file(path: str | Path) -> tuple[np.ndarray, int]:
    """Raw states of a CommonRoad primitive XML: ``[N,6,5]`` (x, y, yaw, v, steer) and the count of
    primitives dropped because they hold fewer than 6 states."""
    path = Path(path)
    if not path.is_file():
        raise PrimitiveFileError(path, "file does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as err:
        raise PrimitiveFileError(path, f"malformed XML ({err})") from err
    trajectories = root.findall("./Trajectories/Trajectory")
    if not trajectories:
        raise PrimitiveFileError(path, "no <Trajectories>/<Trajectory> elements")
    rows, short = [], 0
    for traj in trajectories:
        parts = [traj.find("Initial"), *traj.findall("./Path/State"), traj.find("Final")]
        if any(p is None for p in parts):
            raise PrimitiveFileError(path, "a <Trajectory> lacks <Initial> or <Final>")
        states = sorted((_state_values(p, path) for p in parts), key=lambda s: s[-1])
        if len(states) != STATES_PER_PRIMITIVE:
            short += 1
            continue
        rows.append([s[:5] for s in states])
    if not rows:
        raise PrimitiveFileError(path, f"no primitive with {STATES_PER_PRIMITIVE} states")
    return np.asarray(rows, dtype=np.float64), short


def load_primitives(path: str | Path, *, tol: float = SUCCESSOR_TOLERANCE) -> MotionPrimitives:
    """Load a CommonRoad motion primitive XML file (commonroad-search format) as an automaton.

    Raises:
        PrimitiveFileError: missing file, malformed XML, missing state fields.
    """
    raw, _ = read_primitive_file(path)
    return build_automaton(*np.moveaxis(raw, -1, 0), tol=tol, source=str(path))
