"""What ``FFStreamsPlanner.warmup`` runs: every level and the emergency level once per obstacle bucket an
episode can meet, on placeholder predictions of that bucket's shape (so that no cycle compiles)."""
from __future__ import annotations

import numpy as np

from ffjax.interface import WorldView
from ffjax.predict import Prediction

from ._config import PlannerConfig
from ._graph import Conf, ConfGraph
from ._reservation import RESERVATION_PIECES
from ._scene import analyse_scene
from ._stats import CycleStats

__all__ = ["obstacle_bucket", "placeholder_prediction", "warm_levels", "warm_shapes"]

SMALLEST_OBSTACLE_BUCKET = 4


def obstacle_bucket(count: int) -> int:
    """The obstacle count M a prediction of ``count`` obstacles is padded to: the smallest power of two
    >= max(count, ``SMALLEST_OBSTACLE_BUCKET``). The level kernels compile once per bucket; doubling keeps a
    dense recorded scene's buckets few (70 obstacles in reach: 6 buckets instead of the 18 multiples of 4
    there were, each ~10 kernels holding ~800 memory mappings: the warm-up alone passed ``vm.max_map_count``)
    for at most twice the obstacles' work in the collision test."""
    if count < 0:
        raise ValueError(f"obstacle_bucket: count must be >= 0, got {count}")
    return max(SMALLEST_OBSTACLE_BUCKET, 1 << (max(count, 1) - 1).bit_length())



def warm_shapes(config: PlannerConfig, view: WorldView, pred: Prediction, max_obstacles: int | None
                ) -> list[tuple[int, int]]:
    """(obstacle count, modes K) pairs, one per obstacle bucket an episode starting at ``view`` can meet:
    every bucket (``obstacle_bucket``) up to the one holding ``max_obstacles`` predicted obstacles (default:
    ``pred``'s count) plus the conflict reservation's ``RESERVATION_PIECES`` rows where ``view`` has a conflict
    zone, at ``pred``'s K; the first bucket (where an empty prediction, K = 1, lands too) also at K = 1."""
    if max_obstacles is None:
        max_obstacles = pred.num_obstacles
    if max_obstacles < 0:
        raise ValueError(f"warmup: max_obstacles must be >= 0, got {max_obstacles}")
    if config.conflict_reservation and view.conflict_s is not None and max_obstacles:
        max_obstacles += RESERVATION_PIECES
    modes = pred.num_modes if pred.num_obstacles else config.collision.num_modes     # K yet unseen
    top = obstacle_bucket(max_obstacles)
    shapes, bucket = [], SMALLEST_OBSTACLE_BUCKET
    while bucket <= top:
        shapes.append((bucket, modes))
        bucket *= 2
    if modes != 1:
        shapes.append((0, 1))
    return shapes


def placeholder_prediction(t: np.ndarray, count: int, modes: int, far: float) -> Prediction:
    """``count`` obstacles with ``modes`` equally likely modes standing ``far`` m out on both axes: the
    shapes of a real prediction, none of its collisions."""
    steps = len(t)
    return Prediction(np.asarray(t), np.full((count, modes, steps, 2), far), np.zeros((count, modes, steps)),
                      np.full((count, modes), 1.0 / modes), np.full(count, 4.5), np.full(count, 1.9),
                      np.arange(count))


def warm_levels(planner, view: WorldView, prediction: Prediction) -> None:
    """Every level (with and without chained starts), then the emergency level, on ``prediction`` (no search and no
    reservation: the placeholder's count already is the bucket to compile). Each level's certification
    re-sampling runs too, on an all-zero pick buffer where nothing is picked: where the ego's start admits
    no feasible candidate (the real left turn at t = 0) it would otherwise first compile inside a cycle."""
    cfg = planner.config
    stats = CycleStats(tuple(s.name for s in cfg.registry))
    pred = planner._check_prediction(prediction)
    path = planner._path_table(view.lanes.path)
    scene = analyse_scene(view, pred, cfg)
    graph = ConfGraph(Conf.root(scene.start, view.ego))
    for index, grid in enumerate(cfg.levels):
        # Both batch sizes of a level (``_level``): the root alone and, where the level chains, the root with
        # chained starts; the root stands in for them (a far placeholder prediction chains nothing, and only
        # the shapes matter here).
        for chain in ([], [graph.root]) if grid.chain_starts else ([],):
            planner._level(index, grid, graph, scene, pred, path, chain, stats, warm=True)
    if cfg.emergency_decel > cfg.sampling.a_max:          # as in ``_cycle``'s emergency level
        hard = cfg.nominal_sampling.replace(a_max=cfg.emergency_decel)
        planner._level(0, cfg.levels[0], graph, scene, pred, path, [], stats, sampling=hard, only=("yield", "stop"),
                       warm=True)

