"""What one planning cycle counts and times, flattened into ``Plan.diagnostics``."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ffjax.sampling import MASK_NAMES

__all__ = ["CycleStats"]

TIMINGS = ("t_prediction", "t_sampling_collision", "t_certify", "t_grounding", "t_search", "t_total")


@dataclass
class CycleStats:
    """Counters and timings of one cycle, accumulated over its levels.

    Attributes:
        t_*: seconds spent predicting (mode selection), sampling + collision checking, re-sampling the
            certified candidates, grounding and searching, and in the whole cycle.
        expansions: search node expansions over all levels.
        emergency: the emergency level ran.
        braking_leaders: obstacles checked as braking leaders (``_braking.py``).
        hurry: the goal's time window closes before comfortable driving reaches it (``Scene.hurry``).
        candidates, feasible, collision_free: per stream name, candidates sampled / passing the masks /
            also collision-free over the grid.
        rejected: per sampler mask (``MASK_NAMES``), candidates it rejected.
    """

    stream_names: tuple[str, ...]
    t_prediction: float = 0.0
    t_sampling_collision: float = 0.0
    t_certify: float = 0.0
    t_grounding: float = 0.0
    t_search: float = 0.0
    t_total: float = 0.0
    expansions: int = 0
    emergency: bool = False
    braking_leaders: int = 0
    hurry: bool = False
    candidates: dict[str, int] = field(init=False)
    feasible: dict[str, int] = field(init=False)
    collision_free: dict[str, int] = field(init=False)
    rejected: dict[str, int] = field(init=False)

    def __post_init__(self):
        self.candidates = dict.fromkeys(self.stream_names, 0)
        self.feasible = dict.fromkeys(self.stream_names, 0)
        self.collision_free = dict.fromkeys(self.stream_names, 0)
        self.rejected = dict.fromkeys(MASK_NAMES, 0)

    def count_level(self, feasible: np.ndarray, clear: np.ndarray, rejected: np.ndarray, n_starts: int) -> None:
        """Adds one level's ``[B·N]`` feasible / collision-free masks (start-major, then the streams in
        ``stream_names`` order) and its ``[len(MASK_NAMES)]`` rejection counts."""
        n_streams = len(self.stream_names)
        n_s = feasible.size // (n_starts * n_streams)
        for j, name in enumerate(self.stream_names):
            f = feasible.reshape(n_starts, n_streams, n_s)[:, j]
            c = clear.reshape(n_starts, n_streams, n_s)[:, j]
            self.candidates[name] += n_s * n_starts
            self.feasible[name] += int(f.sum())
            self.collision_free[name] += int((f & c).sum())
        for mask, count in zip(MASK_NAMES, rejected):
            self.rejected[mask] += int(count)

    def diagnostics(self, level: int, *, fallback: bool, cost: float, maneuvers: list[str]) -> dict:
        """The flat ``Plan.diagnostics`` dict (keys ``candidates_<stream>``, ``rejected_<mask>``, ...)."""
        flat = {"level": level, "fallback": fallback, "emergency": self.emergency,
                "plan_cost": float(cost), "maneuvers": "+".join(maneuvers), "expansions": self.expansions,
                "braking_leaders": self.braking_leaders, "hurry": self.hurry}
        flat.update({key: getattr(self, key) for key in TIMINGS})
        for group in ("candidates", "feasible", "collision_free", "rejected"):
            for name, value in getattr(self, group).items():
                flat[f"{group}_{name}"] = value
        return flat
