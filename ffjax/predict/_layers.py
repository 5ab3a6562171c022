"""QCNet building blocks in plain PyTorch: Fourier embedding, sparse graph attention, geometry."""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import cast

import torch
from torch import nn
from torch.nn import functional as F

__all__ = ["wrap_angle", "angle_between", "relative_pose", "segment_softmax", "dense_slots", "to_slots", "SlotKV",
           "FourierEmbedding", "AttentionLayer", "mlp"]


# Angles within this of −π are moved to just above +π, so that rounding noise on a value of
# exactly ±π (a neighbour straight behind, a reversed lane piece) cannot flip it by 2π.
ANGLE_SEAM = 1e-4
LN_EPS = 1e-5  # nn.LayerNorm's default, for the Fourier embedding's per-scalar norms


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

    def forward(self, x: torch.Tensor | None, cats: Sequence[torch.Tensor] = ()) -> torch.Tensor:
        """``x [E,in_dim]`` (or None when in_dim = 0), ``cats`` list of ``[E,D]`` → ``[E,D]``."""
        h = None
        if self.in_dim:
            if x is None:
                raise ValueError(f"FourierEmbedding with in_dim = {self.in_dim} needs x [E,{self.in_dim}], got None")
            n, d = self.in_dim, self.hidden
            # scalar-major layout [n,E,·]: one batched first layer, then per scalar a contiguous [E,d]
            # block whose layer norm applies its own affine (no broadcast multiply over [E,n,d])
            xt = x.T[..., None]
            ang = xt * _derived(self, "freqs", (self.freqs,), lambda: (self.freqs * (2 * math.pi))[:, None, :])
            # the first layer's bias as a weight row on a constant-1 feature: one bmm, no [n,E,d]
            # broadcast copy of the bias (which cost more than the product on 10^4 edges)
            w1 = _derived(self, "w1b", (self.w1, self.b1), lambda: torch.cat([self.w1, self.b1[:, None]], dim=1))
            z = torch.bmm(torch.cat([torch.cos(ang), torch.sin(ang), xt, torch.ones_like(xt)], dim=-1), w1)
            # Σ_i z_i @ w2_i accumulated in place, the biases summed once
            h = _derived(self, "b2", (self.b2,), lambda: self.b2.sum(0))
            for i in range(n):
                zi = torch.relu_(torch.layer_norm(z[i], (d,), self.ln_g[i], self.ln_b[i], LN_EPS, False))
                h = torch.addmm(h, zi, self.w2[i]) if i == 0 else h.addmm_(zi, self.w2[i])
        for c in cats:
            h = c if h is None else h + c
        if h is None:
            raise ValueError("FourierEmbedding with in_dim = 0 needs at least one categorical embedding in cats")
        # the layers __init__ put in self.out (a Sequential, for the checkpoint's parameter names)
        ln, lin = cast(nn.LayerNorm, self.out[0]), cast(nn.Linear, self.out[2])
        return F.linear(torch.relu_(_ln(ln, h)), lin.weight, lin.bias)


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
        if x_src is x_dst and self.ln_src is self.ln_dst:
            # self-attention: one layer norm and one product give the sources' keys/values and q/s/gate
            kv, qsg = self._self_projections(x_src)
            return self.attend(*self._edge_keys_values(kv[edges[0]], r), x_dst, edges[1], modes=modes, qsg=qsg)
        return self.attend(*self.keys_values(x_src, r, edges[0]), x_dst, edges[1], modes=modes)

    def keys_values(self, x_src: torch.Tensor, r: torch.Tensor | None,
                    src: torch.Tensor | slice) -> tuple[torch.Tensor, torch.Tensor]:
        """Per-edge keys and values ``[E,H·hd]`` each (they do not depend on x_dst, so a caller
        that attends with the same sources several times computes them once). ``src [E]``: the
        edges' source rows of ``x_src`` (a slice such as ``slice(None)``: one edge per row)."""
        return self._edge_keys_values(F.linear(_ln(self.ln_src, x_src), *self._kv_weights())[src], r)

    def _edge_keys_values(self, kv: torch.Tensor, r: torch.Tensor | None) -> tuple[torch.Tensor, torch.Tensor]:
        """Keys and values from the edges' source projections ``kv [E,2·H·hd]`` (which carry the
        v biases of both products) plus the projected edge encodings ``r``."""
        inner = self.heads * self.head_dim
        if self.has_r:
            if r is None:
                raise ValueError("AttentionLayer with has_r = True needs edge encodings r [E,D], got None")
            w = _derived(self, "kv_r", (self.to_k_r.weight, self.to_v_r.weight),
                         lambda: torch.cat([self.to_k_r.weight, self.to_v_r.weight]).T)
            kv = torch.addmm(kv, _ln(self.ln_r, r), w)
        return kv[:, :inner], kv[:, inner:]

    def _kv_weights(self) -> tuple[torch.Tensor, torch.Tensor]:
        """The sources' k/v product: weight ``[2·H·hd,D]`` and bias (0 for k; v's own bias plus,
        with edge encodings, v_r's, added once per source instead of once per edge)."""
        params = (self.to_k.weight, self.to_v.weight, self.to_v.bias) + (
            (self.to_v_r.bias,) if self.has_r else ())
        return _derived(self, "kv", params, lambda: (
            torch.cat([self.to_k.weight, self.to_v.weight]),
            torch.cat([torch.zeros_like(self.to_v.bias),
                       self.to_v.bias + self.to_v_r.bias if self.has_r else self.to_v.bias])))

    def _self_projections(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``(kv [N,2·H·hd], qsg [N,3·H·hd])`` of a self-attention layer's nodes ``x [N,D]``."""
        params = (self.to_k.weight, self.to_v.weight, self.to_v.bias, self.to_q.weight, self.to_q.bias,
                  self.to_s.weight, self.to_s.bias, self.to_g.weight, self.to_g.bias) + (
            (self.to_v_r.bias,) if self.has_r else ())
        w, bias = _derived(self, "self", params, lambda: (
            torch.cat([self._kv_weights()[0], self._qsg_weights()[0]]),
            torch.cat([self._kv_weights()[1], self._qsg_weights()[1]])))
        out = F.linear(_ln(self.ln_src, x), w, bias)
        split = 2 * self.heads * self.head_dim
        return out[:, :split], out[:, split:]

    def self_attend_dense(self, x: torch.Tensor, *, modes: int) -> torch.Tensor:
        """Each node's K queries ``x [N·K,D]`` attend to the node's K queries (all K×K pairs)."""
        nodes = x.shape[0] // modes
        kv, qsg = self._self_projections(x)
        k, v = self._edge_keys_values(kv, None)
        full = torch.ones((nodes, modes), dtype=torch.bool, device=x.device)
        return self.attend_dense(self.slot_kv(k.reshape(nodes, modes, -1), v.reshape(nodes, modes, -1), full), x,
                                 modes=modes, qsg=qsg, few_slots=True)

    def attend(self, k: torch.Tensor, v: torch.Tensor, x_dst: torch.Tensor, dst: torch.Tensor, *,
               modes: int = 1, qsg: torch.Tensor | None = None) -> torch.Tensor:
        """New ``x_dst`` from per-edge ``k``, ``v`` (see ``keys_values``) and the edges' ``dst [E]``
        (``qsg``: x_dst's q/s/gate product when the caller has it already)."""
        e, h, hd = dst.shape[0], self.heads, self.head_dim
        inner = h * hd
        nodes = x_dst.shape[0] // modes
        # q, the skip s and the x_dst part of the gate from one product
        if qsg is None:
            qsg = F.linear(_ln(self.ln_dst, x_dst), *self._qsg_weights())
        q = qsg[:, :inner].reshape(nodes, modes, h, hd)[dst]  # [E,K,H,hd]
        logits = (q * k.reshape(e, 1, h, hd)).sum(-1).reshape(e, modes * h) / math.sqrt(hd)
        # segment softmax (see segment_softmax) with the division by each dst's sum after the
        # aggregation: once per dst instead of once per edge (an edge-less dst: 0 / 1 = 0)
        top = logits.new_full((nodes, modes * h), -torch.inf).scatter_reduce(
            0, dst[:, None].expand(-1, modes * h), logits.detach(), "amax", include_self=True)
        ex = torch.exp(logits - top[dst])
        den = logits.new_zeros((nodes, modes * h)).index_add_(0, dst, ex).clamp_min_(1.0)
        if self.training:
            ex = self.drop(ex)
        msg = v.reshape(e, 1, h, hd) * ex.view(e, modes, h, 1)
        agg = x_dst.new_zeros((nodes, modes, h, hd)).index_add_(0, dst, msg).div_(den.view(nodes, modes, h, 1))
        return self._update(agg.reshape(nodes * modes, inner), qsg, x_dst)

    def slot_kv(self, keys: torch.Tensor, values: torch.Tensor, mask: torch.Tensor) -> "SlotKV":
        """``keys``/``values [N,M,H·hd]`` in every dst's edge slots (zeros where ``mask [N,M]`` is
        False; see ``dense_slots``) in the layout ``attend_dense`` multiplies with."""
        h, hd = self.heads, self.head_dim
        nodes, slots = mask.shape
        keys_t = keys.reshape(nodes, slots, h, hd).permute(0, 2, 3, 1).reshape(nodes * h, hd, slots)
        values = values.reshape(nodes, slots, h, hd).transpose(1, 2).reshape(nodes * h, slots, hd)
        # −inf on padding; a dst without edges keeps 0 on its (zero-valued) slots: agg = 0
        bias = torch.zeros(mask.shape, dtype=keys.dtype, device=keys.device).masked_fill_(
            ~mask & mask.any(dim=1, keepdim=True), -torch.inf)
        return SlotKV(keys_t, values, bias[:, None, None].expand(-1, h, 1, -1).reshape(nodes * h, 1, slots))

    def attend_dense(self, kv: "SlotKV", x_dst: torch.Tensor, *, modes: int = 1,
                     qsg: torch.Tensor | None = None, few_slots: bool = False) -> torch.Tensor:
        """``attend`` with every dst's edges padded into slots (``kv`` from ``slot_kv``). Batched
        products instead of per-edge gathers and scatters: the fast path for the K mode queries
        of each agent. ``few_slots``: the caller expects about 16 slots or fewer (a speed choice
        fixed per call site, so a traced graph takes the same path on every scene)."""
        h, hd = self.heads, self.head_dim
        inner = h * hd
        nodes = x_dst.shape[0] // modes
        if qsg is None:
            qsg = F.linear(_ln(self.ln_dst, x_dst), *self._qsg_weights())
        q = qsg[:, :inner].reshape(nodes, modes, h, hd).transpose(1, 2).reshape(nodes * h, modes, hd)
        logits = torch.baddbmm(kv.bias, q, kv.keys_t, alpha=1 / math.sqrt(hd))
        attn = _softmax_few(logits) if few_slots else torch.softmax(logits, dim=-1)
        if self.training:
            attn = self.drop(attn)
        agg = torch.bmm(attn, kv.values).view(nodes, h, modes, hd)
        return self._update(agg.transpose(1, 2).reshape(nodes * modes, inner), qsg, x_dst)

    def _qsg_weights(self) -> tuple[torch.Tensor, torch.Tensor]:
        inner = self.heads * self.head_dim
        return _derived(self, "qsg", (self.to_q.weight, self.to_s.weight, self.to_g.weight, self.to_q.bias,
                                      self.to_s.bias, self.to_g.bias), lambda: (
            torch.cat([self.to_q.weight, self.to_s.weight, self.to_g.weight[:, inner:]]),
            torch.cat([self.to_q.bias, self.to_s.bias, self.to_g.bias])))

    def _update(self, agg: torch.Tensor, qsg: torch.Tensor, x_dst: torch.Tensor) -> torch.Tensor:
        """Gated update, post-LN residual and FFN from the aggregate ``agg [Nd·K,H·hd]``."""
        inner = self.heads * self.head_dim
        g = torch.sigmoid(torch.addmm(qsg[:, 2 * inner:], agg, self.to_g.weight[:, :inner].T))
        out = torch.lerp(agg, qsg[:, inner:2 * inner], g)
        out = F.linear(out, self.to_out.weight, self.to_out.bias)
        if self.training:
            out = self.drop(out)
        x = x_dst + _ln(self.ln_post, out)
        # the layers __init__ put in self.ff (a Sequential, for the checkpoint's parameter names)
        ln1, lin1 = cast(nn.LayerNorm, self.ff[0]), cast(nn.Linear, self.ff[1])
        lin2, ln2 = cast(nn.Linear, self.ff[4]), cast(nn.LayerNorm, self.ff[5])
        y = torch.relu_(F.linear(_ln(ln1, x), lin1.weight, lin1.bias))
        if self.training:
            y = self.ff[3](y)
        return x + _ln(ln2, F.linear(y, lin2.weight, lin2.bias))


@dataclass(frozen=True, eq=False)
class SlotKV:
    """Keys and values of N dst nodes' edge slots for ``AttentionLayer.attend_dense``:
    ``keys_t [N·H,hd,M]``, ``values [N·H,M,hd]``, additive logit ``bias [N·H,1,M]``."""

    keys_t: torch.Tensor
    values: torch.Tensor
    bias: torch.Tensor


def dense_slots(dst: torch.Tensor, nodes: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Slot of every edge among its dst's edges: ``(slot [E], mask [nodes,M])``, M = the largest in-degree,
    at least 1 (no edges at all: one empty slot per dst, which gives agg = 0 like any dst without edges)."""
    count = torch.bincount(dst, minlength=nodes)
    order = torch.argsort(dst, stable=True)
    start = torch.cumsum(count, 0) - count
    slot = torch.empty_like(dst)
    slot[order] = torch.arange(len(dst), device=dst.device) - start[dst[order]]
    width = max(int(count.max()), 1) if nodes and len(dst) else 1
    mask = torch.arange(width, device=dst.device)[None] < count[:, None]
    return slot, mask


def to_slots(x: torch.Tensor, dst: torch.Tensor, slot: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-edge rows ``x [E,C]`` into their slots ``[N,M,C]`` (zeros where no edge)."""
    out = x.new_zeros((*mask.shape, x.shape[-1]))
    out[dst, slot] = x
    return out


def _softmax_few(logits: torch.Tensor) -> torch.Tensor:
    """Softmax over the last axis (at least one entry, not all −inf), spelled out: torch.softmax's CPU
    kernel is 2-4x slower than these four ops on rows of 6-16 (and faster on rows of 50 and more)."""
    ex = (logits - logits.amax(dim=-1, keepdim=True)).exp_()
    return ex / ex.sum(dim=-1, keepdim=True)


def _ln(ln: nn.LayerNorm, x: torch.Tensor) -> torch.Tensor:
    # torch.layer_norm, not F.layer_norm: the same kernel without F's per-call Python checks
    # (a cuDNN flag lookup), which cost more than the kernel on these small rows
    return torch.layer_norm(x, ln.normalized_shape, ln.weight, ln.bias, ln.eps, False)


def mlp(seq: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """``seq`` = Linear–LayerNorm–ReLU–Linear applied to ``x`` without the module calls."""
    lin1, ln, lin2 = cast(nn.Linear, seq[0]), cast(nn.LayerNorm, seq[1]), cast(nn.Linear, seq[3])
    return F.linear(torch.relu_(_ln(ln, F.linear(x, lin1.weight, lin1.bias))), lin2.weight, lin2.bias)


def _derived(module: nn.Module, name: str, params: tuple[torch.Tensor, ...], build):
    """``build()`` (tensors derived from ``params``, e.g. fused weights), cached on ``module`` while
    gradients are off; the cache is keyed by the parameters' storage and version counters, so an
    optimiser step or ``load_state_dict`` invalidates it. With gradients on it is rebuilt every call."""
    if torch.is_grad_enabled():
        return build()
    key = tuple((p.data_ptr(), p._version) for p in params)
    hit = module.__dict__.get("_derived_" + name)
    if hit is None or hit[0] != key:
        hit = module.__dict__["_derived_" + name] = (key, build())
    return hit[1]
