"""QCNet losses (winner-take-all Laplace NLL + mixture classification) and K-mode metrics."""
from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

__all__ = ["local_targets", "qcnet_loss", "mode_metrics"]


def local_targets(b: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """Future positions in each agent's frame at now ``[A,F,2]`` and the label mask ``[A,F]``.

    Only agents observed at now are labelled.
    """
    p0, h0 = b["pos"][:, -1], b["head"][:, -1]
    d = b["fut"] - p0[:, None]
    c, s = torch.cos(h0)[:, None], torch.sin(h0)[:, None]
    y = torch.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], dim=-1)
    mask = b["fut_valid"] & b["valid"][:, -1:]
    return y, mask


def _laplace_nll(loc, scale, y):
    scale = scale.clone()
    with torch.no_grad():
        scale.clamp_(min=1e-6)
    return torch.log(2 * scale) + (y - loc).abs() / scale


def _reg(loc, scale, y, mask):
    nll = _laplace_nll(loc, scale, y).sum(-1) * mask  # [A,F]
    return (nll.sum(0) / mask.sum(0).clamp(min=1)).mean()


def qcnet_loss(out: dict, b: dict) -> tuple[torch.Tensor, dict[str, float]]:
    """Total = reg_propose + reg_refine + cls (spec §4); the WTA mode comes from the proposal.

    The classification term uses each agent's last labelled step (so partial futures count).
    """
    y, mask = local_targets(b)
    maskf = mask.float()
    a = torch.arange(y.shape[0], device=y.device)
    err = torch.linalg.vector_norm(out["loc_propose"] - y[:, None], dim=-1)  # [A,K,F]
    best = (err * maskf[:, None]).sum(-1).argmin(dim=1)
    reg_p = _reg(out["loc_propose"][a, best], out["scale_propose"][a, best], y, maskf)
    reg_r = _reg(out["loc_refine"][a, best], out["scale_refine"][a, best], y, maskf)
    has = mask.any(dim=1)
    last = (mask.shape[1] - 1 - torch.flip(mask, [1]).float().argmax(dim=1))[has]
    ah = a[has]
    loc_t = out["loc_refine"].detach()[ah, :, last]  # [A',K,2]
    scale_t = out["scale_refine"].detach()[ah, :, last]
    nll = _laplace_nll(loc_t, scale_t, y[ah, last][:, None]).sum(-1)
    cls = -torch.logsumexp(F.log_softmax(out["pi"][ah], dim=-1) - nll, dim=-1)
    cls = cls.mean() if len(ah) else out["pi"].sum() * 0.0
    total = reg_p + reg_r + cls
    parts = {"reg_propose": float(reg_p.detach()), "reg_refine": float(reg_r.detach()), "cls": float(cls.detach())}
    return total, parts


def mode_metrics(xy: np.ndarray, prob: np.ndarray, target: np.ndarray, valid: np.ndarray, step: int,
                 *, miss_threshold: float = 2.0) -> dict[str, np.ndarray]:
    """Per-agent metrics at horizon index ``step`` for agents labelled there.

    ``xy [A,K,F,2]``, ``prob [A,K]``, ``target [A,F,2]``, ``valid [A,F]`` → arrays over the
    agents with ``valid[:, step]``: minFDE, minADE (ADE of the best-endpoint mode over
    labelled steps ≤ step), miss (minFDE > threshold), top-1 ADE/FDE, brier-minFDE, and what
    the planner reads: top2_minADE/top2_minFDE (the same over the two most probable modes),
    top2_miss, and calibration: best_rank (1-based probability rank of the best-endpoint
    mode), best_prob (its probability) and brier ((1 − best_prob)²).
    """
    sel = valid[:, step]
    xy, prob, target, valid = xy[sel, :, :step + 1], prob[sel], target[sel, :step + 1], valid[sel, :step + 1]
    err = np.linalg.norm(xy - target[:, None], axis=-1)  # [A,K,S]
    w = valid[:, None].astype(float)
    ade = (err * w).sum(-1) / np.maximum(w.sum(-1), 1)
    fde = err[..., -1]
    a = np.arange(len(fde))
    best = fde.argmin(axis=1) if len(fde) else np.zeros(0, int)
    order = np.argsort(-prob, axis=1, kind="stable") if len(fde) else np.zeros((0, prob.shape[1]), int)
    top = order[:, 0] if len(fde) else np.zeros(0, int)
    top2 = order[:, :2]
    best2 = top2[a, np.take_along_axis(fde, top2, axis=1).argmin(axis=1)] if len(fde) else np.zeros(0, int)
    rank = np.argmax(order == best[:, None], axis=1) + 1
    p = prob / np.maximum(prob.sum(axis=1, keepdims=True), 1e-12)
    return {"minFDE": fde[a, best], "minADE": ade[a, best], "miss": fde[a, best] > miss_threshold,
            "top1_ADE": ade[a, top], "top1_FDE": fde[a, top], "brier_minFDE": fde[a, best] + (1 - p[a, best]) ** 2,
            "top2_minADE": ade[a, best2], "top2_minFDE": fde[a, best2], "top2_miss": fde[a, best2] > miss_threshold,
            "best_rank": rank.astype(float), "best_prob": p[a, best], "brier": (1 - p[a, best]) ** 2}
