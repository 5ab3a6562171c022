"""Evaluate QCNet and the baselines on the same windows (validation families by default).

    python experiments/eval_prediction.py --scenarios ../shared/scenarios --csv results/eval_prediction.csv \
        --png results/rmse_vs_horizon.png --json results/eval_prediction.json

Windows: 2 s history, 6 s future at 10 Hz, one per second, every agent observed
at now with ≥ 1 s of future is scored at each horizon it is observed at.
Metrics (K = 6 for QCNet, K = 1 for the baselines): minADE, minFDE, miss rate
(minFDE > 2 m), top-1 ADE/FDE and brier-minFDE per horizon 1…6 s, split into
highway (NGSIM US-101, highD, exiD) and intersection windows. The figure is
the RMSE of the best predicted trajectory (best endpoint at the last observed
step) against the prediction horizon.

JSON keys: ``<predictor>_<kind>_<metric>_<h>s`` (predictor ∈ qcnet, cv, ca;
kind ∈ highway, intersection, all; metric ∈ minADE, minFDE, miss, top1_ADE,
top1_FDE, brier_minFDE, count), plus ``ratio_<kind>_minFDE_<h>s_qcnet_over_cv``.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ffjax.predict import (HORIZONS, TINY, ConstantAccelerationPredictor, ConstantVelocityPredictor, QCNetPredictor,
                           load_windows, mode_metrics, split_families)
from ffjax.experiment import write_json

REPO = Path(__file__).resolve().parents[1]
METRICS = ("minADE", "minFDE", "miss", "top1_ADE", "top1_FDE", "brier_minFDE")


def collect(predictors: dict, sets, *, steps: int) -> dict:
    """predictor → kind → list of (xy [A,K,F,2], prob [A,K], target [A,F,2], valid [A,F])."""
    out = {name: {"highway": [], "intersection": []} for name in predictors}
    for sw in tqdm(sets, desc="scenarios"):
        for w in sw.windows:
            now = w.history.valid[:, -1]
            for name, pred in predictors.items():
                p = pred.predict(w.history, sw.map, dt=0.1, num_steps=steps + 1)
                out[name][sw.kind].append((p.xy[now, :, 1:].astype(np.float64), p.prob[now],
                                           w.future_xy[now], w.future_valid[now]))
    return out


def summarise(rows: list) -> dict[str, float]:
    res = {}
    for h in HORIZONS:
        step = int(round(h / 0.1)) - 1
        per = [mode_metrics(*r, step) for r in rows]
        for key in METRICS:
            vals = np.concatenate([m[key] for m in per]).astype(float) if per else np.zeros(0)
            res[f"{key}_{h}s"] = float(vals.mean()) if len(vals) else float("nan")
        res[f"count_{h}s"] = int(sum(len(m["minFDE"]) for m in per))
    return res


def rmse_curve(rows: list, steps: int) -> np.ndarray:
    """``[F]`` RMSE of the best-endpoint mode at each future step."""
    sq, cnt = np.zeros(steps), np.zeros(steps)
    for xy, _, target, valid in rows:
        if not len(xy):
            continue
        last = steps - 1 - np.argmax(valid[:, ::-1], axis=1)
        a = np.arange(len(xy))
        best = np.linalg.norm(xy[a, :, last] - target[a, last][:, None], axis=-1).argmin(axis=1)
        err = np.sum((xy[a, best] - target) ** 2, axis=-1)
        sq += np.where(valid, err, 0).sum(0)
        cnt += valid.sum(0)
    return np.sqrt(sq / np.maximum(cnt, 1))


def plot(curves: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=False)
    for ax, kind in zip(axes, ("highway", "intersection")):
        for name, by_kind in curves.items():
            c = by_kind[kind]
            ax.plot(0.1 * np.arange(1, len(c) + 1), c, label=name)
        ax.set(title=f"{kind} windows", xlabel="prediction horizon (s)", ylabel="RMSE of best trajectory (m)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", type=Path, default=REPO.parent / "shared" / "scenarios")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped checkpoint")
    p.add_argument("--all-files", action="store_true", help="evaluate every file, not only validation families")
    p.add_argument("--csv", type=Path, default=None)
    p.add_argument("--png", type=Path, default=REPO / "results" / "rmse_vs_horizon.png")
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if not args.scenarios.is_dir():
        p.error(f"scenario folder {args.scenarios} does not exist")
    train, val = split_families(args.scenarios)
    sets = load_windows(sorted(train + val) if args.all_files else val, TINY)
    predictors = {"qcnet": QCNetPredictor.from_checkpoint(args.checkpoint), "cv": ConstantVelocityPredictor(),
                  "ca": ConstantAccelerationPredictor()}
    steps = TINY.future_steps
    rows = collect(predictors, sets, steps=steps)
    table, curves = {}, {}
    for name, by_kind in rows.items():
        by_kind["all"] = by_kind["highway"] + by_kind["intersection"]
        curves[name] = {k: rmse_curve(v, steps) for k, v in by_kind.items()}
        for kind, r in by_kind.items():
            for key, val in summarise(r).items():
                table[f"{name}_{kind}_{key}"] = val
    for kind in ("highway", "intersection", "all"):
        for h in HORIZONS:
            table[f"ratio_{kind}_minFDE_{h}s_qcnet_over_cv"] = (table[f"qcnet_{kind}_minFDE_{h}s"]
                                                                / max(table[f"cv_{kind}_minFDE_{h}s"], 1e-9))
    plot(curves, args.png)
    header = f"{'kind':<13}{'predictor':<8}{'metric':<14}" + "".join(f"{h}s".rjust(8) for h in HORIZONS)
    print(header)
    csv_rows = []
    for kind in ("highway", "intersection"):
        for name in rows:
            for key in METRICS:
                vals = [table[f"{name}_{kind}_{key}_{h}s"] for h in HORIZONS]
                print(f"{kind:<13}{name:<8}{key:<14}" + "".join(f"{v:8.2f}" for v in vals))
                csv_rows.append([kind, name, key] + vals)
        n = [table[f"qcnet_{kind}_count_{h}s"] for h in HORIZONS]
        print(f"{kind:<13}{'agents':<22}" + "".join(f"{v:8d}" for v in n))
    for kind in ("highway", "intersection"):
        print(f"{kind}: QCNet minFDE / CV FDE at 5 s = {table[f'ratio_{kind}_minFDE_5s_qcnet_over_cv']:.2f}")
    print(f"figure: {args.png}")
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["kind", "predictor", "metric"] + [f"{h}s" for h in HORIZONS])
            w.writerows(csv_rows)
    if args.json:
        write_json(args.json, table)


if __name__ == "__main__":
    main()
