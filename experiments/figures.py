"""Figures of one episode: the scene with the driven path, obstacles and predictions at a few decision
times (the paper's Fig. 6/7), the velocity / acceleration / jerk profiles with the decision at each
step (Fig. 8), and an animated GIF."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import imageio.v2 as imageio  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

DECISION_COLORS = {"FOLLOW": "tab:green", "YIELD": "tab:orange", "LEFT_CHANGE": "tab:blue", "RIGHT_CHANGE": "tab:cyan",
                   "OVERTAKE": "tab:purple", "STOP": "tab:red", "FALLBACK": "black"}


def _road(ax, episode):
    for lanelet in episode.setup.loaded.scenario.lanelet_network.lanelets:
        poly = np.concatenate([lanelet.left_vertices, lanelet.right_vertices[::-1]])
        ax.fill(poly[:, 0], poly[:, 1], color="0.88", ec="0.7", lw=0.4)
    goal = episode.setup.goal.state_list[0].position
    ax.add_patch(plt.Polygon(goal.vertices, fc="gold", alpha=0.4))


def _box(ax, x, y, yaw, length, width, **kw):
    c, s = np.cos(yaw), np.sin(yaw)
    corners = np.array([[length, width], [length, -width], [-length, -width], [-length, width]]) / 2
    pts = corners @ np.array([[c, s], [-s, c]]) + [x, y]
    ax.add_patch(plt.Polygon(pts, **kw))


def _limits(ax, xy, pad=25.0):
    lo, hi = xy.min(0) - pad, xy.max(0) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")


def scene_figure(episode, result, path: Path) -> Path:
    """Driven path, obstacles and predictions at up to four decision times."""
    log = result.log
    driven = np.array([[r["ego_x"], r["ego_y"]] for r in log])
    snaps = result.snapshots[:: max(1, len(result.snapshots) // 4)][:4] or [(0.0, driven, np.zeros((0, 1, 1, 2)), "")]
    fig, axes = plt.subplots(1, len(snaps), figsize=(5 * len(snaps), 5), squeeze=False)
    for ax, (t, plan_xy, pred_xy, decision) in zip(axes[0], snaps):
        _road(ax, episode)
        ax.plot(driven[:, 0], driven[:, 1], color="tab:blue", lw=1, label="driven")
        ax.plot(plan_xy[:, 0], plan_xy[:, 1], color=DECISION_COLORS.get(decision, "k"), lw=2, label=f"plan: {decision}")
        row = min(log, key=lambda r: abs(r["time"] - t))
        _box(ax, row["ego_x"], row["ego_y"], row["ego_yaw"], 4.508, 1.61, fc="tab:blue")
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
    driven = np.array([[r["ego_x"], r["ego_y"]] for r in result.log])
    frames = []
    for row in result.log[::every]:
        fig, ax = plt.subplots(figsize=(5, 5))
        _road(ax, episode)
        ax.plot(driven[:, 0], driven[:, 1], color="tab:blue", lw=0.8, alpha=0.5)
        _box(ax, row["ego_x"], row["ego_y"], row["ego_yaw"], 4.508, 1.61,
             fc=DECISION_COLORS.get(row["decision"], "tab:blue"))
        for tr in episode.tracks:
            t = row["time"]
            _box(ax, np.interp(t, tr.t, tr.x), np.interp(t, tr.t, tr.y), np.interp(t, tr.t, tr.yaw), tr.length,
                 tr.width, fc="tab:red")
        _limits(ax, np.array([[row["ego_x"], row["ego_y"]]]), pad=40.0)
        ax.set_title(f"t = {row['time']:.1f} s  {row['decision']}")
        fig.canvas.draw()
        frames.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    imageio.mimsave(path, frames, duration=0.2 * every, loop=0)
    return path
