"""``PlannerConfig.with_horizon`` / ``with_max_level`` / ``with_speed_scale`` give exactly the configs the
experiment runner's former ``expand_params`` built (a frozen copy of it is the reference here)."""
from __future__ import annotations

import dataclasses

import pytest

from ffjax.experiment import apply_overrides, planner_config
from ffjax.planner import DEFAULT_LEVELS, PlannerConfig


def _reference_expand(params: dict) -> dict:
    """``experiments/runner.expand_params`` before the move (horizon / max_level / n_speeds_scale part)."""
    params = dict(params)
    horizon, max_level = params.pop("horizon", None), params.pop("max_level", None)
    scale = params.pop("n_speeds_scale", None)
    if horizon is None and max_level is None and scale is None:
        return params
    levels = tuple(params.get("levels", DEFAULT_LEVELS))
    if max_level is not None:
        levels = levels[: int(max_level)]
    if scale is not None:
        levels = tuple(dataclasses.replace(g, n_speeds=max(2, round(g.n_speeds * float(scale)))) for g in levels)
    if horizon is not None:
        dt = float(params.get("sampling.dt", PlannerConfig().sampling.dt))
        steps = round(float(horizon) / dt)
        params["sampling.num_steps"] = steps + 1
        end = max(max(g.horizons) for g in levels)
        factor = steps / end
        levels = tuple(dataclasses.replace(g, horizons=tuple(
            round(k * dt, 6) for k in sorted({max(1, round(T * factor)) for T in g.horizons}))) for g in levels)
    params["levels"] = levels
    return params


CASES = [{"horizon": h} for h in (0.4, 1.0, 2.6, 3, 4, 5, 6, 7, 8.4)] + [
    {"max_level": 1}, {"max_level": 2, "horizon": 3}, {"n_speeds_scale": 0.1}, {"n_speeds_scale": 1.5},
    {"n_speeds_scale": 2, "max_level": 2, "horizon": 6}, {"horizon": 4, "sampling.w_jerk": 0.5},
    {"horizon": 5, "levels": (DEFAULT_LEVELS[0],)}, {"horizon": 3, "max_level": 1, "sampling.dt": 0.25},
    {"horizon": 3, "sampling.num_steps": 8}]


@pytest.mark.parametrize("params", CASES, ids=[str(c) for c in CASES])
def test_methods_equal_the_former_expansion(params):
    assert planner_config(params) == apply_overrides(PlannerConfig(), _reference_expand(params))


def test_methods_compose_on_any_config():
    config = PlannerConfig().with_max_level(2).with_speed_scale(0.5).with_horizon(3.0)
    assert config.sampling.num_steps == 16 and config.sampling.grid_horizon == pytest.approx(3.0)
    assert config.levels[0].horizons == (1.8, 2.4, 3.0)
    assert [g.n_speeds for g in config.levels] == [5, 6]
    assert PlannerConfig().with_horizon(5.0) == PlannerConfig()      # the default horizon changes nothing
    for bad, match in ((lambda c: c.with_horizon(0.2), "horizon"), (lambda c: c.with_horizon(3.1), "horizon"),
                       (lambda c: c.with_max_level(0), "max_level"), (lambda c: c.with_speed_scale(0), "n_speeds")):
        with pytest.raises(ValueError, match=match):
            bad(PlannerConfig())
