"""Figures: of one episode, the scene with the driven path, obstacles and predictions at a few decision
times (the paper's Fig. 6/7), the velocity / acceleration / jerk profiles with the decision at each
step (Fig. 8) and an animated GIF; of a sweep, success and comfort against each swept parameter and the
horizon analysis.

pyplot is imported (on the non-interactive Agg backend) when a figure is drawn, not when this module is.
"""
from __future__ import annotations

from pathlib import Path

import imageio.v2 as imageio
import numpy as np
from matplotlib.patches import Polygon

from ffjax.sim import OPM_CLASSES
from ffjax.vehicle import EGO_VEHICLE

DECISION_COLORS = {"FOLLOW": "tab:green", "YIELD": "tab:orange", "LEFT_CHANGE": "tab:blue", "RIGHT_CHANGE": "tab:cyan",
                   "OVERTAKE": "tab:purple", "STOP": "tab:red", "FALLBACK": "black"}


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _road(ax, episode):
    for lanelet in episode.setup.loaded.scenario.lanelet_network.lanelets:
        poly = np.concatenate([lanelet.left_vertices, lanelet.right_vertices[::-1]])
        ax.fill(poly[:, 0], poly[:, 1], color="0.88", ec="0.7", lw=0.4)
    goal = episode.setup.goal.state_list[0].position
    ax.add_patch(Polygon(goal.vertices, fc="gold", alpha=0.4))


def _box(ax, x, y, yaw, length, width, **kw):
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[length, width], [length, -width], [-length, -width], [-length, width]]) / 2
    pts = corners @ np.array([[c, s], [-s, c]]) + [x, y]
    ax.add_patch(Polygon(pts, **kw))


def _limits(ax, xy, pad=25.0):
    lo, hi = xy.min(0) - pad, xy.max(0) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def scene_figure(episode, result, path: Path) -> Path:
    """Driven path, obstacles and predictions at up to four decision times."""
    plt = _pyplot()
    log = result.log
    driven = np.array([[r["ego_x"], r["ego_y"]] for r in log])
    snaps = result.snapshots[:: max(1, len(result.snapshots) // 4)][:4] or [(0.0, driven, np.zeros((0, 1, 1, 2)), "")]
    fig, axes = plt.subplots(1, len(snaps), figsize=(5 * len(snaps), 5), squeeze=False)
    for ax, (t, plan_xy, pred_xy, decision) in zip(axes[0], snaps):
        _road(ax, episode)
        ax.plot(driven[:, 0], driven[:, 1], color="tab:blue", lw=1, label="driven")
        ax.plot(plan_xy[:, 0], plan_xy[:, 1], color=DECISION_COLORS.get(decision, "k"), lw=2, label=f"plan: {decision}")
        row = min(log, key=lambda r: abs(r["time"] - t))
        _box(ax, row["ego_x"], row["ego_y"], row["ego_yaw"], EGO_VEHICLE.length, EGO_VEHICLE.width, fc="tab:blue")
        for m, name in enumerate(episode.names):
            tr = episode.tracks[m]
            _box(ax, np.interp(t, tr.t, tr.x), np.interp(t, tr.t, tr.y), np.interp(t, tr.t, tr.yaw), tr.length,
                 tr.width, fc="tab:red", alpha=0.8)
            for k in range(min(pred_xy.shape[1], 2)):
                ax.plot(pred_xy[m, k, :, 0], pred_xy[m, k, :, 1], ls="--", color="tab:red", lw=1, alpha=1 - 0.4 * k)
        _limits(ax, np.concatenate([driven, plan_xy]))
        ax.set_title(f"t = {t:.1f} s")
        ax.legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{episode.setup.name} ({episode.setup.map_kind} map), seed {episode.seed}: {result.outcome}")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def profile_figure(episode, result, path: Path) -> Path:
    """Velocity, acceleration and jerk over time, coloured by the decision of each cycle."""
    plt = _pyplot()
    log = result.log
    t = np.array([r["time"] for r in log])
    v, a = np.array([r["ego_v"] for r in log]), np.array([r["ego_a"] for r in log])
    jerk = np.gradient(a, t) if len(t) > 1 else np.zeros_like(t)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for ax, values, label in zip(axes, (v, a, jerk), ("v [m/s]", "a [m/s²]", "jerk [m/s³]")):
        ax.plot(t, values, color="0.3", lw=1)
        for decision, color in DECISION_COLORS.items():
            sel = np.array([r["decision"] == decision for r in log])
            if sel.any():
                ax.scatter(t[sel], values[sel], s=10, color=color, label=decision)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"{episode.setup.name}, seed {episode.seed}: {result.outcome}, OPM {result.metrics.get('opm_class')}")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path


def episode_gif(episode, result, path: Path, *, every: int = 2) -> Path:
    """An animated GIF of the episode (one frame per ``every`` cycles)."""
    plt = _pyplot()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    driven = np.array([[r["ego_x"], r["ego_y"]] for r in result.log])
    frames = []
    for row in result.log[::every]:
        fig, ax = plt.subplots(figsize=(5, 5))
        _road(ax, episode)
        ax.plot(driven[:, 0], driven[:, 1], color="tab:blue", lw=0.8, alpha=0.5)
        _box(ax, row["ego_x"], row["ego_y"], row["ego_yaw"], EGO_VEHICLE.length, EGO_VEHICLE.width,
             fc=DECISION_COLORS.get(row["decision"], "tab:blue"))
        for tr in episode.tracks:
            t = row["time"]
            _box(ax, np.interp(t, tr.t, tr.x), np.interp(t, tr.t, tr.y), np.interp(t, tr.t, tr.yaw), tr.length,
                 tr.width, fc="tab:red")
        _limits(ax, np.array([[row["ego_x"], row["ego_y"]]]), pad=40.0)
        ax.set_title(f"t = {row['time']:.1f} s  {row['decision']}")
        canvas = fig.canvas                  # an Agg canvas (``_pyplot`` selects Agg): it has the pixel buffer
        if not isinstance(canvas, FigureCanvasAgg):
            raise RuntimeError(f"episode_gif needs matplotlib's Agg backend, got a {type(canvas).__name__}")
        canvas.draw()
        frames.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    imageio.mimsave(path, frames, duration=0.2 * every, loop=0)
    return path


def _axis_values(points, name):
    return sorted({values[name] for _, values in points}, key=lambda v: (isinstance(v, str), v))


def sweep_figures(points, summaries, out: Path) -> list[Path]:
    """Success (with its CI) and comfort against each swept parameter, one line per other-parameter combo;
    the horizon analysis figure when ``horizon`` is swept."""
    plt = _pyplot()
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
    plt = _pyplot()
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


def predictor_comparison_figure(runs: list, path: Path, *, at: float | None = None) -> Path:
    """The same episode under several predictors: top, the scene at time ``at`` (s; default the first cycle
    whose decision differs between the runs) with each run's plan and its predictions (all stored modes,
    the most probable darkest); bottom, speed and arclength over time with each cycle's decision.

    Args:
        runs: ``[(label, episode, result), ...]``; each result recorded with snapshots every cycle
            (``run_row(..., keep=True, snapshot=cycle_dt)``).
    """
    plt = _pyplot()
    logs = [result.log for _, _, result in runs]
    if at is None:
        steps = min(len(log) for log in logs)
        differ = [k for k in range(steps) if len({log[k]["decision"] for log in logs}) > 1]
        at = logs[0][differ[0]]["time"] if differ else 0.0
    fig = plt.figure(figsize=(5.5 * len(runs), 9))
    grid = fig.add_gridspec(2, len(runs), height_ratios=(3, 2))
    for i, (label, episode, result) in enumerate(runs):
        ax = fig.add_subplot(grid[0, i])
        t_snap, plan_xy, pred_xy, decision = min(result.snapshots, key=lambda snap: abs(snap[0] - at))
        driven = np.array([[r["ego_x"], r["ego_y"]] for r in result.log])
        _road(ax, episode)
        row = min(result.log, key=lambda r: abs(r["time"] - t_snap))
        _box(ax, row["ego_x"], row["ego_y"], row["ego_yaw"], EGO_VEHICLE.length, EGO_VEHICLE.width, fc="tab:blue")
        ax.plot(plan_xy[:, 0], plan_xy[:, 1], color=DECISION_COLORS.get(decision, "k"), lw=2, label=f"plan: {decision}")
        for m in range(len(episode.tracks)):
            tr = episode.tracks[m]
            _box(ax, np.interp(t_snap, tr.t, tr.x), np.interp(t_snap, tr.t, tr.y), np.interp(t_snap, tr.t, tr.yaw),
                 tr.length, tr.width, fc="tab:red", alpha=0.8)
            true = (tr.t >= t_snap) & (tr.t <= t_snap + 6.0)
            ax.plot(tr.x[true], tr.y[true], color="k", lw=1, ls=":", label="true future" if m == 0 else None)
            for k in range(pred_xy.shape[1]):
                ax.plot(pred_xy[m, k, :, 0], pred_xy[m, k, :, 1], ls="--", color="tab:red", lw=1,
                        alpha=max(1.0 - 0.15 * k, 0.2), label="predicted modes" if m == 0 and k == 0 else None)
        _limits(ax, np.concatenate([driven, plan_xy]))
        ax.set_title(f"{label}: t = {t_snap:.1f} s, {result.outcome} at {result.time:.1f} s")
        ax.legend(fontsize=7, loc="upper left")
    ax_v = fig.add_subplot(grid[1, :])
    for (label, _, result), style in zip(runs, ("-", "--", ":", "-.")):
        t = np.array([r["time"] for r in result.log])
        ax_v.plot(t, [r["ego_v"] for r in result.log], ls=style, color="0.3", lw=1, label=f"{label}: v")
        for decision, color in DECISION_COLORS.items():
            sel = np.array([r["decision"] == decision for r in result.log])
            if sel.any():
                ax_v.scatter(t[sel], np.array([r["ego_v"] for r in result.log])[sel], s=8, color=color)
    ax_v.axvline(at, color="0.6", lw=0.8)
    ax_v.set_xlabel("t [s]")
    ax_v.set_ylabel("v [m/s] (dots: decision colours)")
    ax_v.grid(alpha=0.3)
    ax_v.legend(fontsize=8)
    episode = runs[0][1]
    fig.suptitle(f"{episode.setup.name} ({episode.setup.map_kind} map), seed {episode.seed}")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
    return path
