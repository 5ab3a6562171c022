"""Parameter sweeps: a grid over planner / prediction parameters, each point on the same seeded episodes.

    ffjax sweep --param horizon=3,4,5,6,7 [--param sampling.w_jerk=0.1,0.5 ...]
        [--scenario straight] [--n 20] [--predictor cv] [--map auto|builtin|real]
        [--executor local|ray|inline] [--workers N] [--address auto] [--out results/sweep] [--json PATH]

``--param NAME=v1,v2,...`` is repeatable; the points are the grid of all values. NAME is any
``PlannerConfig`` field, dotted for nested configs (``sampling.w_jerk``, ``sampling.w_time``,
``sampling.w_err``, ``sampling.a_max``, ``collision.num_modes``, ``search_weight``), or a pseudo-parameter
of ``planner_config``: ``horizon`` (s, ``PlannerConfig.with_horizon``: sets S = horizon/dt + 1 and scales
every level's horizons to end at it), ``max_level``, ``n_speeds_scale`` (candidates per stream),
``streams_off``. Each point is named by a stable string, e.g. ``horizon=4;sampling.w_jerk=0.5``, and runs seeds 0..n-1.

One row per (point, episode) goes into the results store ``<out>/results.sqlite`` as it arrives (keyed with
the hash of the point's resolved config and the code version), and ``<out>/episodes.csv`` is exported from
it after the run; a rerun skips the rows already stored. A NAME the config does not have, or a value it
refuses (``horizon=abc``), is an error before anything runs (exit 2); a run with failed tasks exits 1 (all
failed: no table, the first error; see ``ffjax.experiment._args``).

Output: one summary table per point (success rate with its 95 % Wilson interval,
collision rate, OPM class shares, cycle latency, jerk integral), ``<out>/sweep_<param>.png`` (success and
comfort against each swept parameter) and, when ``horizon`` is swept, ``<out>/horizon_analysis.png``
(runtime, comfort and smoothness against the horizon: the paper's choice of 5 s).

Latency: "lat ms" is the cycle-weighted mean over all cycles of the point's episodes, "p95 ms" the mean
of the per-episode 95th percentiles (the rows keep no per-cycle times). Timings are noisy when other
processes share the CPU, and ``--workers`` > cores inflates them.

``--json`` keys (flat), per point index i: ``point_i``, ``n_i``, ``success_rate_i``, ``success_ci_lo_i``,
``success_ci_hi_i``, ``collision_rate_i``, ``latency_mean_ms_i``, ``latency_p95_ms_i``,
``jerk_integral_mean_i``, ``opm_<class>_i``; plus ``rows_written``, ``failed_tasks``.
(``python experiments/sweep.py`` is the same command.)
"""
from __future__ import annotations

import argparse
import itertools
import logging
import math
from collections import Counter
from pathlib import Path

from ffjax.sim import OPM_CLASSES
from ffjax.world import SETUP_NAMES

from ._args import add_executor_arguments, check_points, fail_on_tasks, int_at_least
from ._executors import make_executor, make_task
from ._figures import sweep_figures
from ._outputs import export_results, open_results, write_json
from ._provenance import provenance
from ._results import ResultsStore
from ._rows import PLANNERS, PREDICTORS, default_results_dir, default_scenarios_dir, resolve_map

log = logging.getLogger("sweep")


def parse_value(text: str):
    """'3' -> 3, '0.5' -> 0.5, 'true' -> True, anything else stays a string."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text.strip()


def parse_grid(specs: list[str]) -> list[tuple[str, dict]]:
    """``["a=1,2", "b=x"]`` -> ``[("a=1;b=x", {"a": 1, "b": "x"}), ("a=2;b=x", ...)]`` in grid order."""
    axes = []
    for spec in specs:
        name, sep, values = spec.partition("=")
        if not sep or not name.strip() or not values.strip():
            raise ValueError(f"--param {spec!r}: expected NAME=v1,v2,...")
        if name.strip() in (a[0] for a in axes):
            raise ValueError(f"--param {name.strip()!r} given twice")
        axes.append((name.strip(), [v for v in values.split(",") if v.strip()]))
    points = []
    for combo in itertools.product(*(vals for _, vals in axes)):
        point = ";".join(f"{name}={v.strip()}" for (name, _), v in zip(axes, combo))
        points.append((point or "default", {name: parse_value(v) for (name, _), v in zip(axes, combo)}))
    return points


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion (0, 1 when n = 0)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def _floats(rows, field):
    return [float(r[field]) for r in rows if r.get(field) not in (None, "")]


def point_summary(rows: list[dict]) -> dict:
    """The summary of one point's rows (see the module docstring)."""
    n = len(rows)
    wins = sum(r["outcome"] == "success" for r in rows)
    lo, hi = wilson(wins, n)
    cycles = _floats(rows, "cycles")
    lat = _floats(rows, "latency_mean_ms")
    weighted = sum(c * m for c, m in zip(cycles, lat)) / sum(cycles) if cycles and len(cycles) == len(lat) \
        and sum(cycles) else (sum(lat) / len(lat) if lat else math.nan)
    p95, jerk = _floats(rows, "latency_p95_ms"), _floats(rows, "jerk_integral")
    opm = Counter(r["opm_class"] for r in rows)
    out = dict(n=n, success_rate=wins / n if n else math.nan, success_ci_lo=lo, success_ci_hi=hi,
               collision_rate=sum(r["outcome"] == "collision" for r in rows) / n if n else math.nan,
               latency_mean_ms=weighted, latency_p95_ms=sum(p95) / len(p95) if p95 else math.nan,
               jerk_integral_mean=sum(jerk) / len(jerk) if jerk else math.nan)
    for name in ("max_lon_jerk", "max_lat_jerk", "max_acc", "max_dec"):
        vals = _floats(rows, name)
        out[f"{name}_mean"] = sum(vals) / len(vals) if vals else math.nan
    out.update({f"opm_{c}": opm[c] / n if n else math.nan for c in OPM_CLASSES})
    return out


def summary_table(names: list[str], summaries: list[dict], label: str = "point") -> str:
    """One line per point: success [95 % CI], collision, OPM shares, latency, jerk integral."""
    width = max([len(label)] + [len(n) for n in names])
    short = [c.replace("extremely_", "x")[:8] for c in OPM_CLASSES]
    lines = [f"{label:{width}s} {'n':>4s} {'success [95% CI]':>20s} {'coll':>6s} "
             + " ".join(f"{c:>8s}" for c in short) + f" {'lat ms':>7s} {'p95 ms':>7s} {'jerk int':>9s}"]
    for name, s in zip(names, summaries):
        if not s["n"]:                       # no rows: nothing to show, never a "nan%"
            lines.append(f"{name:{width}s} {0:4d} {'-':>20s} (no rows)")
            continue
        lines.append(f"{name:{width}s} {s['n']:4d} {s['success_rate']:7.0%} [{s['success_ci_lo']:4.0%},"
                     f"{s['success_ci_hi']:5.0%}] {s['collision_rate']:6.0%} "
                     + " ".join(f"{s[f'opm_{c}']:8.0%}" for c in OPM_CLASSES)
                     + f" {s['latency_mean_ms']:7.1f} {s['latency_p95_ms']:7.1f} {s['jerk_integral_mean']:9.2f}")
    return "\n".join(lines)


def jax_cache_arg(args) -> Path | None:
    """``--jax-cache``: '' -> <out>/jax_cache, 'none' -> None."""
    if args.jax_cache.lower() == "none":
        return None
    return Path(args.jax_cache) if args.jax_cache else args.out / "jax_cache"


def _parser(prog: str | None) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--param", action="append", default=[], help="NAME=v1,v2,... (repeatable: a grid)")
    parser.add_argument("--scenario", default="straight", choices=SETUP_NAMES)
    parser.add_argument("--n", type=int_at_least(1), default=20, help="episodes per point (seeds 0..n-1)")
    parser.add_argument("--planner", default="ffstreams", choices=PLANNERS)
    parser.add_argument("--predictor", default="cv", choices=PREDICTORS)
    parser.add_argument("--map", default="auto", choices=("auto", "builtin", "real"))
    parser.add_argument("--scenarios-dir", type=Path, default=default_scenarios_dir())
    add_executor_arguments(parser)
    parser.add_argument("--retries", type=int_at_least(0), default=2)
    parser.add_argument("--out", type=Path, default=default_results_dir() / "sweep")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--jax-cache", default="", help="persistent JAX compilation cache shared by the workers "
                        "(default: <out>/jax_cache; 'none' = off)")
    parser.add_argument("--json", type=Path, default=None)
    return parser


def run_sweep(argv=None, *, prog: str | None = None) -> dict:
    """The ``sweep`` command with command-line arguments ``argv``; returns the flat summary."""
    parser = _parser(prog)
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    try:
        points = parse_grid(args.param)
    except ValueError as exc:
        parser.error(str(exc))
    check_points(parser, args.planner, points, "--param")
    map_kind = resolve_map(args.map, args.scenarios_dir)
    table = open_results(args.out)
    tasks = [make_task(args.planner, args.predictor, map_kind, args.scenario, seed, point=point, params=values,
                       scenarios_dir=args.scenarios_dir) for point, values in points for seed in range(args.n)]
    executor = make_executor(args.executor, args.workers, jax_cache=jax_cache_arg(args), retries=args.retries,
                             address=args.address, threads=args.threads)
    report = executor.run(
        tasks, table, on_row=lambda task, row: log.info("%s seed %s: %s", task.point, task.seed, row["outcome"]))
    export_results(table, args.out)
    if len(report.failed) == len(tasks):
        fail_on_tasks(report, len(tasks), prog or "sweep")
    wanted = {t.key for t in tasks}
    rows = [r for r in table.rows if ResultsStore.key(r) in wanted]
    summaries = [point_summary([r for r in rows if r["point"] == point]) for point, _ in points]
    print(f"\nsweep: {args.planner}/{args.predictor} on {args.scenario} ({map_kind} map), {args.n} episodes per point, "
          f"{report.written} new rows, {report.skipped} already done, {len(report.failed)} failed\n")
    print(summary_table([p for p, _ in points], summaries))
    print(provenance(rows, by=("point",)).describe(expected=args.n))
    print(f"\nrows: {table.path} (CSV export: {args.out / 'episodes.csv'})")
    if not args.no_plots and any(s["n"] for s in summaries):
        for path in sweep_figures(points, summaries, args.out):
            print(f"figure: {path}")
    flat: dict[str, object] = {"rows_written": report.written, "failed_tasks": len(report.failed)}
    for i, ((point, _), s) in enumerate(zip(points, summaries)):
        flat[f"point_{i}"] = point
        flat.update({f"{k}_{i}": v for k, v in s.items()})
    if args.json:
        write_json(args.json, flat)
    fail_on_tasks(report, len(tasks), prog or "sweep")
    return flat
