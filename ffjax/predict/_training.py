"""Training helpers: parameter groups, a resumable epoch loop, validation metrics."""
from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from ._features import collate
from ._loss import local_targets, mode_metrics, qcnet_loss

__all__ = ["make_optimizer", "cosine_lr", "train_epoch", "evaluate_samples", "predict_local", "HORIZONS"]

HORIZONS = (1, 2, 3, 4, 5, 6)  # s


def make_optimizer(model: nn.Module, *, lr: float, weight_decay: float) -> torch.optim.AdamW:
    """AdamW with decay only on Linear/attention/GRU weight matrices (spec §4)."""
    decay, no_decay = [], []
    for mod in model.modules():
        for name, p in mod.named_parameters(recurse=False):
            is_matrix = isinstance(mod, (nn.Linear, nn.GRU)) and "weight" in name
            is_fourier = name in ("w1", "w2")
            (decay if is_matrix or is_fourier else no_decay).append(p)
    return torch.optim.AdamW([{"params": decay, "weight_decay": weight_decay},
                              {"params": no_decay, "weight_decay": 0.0}], lr=lr)


def cosine_lr(step: int, total: int, base: float, *, warmup: int = 20) -> float:
    """Linear warm-up then cosine annealing to 0 over ``total`` steps."""
    if step < warmup:
        return base * (step + 1) / warmup
    return 0.5 * base * (1 + math.cos(math.pi * min(step - warmup, total - warmup) / max(total - warmup, 1)))


def train_epoch(model, opt, samples: list[dict], order: np.ndarray, *, batch_size: int, step: int,
                total_steps: int, lr: float, clip: float = 5.0, device="cpu", progress=None) -> tuple[int, float]:
    """One pass over ``samples`` in ``order``; returns (global step, mean loss). ``progress``: tqdm bar."""
    model.train()
    losses = []
    for start in range(0, len(order), batch_size):
        batch = collate([samples[i] for i in order[start:start + batch_size]], device)
        for group in opt.param_groups:
            group["lr"] = cosine_lr(step, total_steps, lr)
        loss, parts = qcnet_loss(model(batch), batch)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(model.parameters(), clip)
        opt.step()
        step += 1
        losses.append(float(loss.detach()))
        if progress is not None:
            progress.update(1)
            lr_now = opt.param_groups[0]["lr"]
            progress.set_postfix(loss=f"{losses[-1]:.2f}", cls=f"{parts['cls']:.2f}", lr=f"{lr_now:.1e}")
    return step, float(np.mean(losses)) if losses else float("nan")


@torch.no_grad()
def predict_local(model, samples: list[dict], *, batch_size: int = 16, device="cpu") -> list[dict[str, np.ndarray]]:
    """Local-frame refined modes per sample: ``xy [A,K,F,2]``, ``prob [A,K]``, ``target``, ``mask``."""
    model.eval()
    out = []
    for start in range(0, len(samples), batch_size):
        chunk = samples[start:start + batch_size]
        batch = collate(chunk, device)
        res = model(batch)
        y, mask = local_targets(batch)
        prob = torch.softmax(res["pi"], dim=-1)
        sizes = np.cumsum([0] + [len(s["pos"]) for s in chunk])
        for i in range(len(chunk)):
            sl = slice(sizes[i], sizes[i + 1])
            out.append({"xy": res["loc_refine"][sl].cpu().numpy(), "prob": prob[sl].cpu().numpy(),
                        "target": y[sl].cpu().numpy(), "mask": mask[sl].cpu().numpy()})
    return out


def evaluate_samples(model, samples: list[dict], *, step_dt: float = 0.1, device="cpu") -> dict[str, float]:
    """Mean K-mode metrics per horizon (``minFDE_5s`` …, horizons within the model's) over labelled agents."""
    preds = predict_local(model, samples, device=device)
    out = {}
    horizon = preds[0]["target"].shape[1] if preds else 0
    for h in HORIZONS:
        step = int(round(h / step_dt)) - 1
        if step >= horizon:
            continue
        per = [mode_metrics(p["xy"], p["prob"], p["target"], p["mask"], step) for p in preds]
        for key in per[0]:
            vals = np.concatenate([m[key] for m in per]).astype(float)
            out[f"{key}_{h}s"] = float(vals.mean()) if len(vals) else float("nan")
        out[f"count_{h}s"] = int(sum(len(m["minFDE"]) for m in per))
    return out
