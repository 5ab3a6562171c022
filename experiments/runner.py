"""Shared plumbing of the experiment scripts: planners, predictors, episode rows, a resumable CSV.

Every row is one (planner, predictor, map, scenario, seed, parameter point) episode and can be rerun
exactly from those fields. Rows are appended and flushed one by one, so an interrupted run loses
nothing and a rerun skips what is already there.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import os
from pathlib import Path

from ffjax.baselines import BaselineConfig, MotionPrimitivePlanner
from ffjax.planner import DEFAULT_LEVELS, STREAMS, FFStreamsPlanner, PlannerConfig
from ffjax.predict import (ConstantAccelerationPredictor, ConstantVelocityPredictor, GroundTruthPredictor,
                           QCNetPredictor)
from ffjax.sim import make_episode, run_episode
from ffjax.world import paper_setup

REPO = Path(__file__).resolve().parents[1]
DEFAULT_SCENARIOS = REPO.parent / "shared" / "scenarios"
PLANNERS = ("ffstreams", "baseline")
PREDICTORS = ("cv", "ca", "gt", "qcnet")
KEY_FIELDS = ("planner", "predictor", "map", "scenario", "point", "seed")
ROW_FIELDS = KEY_FIELDS + (
    "outcome", "success", "time", "opm_class", "max_acc", "max_dec", "max_lat_acc", "max_lon_jerk",
    "max_lat_jerk", "jerk_integral", "cycles", "latency_mean_ms", "latency_p95_ms", "fallback_cycles",
    "max_level", "overtook", "waited_for_obstacle2", "collided_with", "ego_speed")


def resolve_map(map_kind: str, scenarios_dir: Path) -> str:
    """'auto' -> 'real' when the shared scenarios exist, else 'builtin'."""
    if map_kind == "auto":
        return "real" if Path(scenarios_dir).is_dir() else "builtin"
    return map_kind


class _Cache:
    """Per-process objects reused across episodes (set-ups, planners: their compiled kernels)."""

    setups: dict = {}
    planners: dict = {}
    qcnet = None


def make_planner(name: str, params: dict | None = None):
    """A planner by name with config overrides ``params`` (field -> value; dotted for nested configs)."""
    params = dict(params or {})
    key = (name, tuple(sorted(params.items())))
    if key not in _Cache.planners:
        if name == "ffstreams":
            _Cache.planners[key] = FFStreamsPlanner(planner_config(params))
        elif name == "baseline":
            _Cache.planners[key] = MotionPrimitivePlanner(baseline_config(params))
        else:
            raise ValueError(f"unknown planner {name!r}; choose one of {PLANNERS}")
    planner = _Cache.planners[key]
    if hasattr(planner, "reset"):
        planner.reset()
    return planner


def apply_overrides(config, params: dict):
    """``config`` (a dataclass) with ``params`` replaced; a dotted key (``search.heuristic``) reaches the
    nested dataclass field named before the dot."""
    flat, nested = {}, {}
    for key, value in params.items():
        outer, dot, inner = key.partition(".")
        if dot:
            nested.setdefault(outer, {})[inner] = value
        else:
            flat[key] = value
    for outer, values in nested.items():
        inner_config = getattr(config, outer, None)
        if not dataclasses.is_dataclass(inner_config):
            choices = [f.name for f in dataclasses.fields(config)
                       if dataclasses.is_dataclass(getattr(config, f.name))]
            raise ValueError(f"{type(config).__name__}: {outer!r} (in {sorted(values)}) names no nested config; "
                             f"nested configs: {choices}")
        flat[outer] = dataclasses.replace(inner_config, **values)
    return dataclasses.replace(config, **flat)


def baseline_config(params: dict) -> BaselineConfig:
    """``BaselineConfig`` with overrides; ``search.heuristic``-style keys reach its ``SearchConfig``."""
    return apply_overrides(BaselineConfig(), params)


def planner_config(params: dict) -> PlannerConfig:
    """``PlannerConfig`` with overrides; ``sampling.w_jerk``-style keys reach the nested configs, and the
    pseudo-parameters of ``expand_params`` (``horizon``, ``max_level``, ``n_speeds_scale``) are expanded."""
    return apply_overrides(PlannerConfig(), expand_params(params))


#: Pseudo-parameters: ``horizon`` (s) sets ``sampling.num_steps`` = horizon/dt + 1 and scales every level's
#: horizons to end at it; ``max_level`` keeps the first k levels; ``n_speeds_scale`` multiplies every level's
#: end-speed count (candidates per stream); ``streams_off`` ("overtake" or "overtake+yield") lets those streams
#: sample but never be certified.
PSEUDO_PARAMS = ("horizon", "max_level", "n_speeds_scale", "streams_off")
STREAMS_OFF = "streams_off"


def expand_params(params: dict) -> dict:
    """Planner overrides with the pseudo-parameters replaced by real config fields."""
    params = dict(params)
    off = params.pop(STREAMS_OFF, "")
    if off:
        names = tuple(n for n in str(off).split("+") if n)
        if any(n not in STREAMS for n in names) or len(names) >= len(STREAMS):
            raise ValueError(f"streams_off: {off!r} must name some (not all) of {STREAMS}")
        params["streams"] = tuple(n for n in STREAMS if n not in names)
    horizon, max_level = params.pop("horizon", None), params.pop("max_level", None)
    scale = params.pop("n_speeds_scale", None)
    if horizon is None and max_level is None and scale is None:
        return params
    levels = tuple(params.get("levels", DEFAULT_LEVELS))
    if max_level is not None:
        if not 1 <= int(max_level) <= len(levels):
            raise ValueError(f"max_level must be in 1..{len(levels)}, got {max_level!r}")
        levels = levels[: int(max_level)]
    if scale is not None:
        if float(scale) <= 0:
            raise ValueError(f"n_speeds_scale must be > 0, got {scale!r}")
        levels = tuple(dataclasses.replace(g, n_speeds=max(2, round(g.n_speeds * float(scale)))) for g in levels)
    if horizon is not None:
        dt = float(params.get("sampling.dt", PlannerConfig().sampling.dt))
        steps = round(float(horizon) / dt)
        if steps < 2 or abs(steps * dt - float(horizon)) > 1e-6:
            raise ValueError(f"horizon must be a multiple of dt={dt} s and at least {2 * dt} s, got {horizon!r}")
        params["sampling.num_steps"] = steps + 1
        end = max(max(g.horizons) for g in levels)
        levels = tuple(dataclasses.replace(g, horizons=_scaled(g.horizons, steps / end, dt)) for g in levels)
    params["levels"] = levels
    return params


def _scaled(horizons, factor: float, dt: float) -> tuple[float, ...]:
    """Horizons times ``factor``, rounded to multiples of dt (at least dt), duplicates dropped."""
    steps = sorted({max(1, round(T * factor)) for T in horizons})
    return tuple(round(k * dt, 6) for k in steps)


def make_predictor(name: str, episode):
    if name == "cv":
        return ConstantVelocityPredictor()
    if name == "ca":
        return ConstantAccelerationPredictor()
    if name == "gt":
        return GroundTruthPredictor(episode.tracks)
    if name == "qcnet":
        if _Cache.qcnet is None:
            _Cache.qcnet = QCNetPredictor.from_checkpoint()
        return _Cache.qcnet
    raise ValueError(f"unknown predictor {name!r}; choose one of {PREDICTORS}")


def run_row(planner: str, predictor: str, map_kind: str, scenario: str, seed: int, *, point: str = "default",
            params: dict | None = None, scenarios_dir: Path = DEFAULT_SCENARIOS, keep: bool = False,
            snapshot: float | None = None):
    """Run one episode and return its CSV row (and the ``EpisodeResult`` when ``keep``)."""
    key = (scenario, map_kind)
    if key not in _Cache.setups:
        _Cache.setups[key] = paper_setup(scenario, map_kind=map_kind, scenarios_dir=scenarios_dir)
    episode = make_episode(_Cache.setups[key], seed)
    result = run_episode(episode, make_planner(planner, params), make_predictor(predictor, episode),
                         snapshot_every=snapshot)
    m = result.metrics
    row = dict(planner=planner, predictor=predictor, map=map_kind, scenario=scenario, point=point, seed=seed,
               outcome=result.outcome, success=int(result.success), time=round(result.time, 2),
               ego_speed=round(episode.ego_speed, 4), collided_with=m.get("collided_with", ""),
               **{k: m.get(k) for k in ROW_FIELDS if k in m and k not in ("collided_with",)})
    row = {k: _fmt(row.get(k)) for k in ROW_FIELDS}
    return (row, result, episode) if keep else row


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else round(value, 4)
    if isinstance(value, bool):
        return int(value)
    return value


class ResultsCSV:
    """An append-only CSV of rows keyed by ``KEY_FIELDS``; knows which keys are done."""

    def __init__(self, path: Path, fields=ROW_FIELDS):
        self.path = Path(path)
        self.fields = tuple(fields)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rows: list[dict] = []
        if self.path.exists():
            self._drop_partial_line()
            with open(self.path, newline="") as f:
                self.rows = [r for r in csv.DictReader(f)
                             if all(r.get(k) not in (None, "") for k in KEY_FIELDS + ("outcome",))]

    def _drop_partial_line(self) -> None:
        """A run killed mid-write leaves a line without its newline: cut it (it will be rerun)."""
        data = self.path.read_bytes()
        if data and not data.endswith(b"\n"):
            self.path.write_bytes(data[: data.rfind(b"\n") + 1])

    @staticmethod
    def key(row: dict) -> tuple:
        return tuple(str(row[k]) for k in KEY_FIELDS)

    def done(self) -> set:
        return {self.key(r) for r in self.rows}

    def append(self, row: dict) -> None:
        new = not self.path.exists() or self.path.stat().st_size == 0
        with open(self.path, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=self.fields)
            if new:
                writer.writeheader()
            writer.writerow({k: row.get(k, "") for k in self.fields})
            f.flush()
            os.fsync(f.fileno())
        self.rows.append({k: str(row.get(k, "")) for k in self.fields})
