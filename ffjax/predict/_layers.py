"""QCNet building blocks in plain PyTorch: Fourier embedding, sparse graph attention, geometry."""
from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["wrap_angle", "angle_between", "relative_pose", "segment_softmax", "FourierEmbedding", "AttentionLayer"]


# Angles within this of −π are moved to just above +π, so that rounding noise on a value of
# exactly ±π (a neighbour straight behind, a reversed lane piece) cannot flip it by 2π.
ANGLE_SEAM = 1e-4


def _canonical(a: torch.Tensor) -> torch.Tensor:
    return torch.where(a < -math.pi + ANGLE_SEAM, a + 2 * math.pi, a)


def wrap_angle(a: torch.Tensor) -> torch.Tensor:
    """Angle mapped to [−π + ANGLE_SEAM, π + ANGLE_SEAM)."""
    return _canonical((a + math.pi) % (2 * math.pi) - math.pi)


def angle_between(heading: torch.Tensor, vec: torch.Tensor) -> torch.Tensor:
    """Signed angle from the unit vector at ``heading [E]`` to ``vec [E,2]`` (0 for a zero vector)."""
    c, s = torch.cos(heading), torch.sin(heading)
    return _canonical(torch.atan2(c * vec[:, 1] - s * vec[:, 0], c * vec[:, 0] + s * vec[:, 1]))


def relative_pose(pos_src, head_src, pos_dst, head_dst) -> torch.Tensor:
    """``[E,3]`` edge encoding in the dst frame: distance, bearing of src, heading difference."""
    d = pos_src - pos_dst
    return torch.stack([torch.linalg.vector_norm(d, dim=-1), angle_between(head_dst, d),
                        wrap_angle(head_src - head_dst)], dim=-1)


def segment_softmax(logits: torch.Tensor, index: torch.Tensor, num: int) -> torch.Tensor:
    """Softmax of ``logits [E,H]`` over the edges sharing ``index [E]`` (dst ids < ``num``).

    Scatter-based: empty segments never appear, so no NaN arises.
    """
    h = logits.shape[1]
    idx = index[:, None].expand(-1, h)
    top = logits.new_full((num, h), -torch.inf).scatter_reduce(0, idx, logits.detach(), "amax", include_self=True)
    ex = torch.exp(logits - top[index])
    den = logits.new_zeros((num, h)).index_add_(0, index, ex)
    return ex / den[index]


class FourierEmbedding(nn.Module):
    """Learnable-frequency Fourier features of ``in_dim`` scalars, summed with categorical embeddings.

    x_i → [cos 2πf_i x_i, sin 2πf_i x_i, x_i] → Lin–LN–ReLU–Lin per scalar → Σ_i (+ Σ cats) → LN–ReLU–Lin.
    """

    def __init__(self, in_dim: int, hidden: int, bands: int):
        super().__init__()
        self.in_dim, self.hidden = in_dim, hidden
        if in_dim:
            self.freqs = nn.Parameter(torch.randn(in_dim, bands) * 0.02)
            self.w1 = nn.Parameter(torch.empty(in_dim, 2 * bands + 1, hidden))
            self.b1 = nn.Parameter(torch.zeros(in_dim, hidden))
            self.ln_g = nn.Parameter(torch.ones(in_dim, hidden))
            self.ln_b = nn.Parameter(torch.zeros(in_dim, hidden))
            self.w2 = nn.Parameter(torch.empty(in_dim, hidden, hidden))
            self.b2 = nn.Parameter(torch.zeros(in_dim, hidden))
            for w in (self.w1, self.w2):
                for i in range(in_dim):
                    nn.init.xavier_uniform_(w.data[i])
        self.out = nn.Sequential(nn.LayerNorm(hidden), nn.ReLU(inplace=True), nn.Linear(hidden, hidden))

    def forward(self, x: torch.Tensor | None, cats: list[torch.Tensor] = ()) -> torch.Tensor:
        """``x [E,in_dim]`` (or None when in_dim = 0), ``cats`` list of ``[E,D]`` → ``[E,D]``."""
        h = None
        if self.in_dim:
            ang = x[..., None] * self.freqs * (2 * math.pi)
            feat = torch.cat([torch.cos(ang), torch.sin(ang), x[..., None]], dim=-1)
            z = torch.einsum("eif,ifd->eid", feat, self.w1) + self.b1
            z = F.relu(F.layer_norm(z, (self.hidden,)) * self.ln_g + self.ln_b)
            h = (torch.einsum("eid,idk->eik", z, self.w2) + self.b2).sum(dim=1)
        for c in cats:
            h = c if h is None else h + c
        return self.out(h)


class AttentionLayer(nn.Module):
    """QCNet's sparse multi-head attention block over edges src → dst with edge encodings r.

    Pre-LN, keys/values plus projected ``r``, segment softmax per dst, gated
    update with a skip of x_dst, post-LN residual, then a pre/post-LN FFN.
    A dst without edges gets agg = 0.
    """

    def __init__(self, hidden: int, heads: int, head_dim: int, dropout: float, *, bipartite: bool, has_r: bool):
        super().__init__()
        self.heads, self.head_dim, self.has_r = heads, head_dim, has_r
        inner = heads * head_dim
        self.ln_src = nn.LayerNorm(hidden)
        self.ln_dst = nn.LayerNorm(hidden) if bipartite else self.ln_src
        self.to_q = nn.Linear(hidden, inner)
        self.to_k = nn.Linear(hidden, inner, bias=False)
        self.to_v = nn.Linear(hidden, inner)
        if has_r:
            self.ln_r = nn.LayerNorm(hidden)
            self.to_k_r = nn.Linear(hidden, inner, bias=False)
            self.to_v_r = nn.Linear(hidden, inner)
        self.to_s = nn.Linear(hidden, inner)
        self.to_g = nn.Linear(inner + hidden, inner)
        self.to_out = nn.Linear(inner, hidden)
        self.drop = nn.Dropout(dropout)
        self.ln_post = nn.LayerNorm(hidden)
        self.ff = nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, 4 * hidden), nn.ReLU(inplace=True),
                                nn.Dropout(dropout), nn.Linear(4 * hidden, hidden), nn.LayerNorm(hidden))

    def forward(self, x_src: torch.Tensor, x_dst: torch.Tensor, r: torch.Tensor | None, edges: torch.Tensor,
                *, modes: int = 1) -> torch.Tensor:
        """``x_src [Ns,D]``, ``x_dst [Nd,D]``, ``r [E,D]``, ``edges [2,E]`` (src, dst) → new ``x_dst [Nd,D]``.

        With ``modes`` = K > 1, ``x_dst`` holds K queries per dst node (``[Nd·K,D]``, node-major)
        and every edge feeds all K of them: keys and values are computed once per edge.
        """
        src, dst = edges[0], edges[1]
        xs, xd = self.ln_src(x_src), self.ln_dst(x_dst)
        e, h, hd = src.shape[0], self.heads, self.head_dim
        nodes = x_dst.shape[0] // modes
        q = self.to_q(xd).view(nodes, modes, h, hd)[dst]  # [E,K,H,hd]
        k, v = self.to_k(xs)[src], self.to_v(xs)[src]
        if self.has_r:
            rn = self.ln_r(r)
            k, v = k + self.to_k_r(rn), v + self.to_v_r(rn)
        k, v = k.view(e, 1, h, hd), v.view(e, 1, h, hd)
        logits = ((q * k).sum(-1) / math.sqrt(hd)).reshape(e, modes * h)
        attn = self.drop(segment_softmax(logits, dst, nodes)).view(e, modes, h, 1)
        agg = x_dst.new_zeros((nodes, modes, h, hd)).index_add_(0, dst, v * attn).reshape(nodes * modes, h * hd)
        g = torch.sigmoid(self.to_g(torch.cat([agg, xd], dim=-1)))
        out = agg + g * (self.to_s(xd) - agg)
        x = x_dst + self.ln_post(self.drop(self.to_out(out)))
        return x + self.ff(x)
