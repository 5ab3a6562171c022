"""Evaluate QCNet and the baselines on the same windows of any folder of CommonRoad files.

    python experiments/eval_prediction.py --scenarios ../shared/scenarios --json results/eval_prediction.json
    python experiments/eval_prediction.py --scenarios /some/other/folder --files all

Files: ``validation`` (default: the held-out families, ``ffjax.predict.VALIDATION_FAMILIES``;
a family is the MANIFEST.md entry or the file name's prefix, used for the split only) or
``all`` (every file). Every readable file is evaluated; its kind (highway / intersection)
comes from its map and traffic (``ffjax.predict.map_kind``: intersections and lanelet types,
else the typical speed), never from a manifest. Files whose recorded speeds disagree with
their positions get speeds derived from positions (counted and printed). Unreadable files
are counted and named.

Windows: 2 s history, 6 s future at 10 Hz, one per second; every agent observed at now
and labelled at a horizon is scored there. Per horizon (default 1, 3, 5 s), K = 6 for
QCNet, K = 1 for the baselines: minADE/minFDE over all modes, top2_minADE/top2_minFDE
over the two most probable (what the planner checks), top1_ADE/top1_FDE, miss and
top2_miss (FDE > 2 m), and calibration: best_rank (mean probability rank of the mode
nearest the truth, 1 = most probable), best_prob, brier (mean (1 − p_best)²).

JSON keys (flat): ``<predictor>_<kind>_<metric>_<h>s`` (predictor ∈ qcnet, cv, ca; kind ∈
highway, intersection, all; metric as above or ``count``), ``files_<kind>``,
``windows_<kind>``, ``files_speed_derived``, ``files_unreadable``, and
``ratio_<kind>_<metric>_<h>s_qcnet_over_cv`` for minFDE, top2_minFDE, top1_FDE.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ffjax.experiment import write_json
from ffjax.predict import (
    KINDS,
    TINY,
    ConstantAccelerationPredictor,
    ConstantVelocityPredictor,
    QCNetPredictor,
    load_windows,
    mode_metrics,
    split_families,
)

REPO = Path(__file__).resolve().parents[1]
METRICS = ("minADE", "minFDE", "top2_minADE", "top2_minFDE", "top1_ADE", "top1_FDE", "miss", "top2_miss",
           "best_rank", "best_prob", "brier")
RATIO_METRICS = ("minFDE", "top2_minFDE", "top1_FDE")


def collect(predictors: dict, sets, *, steps: int) -> dict:
    """predictor → kind → list of (xy [A,K,F,2], prob [A,K], target [A,F,2], valid [A,F])."""
    out = {name: {k: [] for k in KINDS} for name in predictors}
    for sw in tqdm(sets, desc="scenarios"):
        for w in sw.windows:
            now = w.history.valid[:, -1]
            for name, pred in predictors.items():
                p = pred.predict(w.history, sw.map, dt=0.1, num_steps=steps + 1)
                out[name][sw.kind].append((p.xy[now, :, 1:].astype(np.float64), p.prob[now],
                                           w.future_xy[now], w.future_valid[now]))
    return out


def summarise(rows: list, horizons) -> dict[str, float]:
    res = {}
    for h in horizons:
        step = int(round(h / 0.1)) - 1
        per = [mode_metrics(*r, step) for r in rows]
        for key in METRICS:
            vals = np.concatenate([m[key] for m in per]).astype(float) if per else np.zeros(0)
            res[f"{key}_{h}s"] = float(vals.mean()) if len(vals) else float("nan")
        res[f"count_{h}s"] = int(sum(len(m["minFDE"]) for m in per))
    return res


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--scenarios", type=Path, default=REPO.parent / "shared" / "scenarios")
    p.add_argument("--files", choices=("validation", "all"), default="validation")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped checkpoint")
    p.add_argument("--horizons", type=float, nargs="+", default=[1, 3, 5], help="s, each ≤ 6")
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--csv", type=Path, default=None)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    if not args.scenarios.is_dir():
        p.error(f"scenario folder {args.scenarios} does not exist")
    horizons = [int(h) if float(h).is_integer() else h for h in args.horizons]
    if any(not 0.1 <= h <= TINY.future_steps * TINY.step_dt for h in horizons):
        p.error(f"--horizons must lie in [0.1, {TINY.future_steps * TINY.step_dt:g}] s, got {args.horizons}")
    import torch
    torch.set_num_threads(args.threads)
    train, val = split_families(args.scenarios)
    paths = sorted(train + val) if args.files == "all" else val
    if not paths:
        p.error(f"no scenario files ({args.files}) in {args.scenarios}")
    sets = load_windows(paths, TINY)
    read = {sw.path for sw in sets}
    unreadable = [q.name for q in paths if q not in read]
    predictors = {"qcnet": QCNetPredictor.from_checkpoint(args.checkpoint), "cv": ConstantVelocityPredictor(),
                  "ca": ConstantAccelerationPredictor()}
    rows = collect(predictors, sets, steps=TINY.future_steps)
    table: dict[str, float] = {"files_unreadable": len(unreadable),
                               "files_speed_derived": sum(sw.speed_derived for sw in sets)}
    for kind in KINDS:
        table[f"files_{kind}"] = sum(sw.kind == kind for sw in sets)
        table[f"windows_{kind}"] = sum(len(sw.windows) for sw in sets if sw.kind == kind)
    for name, by_kind in rows.items():
        by_kind["all"] = [r for k in KINDS for r in by_kind[k]]
        for kind, r in by_kind.items():
            for key, v in summarise(r, horizons).items():
                table[f"{name}_{kind}_{key}"] = v
    for kind in (*KINDS, "all"):
        for h in horizons:
            for key in RATIO_METRICS:
                table[f"ratio_{kind}_{key}_{h}s_qcnet_over_cv"] = (table[f"qcnet_{kind}_{key}_{h}s"]
                                                                   / max(table[f"cv_{kind}_{key}_{h}s"], 1e-9))
    print(f"{len(paths)} files asked ({args.files}), {len(sets)} read, {len(unreadable)} unreadable"
          + (f": {', '.join(unreadable)}" if unreadable else ""))
    print(f"speeds derived from positions in {table['files_speed_derived']} file(s): "
          + ", ".join(sw.path.name for sw in sets if sw.speed_derived))
    for kind in KINDS:
        print(f"{kind}: {table[f'files_{kind}']} files, {table[f'windows_{kind}']} windows: "
              + ", ".join(sw.path.name for sw in sets if sw.kind == kind))
    header = f"{'kind':<13}{'predictor':<8}{'metric':<13}" + "".join(f"{h}s".rjust(8) for h in horizons)
    print(header)
    csv_rows = []
    for kind in KINDS:
        for name in rows:
            for key in METRICS:
                vals = [table[f"{name}_{kind}_{key}_{h}s"] for h in horizons]
                print(f"{kind:<13}{name:<8}{key:<13}" + "".join(f"{v:8.2f}" for v in vals))
                csv_rows.append([kind, name, key] + vals)
        n = [table[f"qcnet_{kind}_count_{h}s"] for h in horizons]
        print(f"{kind:<13}{'agents':<21}" + "".join(f"{v:8d}" for v in n))
    for kind in KINDS:
        print(f"{kind}: QCNet / CV at {horizons[-1]} s: "
              + ", ".join(f"{key} {table[f'ratio_{kind}_{key}_{horizons[-1]}s_qcnet_over_cv']:.2f}"
                          for key in RATIO_METRICS))
    if args.csv:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["kind", "predictor", "metric"] + [f"{h}s" for h in horizons])
            w.writerows(csv_rows)
    if args.json:
        write_json(args.json, table)


if __name__ == "__main__":
    main()
