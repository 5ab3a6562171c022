"""A QCNet-style query-centric trajectory predictor (map encoder, agent encoder, two-stage decoder).

Shapes: A agents, T history states, L polygons, Q points, K modes, F = future steps.
Outputs live in each agent's own frame at now (position and heading of its
last history state); ``_qcnet.py`` maps them back to the scenario frame.
"""
from __future__ import annotations

from typing import cast

import torch
from torch import nn
from torch.nn import functional as F

from ffjax.world import EDGE_TYPES, LINE_MARKINGS

from ._config import QCNetConfig
from ._graph import build_graph, build_map_graph
from ._layers import AttentionLayer, FourierEmbedding, SlotKV, angle_between, dense_slots, mlp, to_slots

__all__ = ["QCNet"]

NUM_POINT_TYPES = len(LINE_MARKINGS) + 1  # boundary markings + centre line
# per mode context (t2m, pl2m, a2m): a few slots per agent (t2m_steps states; the other agents in range)
# or many (the map's polygons in range); picks the softmax kernel (``AttentionLayer.attend_dense``)
FEW_SLOTS = (True, False, True)


def _mlp(hidden: int, out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(hidden, hidden), nn.LayerNorm(hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out))


def _attention(cfg: QCNetConfig, *, bipartite: bool, has_r: bool) -> AttentionLayer:
    return AttentionLayer(cfg.hidden, cfg.heads, cfg.head_dim, cfg.dropout, bipartite=bipartite, has_r=has_r)


def _rows(layers: nn.ModuleList) -> list[list[AttentionLayer]]:
    """``layers`` (ModuleLists of AttentionLayer, nested so the checkpoint's parameter names stay
    as they are) as typed rows: a ModuleList's items are plain ``nn.Module`` to the type checker."""
    return [[cast(AttentionLayer, att) for att in cast(nn.ModuleList, row)] for row in layers]


def _init(module: nn.Module) -> None:
    if isinstance(module, nn.Linear):
        nn.init.xavier_uniform_(module.weight)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.Embedding):
        nn.init.normal_(module.weight, std=0.02)
    elif isinstance(module, nn.GRU):
        for name, p in module.named_parameters():
            if "weight_hh" in name:
                for chunk in p.data.chunk(3, 0):
                    nn.init.orthogonal_(chunk)
            elif "weight_ih" in name:
                nn.init.xavier_uniform_(p)
            else:
                nn.init.zeros_(p)


class _Stack(nn.Module):
    """``layers`` × (t2m → pl2m → a2m) then m2m, over the K·A mode queries."""

    def __init__(self, cfg: QCNetConfig):
        super().__init__()
        self.ctx = nn.ModuleList(nn.ModuleList(_attention(cfg, bipartite=True, has_r=True) for _ in range(3))
                                 for _ in range(cfg.dec_layers))
        self.m2m = _attention(cfg, bipartite=False, has_r=False)

    def context(self, ctx: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]],
                slots: list[tuple[torch.Tensor, torch.Tensor]]) -> list[list[SlotKV]]:
        """Per layer and context (x_src, r, edges): keys and values in each agent's edge slots
        (``slots``: ``dense_slots`` of every context's dst). They do not depend on the queries, so
        the recurrent proposal computes them once for all its iterations."""
        return [[att.slot_kv(to_slots(k, edges[1], slot, mask), to_slots(v, edges[1], slot, mask), mask)
                 for att, (x_src, r, edges), (slot, mask) in zip(layer, ctx, slots)
                 for k, v in [att.keys_values(x_src, r, edges[0])]]
                for layer in _rows(self.ctx)]

    def forward(self, m: torch.Tensor, kv: list[list[SlotKV]], modes: int) -> torch.Tensor:
        """``m [A·K,D]`` mode queries, ``kv`` from ``context`` → updated queries."""
        for layer, layer_kv in zip(_rows(self.ctx), kv):
            for att, slot_kv, few in zip(layer, layer_kv, FEW_SLOTS):
                m = att.attend_dense(slot_kv, m, modes=modes, few_slots=few)
        # m2m: all K×K pairs of one agent's queries: one node per agent, K queries, its K modes as slots
        return self.m2m.self_attend_dense(m, modes=modes)


class QCNet(nn.Module):
    """Query-centric encoder–decoder with K Laplace modes (see ``../shared/reference/qcnet_spec.md``)."""

    def __init__(self, cfg: QCNetConfig):
        super().__init__()
        self.cfg = cfg
        d, nb = cfg.hidden, cfg.bands
        # map encoder
        self.pt_type, self.pt_side = nn.Embedding(NUM_POINT_TYPES, d), nn.Embedding(3, d)
        self.pl_inter, self.pl2pl_type = nn.Embedding(2, d), nn.Embedding(len(EDGE_TYPES), d)
        self.pt_emb, self.pl_emb = FourierEmbedding(1, d, nb), FourierEmbedding(0, d, nb)
        self.r_pt2pl, self.r_pl2pl = FourierEmbedding(3, d, nb), FourierEmbedding(3, d, nb)
        self.map_layers = nn.ModuleList(nn.ModuleList([_attention(cfg, bipartite=True, has_r=True),
                                                       _attention(cfg, bipartite=False, has_r=True)])
                                        for _ in range(cfg.map_layers))
        # agent encoder
        self.x_a_emb, self.r_t = FourierEmbedding(4, d, nb), FourierEmbedding(4, d, nb)
        self.r_pl2a, self.r_a2a = FourierEmbedding(3, d, nb), FourierEmbedding(3, d, nb)
        self.agent_layers = nn.ModuleList(
            nn.ModuleList([_attention(cfg, bipartite=False, has_r=True),
                           _attention(cfg, bipartite=True, has_r=True),
                           _attention(cfg, bipartite=False, has_r=True)]) for _ in range(cfg.agent_layers))
        # decoder
        self.modes = nn.Embedding(cfg.num_modes, d)
        self.r_t2m, self.r_pl2m, self.r_a2m = (FourierEmbedding(4, d, nb), FourierEmbedding(3, d, nb),
                                               FourierEmbedding(3, d, nb))
        self.propose, self.refine = _Stack(cfg), _Stack(cfg)
        chunk = cfg.future_steps // cfg.num_recurrent * 2
        self.loc_prop, self.scale_prop = _mlp(d, chunk), _mlp(d, chunk)
        self.y_emb = FourierEmbedding(2, d, nb)
        self.gru = nn.GRU(d, d, num_layers=1, batch_first=True)
        self.h0 = nn.Parameter(torch.zeros(1, 1, d))
        self.loc_ref, self.scale_ref = _mlp(d, cfg.future_steps * 2), _mlp(d, cfg.future_steps * 2)
        self.pi = _mlp(d, 1)
        self.apply(_init)

    def encode_map(self, b: dict, g: dict) -> torch.Tensor:
        """``x_pl [L,D]``."""
        x_pt = self.pt_emb(b["pt_mag"][:, None], [self.pt_type(b["pt_type"]), self.pt_side(b["pt_side"])])
        x_pl = self.pl_emb(None, [self.pl_inter(b["pl_inter"])])
        e1, r1 = g["pt2pl"]
        e2, r2 = g["pl2pl"]
        r1, r2 = self.r_pt2pl(r1), self.r_pl2pl(r2, [self.pl2pl_type(g["pl2pl_type"])])
        for pt2pl, pl2pl in _rows(self.map_layers):
            x_pl = pt2pl(x_pt, x_pl, r1, e1)
            x_pl = pl2pl(x_pl, x_pl, r2, e2)
        return x_pl

    def encode_agents(self, b: dict, g: dict, x_pl: torch.Tensor) -> torch.Tensor:
        """``x_a [A·T,D]``, one embedding per history state in its own frame."""
        pos, head = b["pos"], b["head"]
        motion = torch.cat([torch.zeros_like(pos[:, :1]), pos[:, 1:] - pos[:, :-1]], dim=1).reshape(-1, 2)
        h, vel = head.reshape(-1), b["vel"].reshape(-1, 2)
        feat = torch.stack([torch.linalg.vector_norm(motion, dim=-1), angle_between(h, motion),
                            torch.linalg.vector_norm(vel, dim=-1), angle_between(h, vel)], dim=-1)
        feat = torch.where(g["state_valid"].reshape(-1, 1), feat, torch.zeros_like(feat))
        x_a = self.x_a_emb(feat)
        (et, rt), (epl, rpl), (ea, ra) = g["t"], g["pl2a"], g["a2a"]
        rt, rpl, ra = self.r_t(rt), self.r_pl2a(rpl), self.r_a2a(ra)
        for t_att, pl_att, a_att in _rows(self.agent_layers):
            x_a = t_att(x_a, x_a, rt, et)
            x_a = pl_att(x_pl, x_a, rpl, epl)
            x_a = a_att(x_a, x_a, ra, ea)
        return x_a

    def _mode_context(self, g: dict, x_a: torch.Tensor, x_pl: torch.Tensor) -> list:
        """(x_src, embedded r, edges) of t2m, pl2m, a2m."""
        return [(x_a, self.r_t2m(g["t2m"][1]), g["t2m"][0]), (x_pl, self.r_pl2m(g["pl2m"][1]), g["pl2m"][0]),
               (x_a, self.r_a2m(g["a2m"][1]), g["a2m"][0])]

    def mode_slots(self, g: dict, num_agents: int) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """``dense_slots`` of the t2m, pl2m, a2m edges (the decoder's inputs that hold a data-dependent
        width; a traced decoder takes them as inputs)."""
        return [dense_slots(g[name][0][1], num_agents) for name in ("t2m", "pl2m", "a2m")]

    def decode(self, g: dict, x_a: torch.Tensor, x_pl: torch.Tensor, num_agents: int,
               speed: torch.Tensor | None = None, *, slots: list | None = None, scales: bool = True) -> dict:
        """Proposal (recurrent, anchor-free) then refinement (anchor-based); all ``[A,K,F,2]`` + ``pi [A,K]``.

        With ``cfg.cv_prior`` the proposal is offset by the constant-velocity path (``speed [A]`` m/s
        along the agent's heading), so the network only learns deviations from it. ``slots``: the
        ``mode_slots`` of ``g`` (None: computed here). ``scales=False`` leaves out the scale heads
        (inference reads locations and ``pi`` only): then only ``loc_propose``, ``loc_refine``, ``pi``.
        """
        cfg, a = self.cfg, num_agents
        k, f = cfg.num_modes, cfg.future_steps
        ctx = self._mode_context(g, x_a, x_pl)
        m = self.modes.weight.repeat(a, 1)
        locs, scale_chunks = [], []
        if slots is None:
            slots = self.mode_slots(g, a)  # the same edges for both stacks
        kv = self.propose.context(ctx, slots)
        for _ in range(cfg.num_recurrent):
            m = self.propose(m, kv, k)
            locs.append(mlp(self.loc_prop, m))
            if scales:
                scale_chunks.append(mlp(self.scale_prop, m))
        loc_p = torch.cumsum(torch.cat(locs, -1).view(a, k, f, 2), dim=2)
        if cfg.cv_prior and speed is not None:
            t = cfg.step_dt * torch.arange(1, f + 1, device=speed.device, dtype=speed.dtype)
            along = speed[:, None, None] * t[None, None, :]
            loc_p = loc_p + torch.stack([along, torch.zeros_like(along)], dim=-1)
        anchor = loc_p.detach()
        coarse = anchor[:, :, cfg.anchor_stride - 1::cfg.anchor_stride]
        y = self.y_emb(coarse.reshape(-1, 2)).view(a * k, coarse.shape[2], -1)
        _, hn = self.gru(y, self.h0.expand(1, a * k, -1).contiguous())
        m = self.refine(hn[-1], self.refine.context(ctx, slots), k)
        out = {"loc_propose": loc_p, "loc_refine": mlp(self.loc_ref, m).view(a, k, f, 2) + anchor,
               "pi": mlp(self.pi, m).view(a, k)}
        if scales:
            out["scale_propose"] = torch.cumsum(F.elu(torch.cat(scale_chunks, -1).view(a, k, f, 2)) + 1.0,
                                                dim=2) + 0.1
            out["scale_refine"] = F.elu(mlp(self.scale_ref, m).view(a, k, f, 2)) + 1.1
        return out

    def forward(self, b: dict, x_pl: torch.Tensor | None = None) -> dict:
        """Batch dict (see ``_features.collate``) → local-frame outputs of every agent.

        ``x_pl [L,D]``: the batch's map encoding from an earlier ``encode_map`` of the same
        polygons (the map is static, so a caller may cache it); None encodes it here.
        """
        g = build_graph(b, self.cfg, with_map=x_pl is None)
        if x_pl is None:
            x_pl = self.encode_map(b, g)
        x_a = self.encode_agents(b, g, x_pl)
        speed = torch.linalg.vector_norm(b["vel"][:, -1], dim=-1)
        return self.decode(g, x_a, x_pl, b["pos"].shape[0], speed)

    def map_encoding(self, b: dict) -> torch.Tensor:
        """``x_pl [L,D]`` of the batch's polygons alone (what ``forward`` accepts as ``x_pl``)."""
        return self.encode_map(b, build_map_graph(b, self.cfg))
