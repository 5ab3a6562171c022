"""Train the QCNet-style predictor on CommonRoad scenarios (resumable, CPU-sized by default).

Windows: 2 s history + 6 s future at 10 Hz (scenarios with another dt are
resampled), one window per second, ≤ 16 agents each. Train/validation split
by scenario family (``ffjax.predict.VALIDATION_FAMILIES``), never by window.

    nice -n 10 python experiments/train_qcnet.py --config tiny --epochs 12 --max-minutes 25

writes the checkpoint (``--out``, default the shipped
``ffjax/predict/checkpoints/qcnet_small.pt``) and a JSON beside it with the
command line, data split and validation metrics. ``--state`` holds the full
training state (optimizer, epoch, RNG); rerunning the same command resumes.
On a GPU machine use e.g. ``--config small --device cuda --batch-size 32``.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import pickle
import shlex
import sys
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ffjax.experiment import int_at_least, number_above
from ffjax.predict import (
    SMALL,
    TINY,
    QCNet,
    QCNetConfig,
    evaluate_samples,
    load_windows,
    make_optimizer,
    save_checkpoint,
    scene_sample,
    split_families,
    train_epoch,
)

REPO = Path(__file__).resolve().parents[1]


def build_samples(data: Path, cfg: QCNetConfig, cache: Path, stride: float) -> dict:
    if cache.is_file():
        with cache.open("rb") as fh:
            blob = pickle.load(fh)
        if blob.get("key") == (str(data), cfg.hist_steps, cfg.future_steps, stride):
            return blob
    train_paths, val_paths = split_families(data)
    blob = {"key": (str(data), cfg.hist_steps, cfg.future_steps, stride)}
    for name, paths in (("train", train_paths), ("val", val_paths)):
        rows = []
        for sw in tqdm(load_windows(paths, cfg, stride=stride), desc=f"{name} windows"):
            for w in sw.windows:
                rows.append({"family": sw.family, "kind": sw.kind, "file": sw.path.name,
                             "sample": scene_sample(w.history, sw.map, cfg, future_xy=w.future_xy,
                                                    future_valid=w.future_valid)})
        blob[name] = rows
    cache.parent.mkdir(parents=True, exist_ok=True)
    with cache.open("wb") as fh:
        pickle.dump(blob, fh)
    return blob


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", type=Path, default=REPO.parent / "shared" / "scenarios")
    p.add_argument("--config", choices=("tiny", "small"), default="tiny")
    p.add_argument("--epochs", type=int_at_least(1), default=12)
    p.add_argument("--batch-size", type=int_at_least(1), default=8)
    p.add_argument("--lr", type=number_above(0), default=1e-3)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--stride", type=number_above(0), default=1.0, help="window stride, s")
    p.add_argument("--max-minutes", type=number_above(0), default=25.0, help="stop (and save) after this wall time")
    p.add_argument("--cv-prior", action="store_true",
                   help="proposal offsets from constant velocity (QCNetConfig.cv_prior)")
    p.add_argument("--seed", type=int_at_least(0), default=2023)
    p.add_argument("--threads", type=int_at_least(1), default=2)
    p.add_argument("--device", default="cpu")
    p.add_argument("--out", type=Path, default=REPO / "ffjax" / "predict" / "checkpoints" / "qcnet_small.pt")
    p.add_argument("--state", type=Path, default=REPO / "results" / "qcnet_train_state.pt")
    p.add_argument("--cache", type=Path, default=REPO / "results" / "qcnet_windows.pkl")
    return p.parse_args(argv)


def resume(args, cfg: QCNetConfig, model, opt, rng) -> dict:
    """Load ``args.state`` when it matches ``cfg``; returns the loop state (epoch, step, history, seconds)."""
    state = {"epoch": 0, "step": 0, "history": [], "seconds": 0.0}
    if args.state.is_file():
        saved = torch.load(args.state, map_location=args.device, weights_only=False)
        if saved["config"] == cfg.to_dict():
            model.load_state_dict(saved["model"])
            opt.load_state_dict(saved["opt"])
            rng.bit_generator.state = saved["rng"]
            state = saved["state"]
            print(f"resumed from {args.state} at epoch {state['epoch']}")
    return state


def train_loop(args, cfg, model, opt, rng, train, val, state) -> dict:
    """Epochs until ``args.epochs`` or ``args.max_minutes``; saves the full state after every epoch."""
    steps_per_epoch = -(-len(train) // args.batch_size)
    total = steps_per_epoch * args.epochs
    start = time.time()
    while state["epoch"] < args.epochs and state["seconds"] + time.time() - start < args.max_minutes * 60:
        order = rng.permutation(len(train))
        with tqdm(total=steps_per_epoch, desc=f"epoch {state['epoch'] + 1}/{args.epochs}") as bar:
            state["step"], loss = train_epoch(model, opt, train, order, batch_size=args.batch_size,
                                              step=state["step"], total_steps=total, lr=args.lr,
                                              device=args.device, progress=bar)
        metrics = evaluate_samples(model, val, device=args.device)
        state["epoch"] += 1
        state["history"].append({"epoch": state["epoch"], "train_loss": loss, "val_minFDE_6s": metrics["minFDE_6s"],
                                 "val_minADE_6s": metrics["minADE_6s"], "val_MR_6s": metrics["miss_6s"]})
        print(json.dumps(state["history"][-1]))
        args.state.parent.mkdir(parents=True, exist_ok=True)
        torch.save({"config": cfg.to_dict(), "model": model.state_dict(), "opt": opt.state_dict(),
                    "rng": rng.bit_generator.state,
                    "state": {**state, "seconds": state["seconds"] + time.time() - start}}, args.state)
    state["seconds"] += time.time() - start
    return state


def write_outputs(args, cfg, model, blob, state, metrics) -> None:
    """Checkpoint + JSON (command, split, metrics) beside it, and a metric table on stdout."""
    fams = lambda rows: sorted({r["family"] for r in rows})  # noqa: E731
    meta = {"command": "python " + shlex.join(sys.argv), "config": cfg.to_dict(),
            "args": {k: str(v) for k, v in vars(args).items()},
            "split": {"rule": "by scenario family (MANIFEST.md), ffjax.predict.VALIDATION_FAMILIES held out; "
                              "files whose recorded speed disagrees with their positions get speeds from positions; "
                              "kind (highway/intersection) from the map (ffjax.predict.map_kind)",
                      "train_families": fams(blob["train"]), "val_families": fams(blob["val"]),
                      "train_files": sorted({r["file"] for r in blob["train"]}),
                      "val_files": sorted({r["file"] for r in blob["val"]}),
                      "train_windows": len(blob["train"]), "val_windows": len(blob["val"])},
            "epochs_done": state["epoch"], "steps": state["step"], "train_seconds": round(state["seconds"], 1),
            "params": sum(p.numel() for p in model.parameters()), "history": state["history"],
            "val_metrics": metrics}
    save_checkpoint(model.cpu(), args.out, command=meta["command"], epochs_done=state["epoch"])
    args.out.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    print(f"{'metric':<16}" + "".join(f"{h}s".rjust(8) for h in range(1, 7)))
    for key in ("minADE", "minFDE", "miss", "top1_FDE", "brier_minFDE"):
        print(f"{key:<16}" + "".join(f"{metrics[f'{key}_{h}s']:>8.3f}" for h in range(1, 7)))
    print(f"saved {args.out} ({state['epoch']} epochs, {state['seconds'] / 60:.1f} min)")


def main(argv=None):
    args = parse_args(argv)
    if not args.data.is_dir():
        sys.exit(f"error: scenario folder {args.data} does not exist (pass --data DIR)")
    torch.set_num_threads(args.threads)
    cfg = dataclasses.replace(TINY if args.config == "tiny" else SMALL, cv_prior=args.cv_prior)
    blob = build_samples(args.data, cfg, args.cache, args.stride)
    train = [r["sample"] for r in blob["train"]]
    val = [r["sample"] for r in blob["val"]]
    torch.manual_seed(args.seed)
    model = QCNet(cfg).to(args.device)
    opt = make_optimizer(model, lr=args.lr, weight_decay=args.weight_decay)
    rng = np.random.default_rng(args.seed)
    state = train_loop(args, cfg, model, opt, rng, train, val, resume(args, cfg, model, opt, rng))
    write_outputs(args, cfg, model, blob, state, evaluate_samples(model, val, device=args.device))


if __name__ == "__main__":
    main()
