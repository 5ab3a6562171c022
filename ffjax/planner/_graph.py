"""Certified configurations and trajectories, and the PDDL problem they make.

Streams certify candidates as configurations (``Conf``) joined by trajectories
(``Edge``); ``to_problem`` turns the graph into facts of the driving domain:
``traj``, the stream's type fact (``<maneuver>_traj``), ``checked_traj q1 q2 o`` for every obstacle a
trajectory clears, ``safe_end q`` where braking after the horizon stays clear,
``time_of_traj``, ``traj_cost`` (the trajectory's J), ``at_x/at_y/at_time``,
``obst_at_x/obst_at_y`` and a ``next`` chain through one sub-configuration per
trajectory (its midpoint), which no action reads but a reader of the problem can.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffjax.search import Domain, Problem, driving_domain, goal_from_items

from ._streams import Stream

__all__ = ["Conf", "Edge", "ConfGraph"]


@dataclass(frozen=True)
class Conf:
    """A configuration: the ego's state at time ``t`` (s from now) at the end of a trajectory."""

    name: str
    t: float
    frenet: tuple            # (s, ds, dds, l, dl, ddl)
    x: float
    y: float
    yaw: float
    safe_end: bool

    @classmethod
    def root(cls, start, ego) -> "Conf":
        """``q0``, the cycle's start: the ego's Frenet ``start`` (s, ds, dds, l, dl, ddl) and its Cartesian
        pose ``ego`` (x, y, yaw) at t = 0; never a safe end (a plan must move)."""
        frenet = tuple(float(getattr(start, k)) for k in ("s", "ds", "dds", "l", "dl", "ddl"))
        return cls("q0", 0.0, frenet, float(ego.x), float(ego.y), float(ego.yaw), safe_end=False)


@dataclass(frozen=True, eq=False)
class Edge:
    """A certified trajectory ``q_from -> q_to`` of ``stream``.

    ``samples`` maps trajectory fields to ``[S]`` arrays on the planner grid (t from the edge's start);
    ``cleared`` are the obstacle rows the trajectory is collision-free against; ``discomfort`` how far it
    exceeds the comfort bounds (``LevelResult.discomfort``; 0 = comfortable), its penalty is in ``cost``.
    """

    q_from: str
    q_to: str
    stream: str
    T: float
    cost: float
    cleared: tuple
    samples: dict
    level: int
    discomfort: float = 0.0


@dataclass
class ConfGraph:
    """The growing graph of one cycle: configurations and certified trajectories."""

    root: Conf
    confs: dict = field(default_factory=dict)
    edges: list = field(default_factory=list)

    def __post_init__(self):
        self.confs[self.root.name] = self.root

    def add(self, conf: Conf, edge: Edge) -> None:
        self.confs[conf.name] = conf
        self.edges.append(edge)

    def edge(self, q_from: str, q_to: str) -> Edge:
        for e in self.edges:
            if e.q_from == q_from and e.q_to == q_to:
                return e
        raise KeyError(f"no trajectory {q_from} -> {q_to}")

    def to_problem(self, obstacle_names: list[str], obstacle_xy: np.ndarray, lane_facts: list[tuple],
                   streams: tuple[Stream, ...], domain: Domain | None = None, name: str = "cycle") -> Problem:
        """The PDDL problem over ``domain`` (default: the packaged driving domain): reach a safe end
        configuration (``done``) at minimum total cost; each edge's stream (one of ``streams``) gives its
        type fact."""
        type_fact = {s.name: s.type_fact for s in streams}
        objects = {q: "conf" for q in self.confs}
        objects.update({o: "obstacles" for o in obstacle_names})
        init = {("ego_at", self.root.name), ("idle",), *lane_facts}
        numeric: dict[tuple, float] = {("cost",): 0.0, ("curr_time",): 0.0}
        for q in self.confs.values():
            numeric.update({("at_x", q.name): q.x, ("at_y", q.name): q.y, ("at_time", q.name): q.t})
            if q.safe_end:
                init.add(("safe_end", q.name))
        for o, (x, y) in zip(obstacle_names, obstacle_xy):
            numeric.update({("obst_at_x", o): float(x), ("obst_at_y", o): float(y)})
        for e in self.edges:
            pair = (e.q_from, e.q_to)
            init.update({("traj", *pair), (type_fact[e.stream], *pair)})
            init.update(("checked_traj", *pair, obstacle_names[i]) for i in e.cleared)
            numeric.update({("time_of_traj", *pair): e.T, ("traj_cost", *pair): e.cost})
            mid = f"{e.q_to}m"
            objects[mid] = "conf"
            k = len(e.samples["t"]) // 2
            numeric.update({("at_x", mid): float(e.samples["x"][k]), ("at_y", mid): float(e.samples["y"][k]),
                            ("at_time", mid): self.confs[e.q_from].t + float(e.samples["t"][k])})
            init.add(("next", e.q_from, mid, e.q_to))
        return Problem(domain if domain is not None else driving_domain(), objects, frozenset(init), numeric,
                       goal=goal_from_items([("done",)]), name=name)
