"""Episodes as rows: planners, predictors and one closed-loop episode as one results row.

Every row is one (planner, predictor, map, scenario, seed, parameter point) episode and can be rerun
exactly from those fields; it carries the ``config_hash`` of the resolved planner configuration (with the
predictor and the map) and the ``code_version`` that produced it (see ``_provenance``).
A ``Workspace`` holds what a process reuses across episodes (set-ups, planners
with their compiled kernels, the QCNet model); each worker process owns one.
"""
from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Literal, overload

from ffjax.baselines import BaselineConfig, MotionPrimitivePlanner
from ffjax.planner import STREAMS, FFStreamsPlanner, PlannerConfig
from ffjax.predict import ConstantAccelerationPredictor, ConstantVelocityPredictor, GroundTruthPredictor, QCNetPredictor
from ffjax.sim import Episode, EpisodeResult, make_episode, run_episode
from ffjax.world import paper_setup

from ._provenance import canonical_config, code_version, config_hash
from ._results import RESULT_FIELDS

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


def config_keys(config, extra: tuple = ()) -> list[str]:
    """The override keys ``config`` (a dataclass) accepts: its fields, ``outer.inner`` for each field of a
    nested config, plus ``extra`` (e.g. ``PSEUDO_PARAMS``)."""
    keys = list(extra)
    for f in dataclasses.fields(config):
        inner = getattr(config, f.name)
        keys.append(f.name)
        if dataclasses.is_dataclass(inner):
            keys += [f"{f.name}.{g.name}" for g in dataclasses.fields(inner)]
    return keys


def _check_value(key: str, current, value) -> None:
    """A Python scalar field keeps its kind: a number stays a number (an int an int), text text, a flag a flag."""
    if isinstance(current, bool):
        ok, kind = isinstance(value, bool), "true or false"
    elif isinstance(current, int):
        ok, kind = isinstance(value, int) and not isinstance(value, bool), "an integer"
    elif isinstance(current, float):
        ok, kind = isinstance(value, (int, float)) and not isinstance(value, bool), "a number"
    elif isinstance(current, str):
        ok, kind = isinstance(value, str), "text"
    else:
        return
    if not ok:
        raise ValueError(f"{key}: expected {kind} (default {current!r}), got {value!r}")


def apply_overrides(config, params: dict, *, extra_keys: tuple = ()):
    """``config`` (a dataclass) with ``params`` replaced; a dotted key (``search.heuristic``) reaches the
    nested dataclass field named before the dot. An unknown key is a ``ValueError`` listing the valid ones
    (``config_keys``; ``extra_keys`` are listed too, as the caller handles them); a value of the wrong kind
    for a scalar field (``sampling.w_jerk=abc``) is a ``ValueError`` naming the key."""
    valid = config_keys(config)
    unknown = sorted(k for k in params if k not in valid)
    if unknown:
        raise ValueError(f"{type(config).__name__}: unknown key(s) {unknown}; valid keys: "
                         f"{', '.join(list(extra_keys) + valid)}")
    flat, nested = {}, {}
    for key, value in params.items():
        outer, dot, inner = key.partition(".")
        current = getattr(config, outer)
        _check_value(key, getattr(current, inner) if dot else current, value)
        if dot:
            nested.setdefault(outer, {})[inner] = value
        else:
            flat[key] = value
    for outer, values in nested.items():
        flat[outer] = dataclasses.replace(getattr(config, outer), **values)
    return dataclasses.replace(config, **flat)


def baseline_config(params: dict) -> BaselineConfig:
    """``BaselineConfig`` with overrides; ``search.heuristic``-style keys reach its ``SearchConfig``."""
    return apply_overrides(BaselineConfig(), params)


def planner_config(params: dict) -> PlannerConfig:
    """``PlannerConfig`` with overrides; ``sampling.w_jerk``-style keys reach the nested configs, and the
    ``PSEUDO_PARAMS`` are applied after them, in the order max_level, n_speeds_scale, horizon (with
    ``sampling.dt``, which the horizon scaling needs)."""
    params = dict(params)
    for key, kind in (("horizon", (int, float)), ("max_level", int), ("n_speeds_scale", (int, float)),
                      ("streams_off", str)):
        if key in params and (not isinstance(params[key], kind) or isinstance(params[key], bool)):
            raise ValueError(f"{key}: expected {'text' if kind is str else 'an integer' if kind is int else 'a number'}"
                             f", got {params[key]!r}")
    unknown = sorted(k for k in params if k not in PSEUDO_PARAMS and k not in config_keys(PlannerConfig()))
    if unknown:
        raise ValueError(f"PlannerConfig: unknown key(s) {unknown}; valid keys: "
                         f"{', '.join(list(PSEUDO_PARAMS) + config_keys(PlannerConfig()))}")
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
    config = apply_overrides(PlannerConfig(), params, extra_keys=PSEUDO_PARAMS)
    if max_level is not None:
        config = config.with_max_level(max_level)
    if scale is not None:
        config = config.with_speed_scale(scale)
    if horizon is not None:
        config = config.with_horizon(horizon, dt=dt)
    return config


def resolve_config(planner, params: dict | None = None) -> tuple[str, PlannerConfig | BaselineConfig]:
    """(planner name, resolved config) of a planner name with overrides ``params``, or of a config itself
    (then no ``params``). Raises ``ValueError`` for an unknown planner, key or bad value."""
    params = dict(params or {})
    if isinstance(planner, (PlannerConfig, BaselineConfig)):
        if params:
            raise ValueError(f"params {sorted(params)} given with a {type(planner).__name__}: "
                             "set them on the config instead")
        return ("ffstreams" if isinstance(planner, PlannerConfig) else "baseline"), planner
    if planner == "ffstreams":
        return planner, planner_config(params)
    if planner == "baseline":
        return planner, baseline_config(params)
    raise ValueError(f"unknown planner {planner!r}; choose one of {PLANNERS}")


def row_provenance(planner, predictor: str, map_kind: str, params: dict | None = None) -> tuple[str, str, str]:
    """(config_hash, code_version, canonical config JSON) of the rows of that planner, predictor and map."""
    _, config = resolve_config(planner, params)
    return (config_hash(config, predictor=predictor, map_kind=map_kind), code_version(),
            canonical_config(config, predictor=predictor, map_kind=map_kind))


def row_criteria(planner, predictor: str, map_kind: str, params: dict | None = None, **fields) -> dict:
    """``ResultsStore.select`` criteria for the rows of this planner (name with ``params``, or a config),
    predictor and map made by this code: planner, predictor, map, config_hash, code_version, plus ``fields``
    (e.g. ``point=``, ``scenario=``, ``seed=range(n)``)."""
    name, _ = resolve_config(planner, params)
    hash_, version, _ = row_provenance(planner, predictor, map_kind, params)
    return dict(planner=name, predictor=predictor, map=map_kind, config_hash=hash_, code_version=version, **fields)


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
                self.planners[key] = (FFStreamsPlanner(name) if isinstance(name, PlannerConfig)
                                      else MotionPrimitivePlanner(name))
            else:
                self.planners[key] = make_planner(name, params)
        planner = self.planners[key]
        planner.reset()                        # every Planner has one (ffjax.interface.Planner)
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
            if map_kind not in ("builtin", "real"):     # the map kinds of paper_setup, as its own check words it
                raise ValueError(f"map_kind must be 'builtin' or 'real', got {map_kind!r}")
            self.setups[key] = paper_setup(scenario, map_kind=map_kind, scenarios_dir=scenarios_dir)
        return self.setups[key]

    @overload
    def run_row(self, planner: str | PlannerConfig | BaselineConfig, predictor: str, map_kind: str, scenario: str,
                seed: int, *, point: str = "default", params: dict | None = None, scenarios_dir: Path | None = None,
                keep: Literal[False] = False, snapshot: float | None = None, wrap=None) -> dict: ...

    @overload
    def run_row(self, planner: str | PlannerConfig | BaselineConfig, predictor: str, map_kind: str, scenario: str,
                seed: int, *, point: str = "default", params: dict | None = None, scenarios_dir: Path | None = None,
                keep: Literal[True], snapshot: float | None = None,
                wrap=None) -> tuple[dict, EpisodeResult, Episode]: ...

    def run_row(self, planner: str | PlannerConfig | BaselineConfig, predictor: str, map_kind: str, scenario: str,
                seed: int, *, point: str = "default", params: dict | None = None, scenarios_dir: Path | None = None,
                keep: bool = False, snapshot: float | None = None,
                wrap=None) -> dict | tuple[dict, EpisodeResult, Episode]:
        """Run one episode and return its results row (and the ``EpisodeResult`` and episode when ``keep``).

        ``planner``: a name of ``PLANNERS`` with config overrides ``params``, or a ``PlannerConfig`` /
        ``BaselineConfig`` (then give each config its own ``point``: the row is keyed by the planner's name);
        ``scenarios_dir`` None: ``default_scenarios_dir()``; ``wrap``: a function of the planner returning the
        planner the episode drives (e.g. one that checks every plan). The row carries the ``config_hash`` of the
        resolved config with ``predictor`` and ``map_kind``, and ``code_version()``; a NaN metric stays NaN
        (``validate_row`` refuses it), it is never written as an empty field."""
        name, config = resolve_config(planner, params)
        setup = self.setup(scenario, map_kind, default_scenarios_dir() if scenarios_dir is None else scenarios_dir)
        episode = make_episode(setup, seed)
        driven = self.planner(planner, params)
        result = run_episode(episode, driven if wrap is None else wrap(driven), self.predictor(predictor, episode),
                             snapshot_every=snapshot)
        m = result.metrics
        row = dict(planner=name, predictor=predictor, map=map_kind, scenario=scenario, point=point, seed=seed,
                   config_hash=config_hash(config, predictor=predictor, map_kind=map_kind),
                   code_version=code_version(), outcome=result.outcome, success=int(result.success),
                   time=round(result.time, 2),
                   ego_speed=round(episode.ego_speed, 4), collided_with=m.get("collided_with", ""),
                   **{k: m.get(k) for k in RESULT_FIELDS if k in m and k not in ("collided_with",)})
        row = {k: _fmt(row.get(k)) for k in RESULT_FIELDS}
        return (row, result, episode) if keep else row


def run_row(planner: str, predictor: str, map_kind: str, scenario: str, seed: int, *,
            workspace: Workspace | None = None, **kwargs):
    """``Workspace.run_row`` in ``workspace`` (None: a fresh one, which compiles its planner anew)."""
    return (workspace or Workspace()).run_row(planner, predictor, map_kind, scenario, seed, **kwargs)


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, float):
        return value if math.isnan(value) else round(value, 4)     # NaN stays visible: the store refuses it
    if isinstance(value, bool):
        return int(value)
    return value
