"""Episodes as rows: planners, predictors and one closed-loop episode as one results row.

Every row is one (planner, predictor, map, scenario, seed, parameter point) episode and can be rerun
exactly from those fields. A ``Workspace`` holds what a process reuses across episodes (set-ups, planners
with their compiled kernels, the QCNet model); each worker process owns one.
"""
from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

from ffjax.baselines import BaselineConfig, MotionPrimitivePlanner
from ffjax.planner import STREAMS, FFStreamsPlanner, PlannerConfig
from ffjax.predict import ConstantAccelerationPredictor, ConstantVelocityPredictor, GroundTruthPredictor, QCNetPredictor
from ffjax.sim import make_episode, run_episode
from ffjax.world import paper_setup

from ._store import ROW_FIELDS

PLANNERS = ("ffstreams", "baseline")
PREDICTORS = ("cv", "ca", "gt", "qcnet")
#: Pseudo-parameters of ``planner_config``: ``horizon`` (s, ``PlannerConfig.with_horizon``), ``max_level``
#: (``with_max_level``), ``n_speeds_scale`` (``with_speed_scale``: candidates per stream), ``streams_off``
#: ("overtake" or "overtake+yield": those streams sample but are never certified).
PSEUDO_PARAMS = ("horizon", "max_level", "n_speeds_scale", "streams_off")


def checkout_root() -> Path | None:
    """The repository checkout ffjax runs from (an editable install or ``PYTHONPATH``), else None."""
    root = Path(__file__).resolve().parents[2]
    return root if (root / "pyproject.toml").is_file() and (root / "experiments").is_dir() else None


def default_scenarios_dir() -> Path:
    """The shared scenarios: ``$FFJAX_SHARED/scenarios``, else ``../shared/scenarios`` from the working
    directory when it exists, else the checkout's ``../shared/scenarios`` (which may not exist: the built-in
    maps are used then)."""
    if os.environ.get("FFJAX_SHARED"):
        return Path(os.environ["FFJAX_SHARED"]) / "scenarios"
    here = Path.cwd().parent / "shared" / "scenarios"
    root = checkout_root()
    if here.is_dir() or root is None:
        return here
    return root.parent / "shared" / "scenarios"


def default_results_dir() -> Path:
    """Where results go by default: the checkout's ``results/``, else ``./results``."""
    root = checkout_root()
    return (root if root is not None else Path.cwd()) / "results"


def resolve_map(map_kind: str, scenarios_dir: Path) -> str:
    """'auto' -> 'real' when the shared scenarios exist, else 'builtin'."""
    if map_kind == "auto":
        return "real" if Path(scenarios_dir).is_dir() else "builtin"
    return map_kind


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
    ``PSEUDO_PARAMS`` are applied after them, in the order max_level, n_speeds_scale, horizon (with
    ``sampling.dt``, which the horizon scaling needs)."""
    params = dict(params)
    off = params.pop("streams_off", "")
    if off:
        names = tuple(n for n in str(off).split("+") if n)
        if any(n not in STREAMS for n in names) or len(names) >= len(STREAMS):
            raise ValueError(f"streams_off: {off!r} must name some (not all) of {STREAMS}")
        params["streams"] = tuple(n for n in STREAMS if n not in names)
    horizon, max_level = params.pop("horizon", None), params.pop("max_level", None)
    scale = params.pop("n_speeds_scale", None)
    if horizon is not None:              # the grid changes with the horizon, in one step (see with_horizon)
        dt = params.pop("sampling.dt", None)
        params.pop("sampling.num_steps", None)
    config = apply_overrides(PlannerConfig(), params)
    if max_level is not None:
        config = config.with_max_level(max_level)
    if scale is not None:
        config = config.with_speed_scale(scale)
    if horizon is not None:
        config = config.with_horizon(horizon, dt=dt)
    return config


def make_planner(name: str, params: dict | None = None):
    """A new planner by name with config overrides ``params`` (field -> value; dotted for nested configs)."""
    params = dict(params or {})
    if name == "ffstreams":
        return FFStreamsPlanner(planner_config(params))
    if name == "baseline":
        return MotionPrimitivePlanner(baseline_config(params))
    raise ValueError(f"unknown planner {name!r}; choose one of {PLANNERS}")


def make_predictor(name: str, episode, *, qcnet: QCNetPredictor | None = None):
    """A predictor by name for ``episode``; ``qcnet``: an already loaded model (else the checkpoint is loaded)."""
    if name == "cv":
        return ConstantVelocityPredictor()
    if name == "ca":
        return ConstantAccelerationPredictor()
    if name == "gt":
        return GroundTruthPredictor(episode.tracks)
    if name == "qcnet":
        return qcnet if qcnet is not None else QCNetPredictor.from_checkpoint()
    raise ValueError(f"unknown predictor {name!r}; choose one of {PREDICTORS}")


class Workspace:
    """What one process reuses across episodes: set-ups per (scenario, map), planners per (name, overrides)
    (their compiled kernels) and the QCNet model. Create one per process (an executor does so per worker)."""

    def __init__(self):
        self.setups: dict = {}
        self.planners: dict = {}
        self.qcnet: QCNetPredictor | None = None

    def planner(self, name: str | PlannerConfig | BaselineConfig, params: dict | None = None):
        """The planner ``make_planner(name, params)`` of this workspace, reset for a new episode; ``name`` may
        be a ``PlannerConfig`` (an FFStreams++ planner) or a ``BaselineConfig`` instead (then no ``params``)."""
        params = dict(params or {})
        key = (name, tuple(sorted(params.items())))
        if key not in self.planners:
            if isinstance(name, (PlannerConfig, BaselineConfig)):
                if params:
                    raise ValueError(f"params {sorted(params)} given with a {type(name).__name__}: "
                                     "set them on the config instead")
                self.planners[key] = (FFStreamsPlanner if isinstance(name, PlannerConfig)
                                      else MotionPrimitivePlanner)(name)
            else:
                self.planners[key] = make_planner(name, params)
        planner = self.planners[key]
        if hasattr(planner, "reset"):          # FFStreamsPlanner keeps no state between episodes yet
            planner.reset()
        return planner

    def predictor(self, name: str, episode):
        if name == "qcnet":
            if self.qcnet is None:
                self.qcnet = QCNetPredictor.from_checkpoint()
            return self.qcnet
        return make_predictor(name, episode)

    def setup(self, scenario: str, map_kind: str, scenarios_dir: Path):
        key = (scenario, map_kind)
        if key not in self.setups:
            self.setups[key] = paper_setup(scenario, map_kind=map_kind, scenarios_dir=scenarios_dir)
        return self.setups[key]

    def run_row(self, planner: str | PlannerConfig | BaselineConfig, predictor: str, map_kind: str, scenario: str,
                seed: int, *, point: str = "default", params: dict | None = None, scenarios_dir: Path | None = None,
                keep: bool = False, snapshot: float | None = None):
        """Run one episode and return its CSV row (and the ``EpisodeResult`` and episode when ``keep``).

        ``planner``: a name of ``PLANNERS`` with config overrides ``params``, or a ``PlannerConfig`` /
        ``BaselineConfig`` (then give each config its own ``point``: the row is keyed by the planner's name);
        ``scenarios_dir`` None: ``default_scenarios_dir()``."""
        setup = self.setup(scenario, map_kind, default_scenarios_dir() if scenarios_dir is None else scenarios_dir)
        episode = make_episode(setup, seed)
        result = run_episode(episode, self.planner(planner, params), self.predictor(predictor, episode),
                             snapshot_every=snapshot)
        m = result.metrics
        if isinstance(planner, (PlannerConfig, BaselineConfig)):
            planner = "ffstreams" if isinstance(planner, PlannerConfig) else "baseline"
        row = dict(planner=planner, predictor=predictor, map=map_kind, scenario=scenario, point=point, seed=seed,
                   outcome=result.outcome, success=int(result.success), time=round(result.time, 2),
                   ego_speed=round(episode.ego_speed, 4), collided_with=m.get("collided_with", ""),
                   **{k: m.get(k) for k in ROW_FIELDS if k in m and k not in ("collided_with",)})
        row = {k: _fmt(row.get(k)) for k in ROW_FIELDS}
        return (row, result, episode) if keep else row


def run_row(planner: str, predictor: str, map_kind: str, scenario: str, seed: int, *,
            workspace: Workspace | None = None, **kwargs):
    """``Workspace.run_row`` in ``workspace`` (None: a fresh one, which compiles its planner anew)."""
    return (workspace or Workspace()).run_row(planner, predictor, map_kind, scenario, seed, **kwargs)


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if math.isnan(value) else round(value, 4)
    if isinstance(value, bool):
        return int(value)
    return value
