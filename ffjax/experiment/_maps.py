"""Load the built-in maps (and the paper's real maps when ../shared exists), build the
reference paths of the paper's set-ups, print a summary and save a PNG of each map.

    ffjax maps [--out results/maps] [--scenarios ../shared/scenarios] [--json PATH]

(``python experiments/show_maps.py`` is the same command.)
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Literal

import numpy as np

from ffjax.world import SETUP_NAMES, lane_geometry, paper_setup, reference_path

from ._outputs import write_json
from ._rows import default_results_dir, default_scenarios_dir


def draw(setups, path: Path) -> None:
    """One PNG of the map of ``setups`` (set-ups on the same map) with their routes, lanes and goals."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon
    loaded = setups[0].loaded
    fig, ax = plt.subplots(figsize=(8, 8))
    for lanelet in loaded.scenario.lanelet_network.lanelets:
        poly = np.concatenate([lanelet.left_vertices, lanelet.right_vertices[::-1]])
        ax.fill(poly[:, 0], poly[:, 1], color="0.85", ec="0.6", lw=0.5)
    colors = iter(["tab:blue", "tab:orange", "tab:green", "tab:red"])
    for setup in setups:
        net = setup.loaded.scenario.lanelet_network
        geometry = lane_geometry(net, setup.route)
        c = next(colors)
        ax.plot(geometry.path.x, geometry.path.y, color=c, lw=2, label=f"{setup.name}: route {setup.route}")
        for side in (geometry.left, geometry.right):
            if side is not None:
                ax.plot(side.x, side.y, color=c, lw=1, ls="--")
        for obstacle in setup.obstacles:
            ref = reference_path(net, obstacle.route)
            ax.plot(ref.x, ref.y, color="k", lw=0.8, ls=":")
        goal = setup.goal.state_list[0].position
        ax.add_patch(Polygon(goal.vertices, fc=c, alpha=0.3))
    x0, y0, yaw0 = setups[0].ego_start
    ax.arrow(x0, y0, 4 * np.cos(yaw0), 4 * np.sin(yaw0), width=0.6, color="k")
    ax.set_aspect("equal")
    ax.legend(loc="best", fontsize=8)
    ax.set_title(loaded.source)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def show_maps(argv=None, *, prog: str | None = None) -> dict:
    """The ``maps`` command with command-line arguments ``argv``; returns the flat summary."""
    parser = argparse.ArgumentParser(prog=prog, description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=default_results_dir() / "maps")
    parser.add_argument("--scenarios", type=Path, default=default_scenarios_dir())
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    kinds: list[Literal["builtin", "real"]] = ["builtin", "real"] if args.scenarios.is_dir() else ["builtin"]
    if "real" not in kinds:
        print(f"note: {args.scenarios} not found; showing the built-in maps only")
    summary = {}
    print(f"{'map':8s} {'set-up':10s} {'route':22s} {'length m':>9s} {'max |kappa|':>11s} {'left':>5s} {'right':>5s}")
    for kind in kinds:
        for group in (("left_turn", "straight"), ("overtake",)):
            setups = [paper_setup(n, map_kind=kind, scenarios_dir=args.scenarios) for n in group]
            for s in setups:
                g = lane_geometry(s.loaded.scenario.lanelet_network, s.route)
                print(f"{kind:8s} {s.name:10s} {str(s.route):22s} {g.path.length:9.1f} "
                      f"{np.abs(g.path.kappa).max():11.3f} "
                      f"{'yes' if g.left else '-':>5s} {'yes' if g.right else '-':>5s}")
                summary[f"route_length_m_{kind}_{s.name}"] = round(g.path.length, 2)
            png = args.out / f"{kind}_{'intersection' if group[0] != 'overtake' else 'highway'}.png"
            draw(setups, png)
            print(f"  wrote {png}")
    assert all(n in SETUP_NAMES for n in ("left_turn", "straight", "overtake"))
    if args.json:
        write_json(args.json, summary)
    return summary
