"""Parameter sweeps: a grid over planner / prediction parameters, each point on the same seeded episodes.

    python experiments/sweep.py --param horizon=3,4,5,6,7 [--param sampling.w_jerk=0.1,0.5 ...]
        [--scenario straight] [--n 20] [--predictor cv] [--map auto|builtin|real]
        [--executor local|ray|inline] [--workers N] [--address auto] [--out results/sweep] [--json PATH]

``--param NAME=v1,v2,...`` is repeatable; the points are the grid of all values. NAME is any
``PlannerConfig`` field, dotted for nested configs (``sampling.w_jerk``, ``sampling.w_time``,
``sampling.w_err``, ``sampling.a_max``, ``collision.num_modes``, ``search_weight``), or a pseudo-parameter
of ``runner.expand_params``: ``horizon`` (s: sets S = horizon/dt + 1 and scales every level's horizons to
end at it), ``max_level``, ``n_speeds_scale`` (candidates per stream), ``streams_off``. Each point is named
by a stable string, e.g. ``horizon=4;sampling.w_jerk=0.5``, and runs seeds 0..n-1.

One CSV row per (point, episode) is appended to ``<out>/episodes.csv`` as it arrives; a rerun skips the
rows already there. Output: one summary table per point (success rate with its 95 % Wilson interval,
collision rate, OPM class shares, cycle latency, jerk integral), ``<out>/sweep_<param>.png`` (success and
comfort against each swept parameter) and, when ``horizon`` is swept, ``<out>/horizon_analysis.png``
(runtime, comfort and smoothness against the horizon: the paper's choice of 5 s).

Latency: "lat ms" is the cycle-weighted mean over all cycles of the point's episodes, "p95 ms" the mean
of the per-episode 95th percentiles (the rows keep no per-cycle times). Timings are noisy when other
processes share the CPU, and ``--workers`` > cores inflates them.

``--json`` keys (flat), per point index i: ``point_i``, ``n_i``, ``success_rate_i``, ``success_ci_lo_i``,
``success_ci_hi_i``, ``collision_rate_i``, ``latency_mean_ms_i``, ``latency_p95_ms_i``,
``jerk_integral_mean_i``, ``opm_<class>_i``; plus ``rows_written``, ``failed_tasks``.
"""
from __future__ import annotations

import argparse
import itertools
import logging
import math
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from executors import EXECUTORS, make_executor, make_task  # noqa: E402
from runner import DEFAULT_SCENARIOS, PLANNERS, PREDICTORS, REPO, ResultsCSV, resolve_map  # noqa: E402

from ffjax.sim import OPM_CLASSES  # noqa: E402
from ffjax.world import SETUP_NAMES  # noqa: E402
from outputs import write_json  # noqa: E402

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
        lines.append(f"{name:{width}s} {s['n']:4d} {s['success_rate']:7.0%} [{s['success_ci_lo']:4.0%},"
                     f"{s['success_ci_hi']:5.0%}] {s['collision_rate']:6.0%} "
                     + " ".join(f"{s[f'opm_{c}']:8.0%}" for c in OPM_CLASSES)
                     + f" {s['latency_mean_ms']:7.1f} {s['latency_p95_ms']:7.1f} {s['jerk_integral_mean']:9.2f}")
    return "\n".join(lines)


def _axis_values(points, name):
    return sorted({values[name] for _, values in points}, key=lambda v: (isinstance(v, str), v))


def sweep_figures(points, summaries, out: Path) -> list[Path]:
    """Success (with its CI) and comfort against each swept parameter, one line per other-parameter combo;
    the horizon analysis figure when ``horizon`` is swept."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    paths = []
    names = list(points[0][1]) if points and points[0][1] else []
    for name in names:
        xs = _axis_values(points, name)
        pos = {v: i for i, v in enumerate(xs)}
        groups: dict[str, list] = {}
        for (point, values), s in zip(points, summaries):
            rest = ";".join(f"{k}={v}" for k, v in values.items() if k != name) or "all"
            groups.setdefault(rest, []).append((pos[values[name]], s))
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
        for rest, items in groups.items():
            items.sort(key=lambda t: t[0])
            x = [i for i, _ in items]
            rate = [s["success_rate"] for _, s in items]
            err = [[max(0.0, r - s["success_ci_lo"]) for r, (_, s) in zip(rate, items)],
                   [max(0.0, s["success_ci_hi"] - r) for r, (_, s) in zip(rate, items)]]
            ax1.errorbar(x, rate, yerr=err, marker="o", capsize=3, label=rest)
            ax2.plot(x, [s["jerk_integral_mean"] for _, s in items], marker="o", label=rest)
        for ax, ylabel in ((ax1, "success rate (95% CI)"), (ax2, "mean jerk integral")):
            ax.set_xticks(range(len(xs)), [str(v) for v in xs])
            ax.set_xlabel(name)
            ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
        ax1.set_ylim(-0.05, 1.05)
        if len(groups) > 1:
            ax1.legend(fontsize=7)
        fig.tight_layout()
        paths.append(out / f"sweep_{name.replace('.', '_')}.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    if "horizon" in names:
        paths.append(horizon_figure(points, summaries, out / "horizon_analysis.png"))
    return paths


def horizon_figure(points, summaries, path: Path) -> Path:
    """Runtime (mean and p95 cycle latency), comfort (max longitudinal / lateral jerk, share of episodes in
    the two mildest OPM classes) and smoothness (jerk integral) against the horizon, averaged over the other
    swept parameters."""
    import matplotlib.pyplot as plt
    by_h: dict[float, list[dict]] = {}
    for (_, values), s in zip(points, summaries):
        by_h.setdefault(float(values["horizon"]), []).append(s)
    hs = sorted(by_h)
    mean = lambda key: [sum(s[key] for s in by_h[h]) / len(by_h[h]) for h in hs]  # noqa: E731
    fig, axes = plt.subplots(1, 4, figsize=(16, 3.8))
    axes[0].plot(hs, mean("latency_mean_ms"), marker="o", label="mean")
    axes[0].plot(hs, mean("latency_p95_ms"), marker="s", label="p95")
    axes[0].set_ylabel("cycle latency, ms")
    axes[0].legend()
    axes[1].plot(hs, mean("max_lon_jerk_mean"), marker="o", label="max lon. jerk")
    axes[1].plot(hs, mean("max_lat_jerk_mean"), marker="s", label="max lat. jerk")
    axes[1].set_ylabel("comfort: jerk, m/s³")
    axes[1].legend()
    mild = [a + b for a, b in zip(mean(f"opm_{OPM_CLASSES[0]}"), mean(f"opm_{OPM_CLASSES[1]}"))]
    axes[2].plot(hs, mild, marker="o", label="OPM public transport + normal")
    axes[2].plot(hs, mean("success_rate"), marker="s", label="success")
    axes[2].set_ylim(-0.05, 1.05)
    axes[2].set_ylabel("share of episodes")
    axes[2].legend(fontsize=8)
    axes[3].plot(hs, mean("jerk_integral_mean"), marker="o")
    axes[3].set_ylabel("smoothness: jerk integral")
    for ax in axes:
        ax.set_xlabel("planning horizon, s")
        ax.grid(alpha=0.3)
    fig.suptitle("horizon analysis (the paper chose 5 s)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def jax_cache_arg(args) -> Path | None:
    """``--jax-cache``: '' -> <out>/jax_cache, 'none' -> None."""
    if args.jax_cache.lower() == "none":
        return None
    return Path(args.jax_cache) if args.jax_cache else args.out / "jax_cache"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--param", action="append", default=[], help="NAME=v1,v2,... (repeatable: a grid)")
    parser.add_argument("--scenario", default="straight", choices=SETUP_NAMES)
    parser.add_argument("--n", type=int, default=20, help="episodes per point (seeds 0..n-1)")
    parser.add_argument("--planner", default="ffstreams", choices=PLANNERS)
    parser.add_argument("--predictor", default="cv", choices=PREDICTORS)
    parser.add_argument("--map", default="auto", choices=("auto", "builtin", "real"))
    parser.add_argument("--scenarios-dir", type=Path, default=DEFAULT_SCENARIOS)
    parser.add_argument("--executor", default="local", choices=EXECUTORS)
    parser.add_argument("--workers", type=int, default=None, help="worker processes (default: all cores)")
    parser.add_argument("--address", default=None, help="Ray cluster address (default: a local instance)")
    parser.add_argument("--retries", type=int, default=2)
    parser.add_argument("--out", type=Path, default=REPO / "results" / "sweep")
    parser.add_argument("--no-plots", action="store_true")
    parser.add_argument("--jax-cache", default="", help="persistent JAX compilation cache shared by the workers "
                        "(default: <out>/jax_cache; 'none' = off)")
    parser.add_argument("--json", type=Path, default=None)
    return parser


def main(argv=None) -> dict:
    args = _parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if args.n < 1:
        raise SystemExit("--n must be >= 1")
    points = parse_grid(args.param)
    map_kind = resolve_map(args.map, args.scenarios_dir)
    table = ResultsCSV(args.out / "episodes.csv")
    tasks = [make_task(args.planner, args.predictor, map_kind, args.scenario, seed, point=point, params=values,
                       scenarios_dir=args.scenarios_dir) for point, values in points for seed in range(args.n)]
    executor = make_executor(args.executor, args.workers, jax_cache=jax_cache_arg(args), retries=args.retries,
                             address=args.address)
    report = executor.run(
        tasks, table, on_row=lambda task, row: log.info("%s seed %s: %s", task.point, task.seed, row["outcome"]))
    wanted = {t.key for t in tasks}
    rows = [r for r in table.rows if ResultsCSV.key(r) in wanted]
    summaries = [point_summary([r for r in rows if r["point"] == point]) for point, _ in points]
    print(f"\nsweep: {args.planner}/{args.predictor} on {args.scenario} ({map_kind} map), {args.n} episodes per point, "
          f"{report.written} new rows, {report.skipped} already done, {len(report.failed)} failed\n")
    print(summary_table([p for p, _ in points], summaries))
    print(f"\nrows: {table.path}")
    if not args.no_plots and any(s["n"] for s in summaries):
        for path in sweep_figures(points, summaries, args.out):
            print(f"figure: {path}")
    flat = {"rows_written": report.written, "failed_tasks": len(report.failed)}
    for i, ((point, _), s) in enumerate(zip(points, summaries)):
        flat[f"point_{i}"] = point
        flat.update({f"{k}_{i}": v for k, v in s.items()})
    if args.json:
        write_json(args.json, flat)
    if report.failed:
        print(f"{len(report.failed)} task(s) failed after retries (rerun to retry): "
              + "; ".join(f"{t.point} seed {t.seed}: {e}" for t, e in report.failed[:5]))
    return flat


if __name__ == "__main__":
    main()
