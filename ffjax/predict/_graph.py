"""Radius / temporal graphs over a batch of scenes and their raw edge encodings.

A batch holds A agents with T history states each (flattened state id a·T+t),
L map polygons and Q map points; ``agent_batch``/``pl_batch`` give the scene of
every agent/polygon so no edge crosses scenes. Radius masks are exact (no
neighbour cap), which keeps the model SE(2)- and permutation-invariant.
"""
from __future__ import annotations

import torch

from ._config import QCNetConfig
from ._layers import relative_pose

__all__ = ["build_graph", "build_map_graph", "decoder_read_from"]


def _same_scene(batch_src: torch.Tensor, batch_dst: torch.Tensor, *, exclude_self: bool) -> torch.Tensor:
    """``[Ns,Nd]`` whether src and dst lie in the same scene (and, with ``exclude_self``, differ)."""
    same = batch_src[:, None] == batch_dst[None, :]
    if exclude_self:
        same &= ~torch.eye(batch_src.shape[0], dtype=torch.bool, device=same.device)
    return same


def _temporal(b: dict, cfg: QCNetConfig, valid: torch.Tensor, from_step: int) -> tuple[torch.Tensor, torch.Tensor]:
    a, t = valid.shape
    s_idx, t_idx = torch.meshgrid(torch.arange(t, device=valid.device), torch.arange(t, device=valid.device),
                                  indexing="ij")
    keep = (t_idx > s_idx) & (t_idx - s_idx <= cfg.time_span) & (t_idx >= from_step)
    s_idx, t_idx = s_idx[keep], t_idx[keep]
    agent = torch.arange(a, device=valid.device)[:, None].expand(-1, s_idx.shape[0])
    ok = valid[:, s_idx] & valid[:, t_idx]
    src = (agent * t + s_idx)[ok]
    dst = (agent * t + t_idx)[ok]
    pos, head = b["pos"].reshape(-1, 2), b["head"].reshape(-1)
    r = torch.cat([relative_pose(pos[src], head[src], pos[dst], head[dst]),
                   ((src % t) - (dst % t)).to(pos.dtype)[:, None]], dim=-1)
    return torch.stack([src, dst]), r


def _map_graph(b: dict, cfg: QCNetConfig) -> dict:
    pl_pos, pl_head = b["pl_pos"], b["pl_head"]
    pt_pl = b["pt_pl"]
    e_pt2pl = torch.stack([torch.arange(len(pt_pl), device=pt_pl.device), pt_pl])
    r_pt2pl = relative_pose(b["pt_pos"], b["pt_head"], pl_pos[pt_pl], pl_head[pt_pl])
    n = len(pl_pos)
    kind = torch.full((n, n), -1, dtype=torch.long, device=pl_pos.device)
    near = (b["pl_batch"][:, None] == b["pl_batch"][None]) & (torch.cdist(pl_pos, pl_pos) <= cfg.r_pl2pl)
    near &= ~torch.eye(n, dtype=torch.bool, device=pl_pos.device)
    kind[near] = 0
    if b["pl_edges"].shape[1]:
        src, dst = b["pl_edges"]
        kind[src, dst] = torch.maximum(kind[src, dst], b["pl_edge_type"])
    e_pl2pl = (kind >= 0).nonzero().T
    r_pl2pl = relative_pose(pl_pos[e_pl2pl[0]], pl_head[e_pl2pl[0]], pl_pos[e_pl2pl[1]], pl_head[e_pl2pl[1]])
    return {"pt2pl": (e_pt2pl, r_pt2pl), "pl2pl": (e_pl2pl, r_pl2pl), "pl2pl_type": kind[e_pl2pl[0], e_pl2pl[1]]}


def _agent_graph(b: dict, cfg: QCNetConfig, valid: torch.Tensor, from_step: int) -> dict:
    # dense masks over (src, dst[, step]), read in row-major order: edges sorted by src, dst, step
    pos, head = b["pos"], b["head"]
    a, t = valid.shape
    out = {"t": _temporal(b, cfg, valid, from_step)}
    valid_dst = valid & (torch.arange(t, device=valid.device) >= from_step)
    same = _same_scene(b["pl_batch"], b["agent_batch"], exclude_self=False)
    d = torch.linalg.vector_norm(b["pl_pos"][:, None, None] - pos[None], dim=-1)  # [L,A,T]
    l, i, step = ((d <= cfg.r_pl2a) & valid_dst[None] & same[:, :, None]).nonzero().T
    out["pl2a"] = (torch.stack([l, i * t + step]),
                   relative_pose(b["pl_pos"][l], b["pl_head"][l], pos[i, step], head[i, step]))
    same = _same_scene(b["agent_batch"], b["agent_batch"], exclude_self=True)
    d = torch.linalg.vector_norm(pos[:, None] - pos[None], dim=-1)  # [A(src),A(dst),T]
    j, i, step = ((d <= cfg.r_a2a) & valid[:, None] & valid_dst[None] & same[:, :, None]).nonzero().T
    out["a2a"] = (torch.stack([j * t + step, i * t + step]),
                  relative_pose(pos[j, step], head[j, step], pos[i, step], head[i, step]))
    return out


def _decoder_graph(b: dict, cfg: QCNetConfig, valid: torch.Tensor) -> dict:
    pos, head = b["pos"], b["head"]
    a, t = valid.shape
    now_ok = b["valid"][:, -1]
    p0, h0 = pos[:, -1], head[:, -1]
    steps = torch.arange(max(t - cfg.t2m_steps, 0), t, device=valid.device)
    ok = valid[:, steps] & now_ok[:, None]
    i, k = ok.nonzero().T
    s = steps[k]
    r_t2m = torch.cat([relative_pose(pos[i, s], head[i, s], p0[i], h0[i]), (s - (t - 1)).to(pos.dtype)[:, None]], -1)
    out = {"t2m": (torch.stack([i * t + s, i]), r_t2m)}
    same = _same_scene(b["pl_batch"], b["agent_batch"], exclude_self=False)
    d = torch.linalg.vector_norm(b["pl_pos"][:, None] - p0[None], dim=-1)  # [L,A]
    l, i = ((d <= cfg.r_pl2m) & now_ok[None] & same).nonzero().T
    out["pl2m"] = (torch.stack([l, i]), relative_pose(b["pl_pos"][l], b["pl_head"][l], p0[i], h0[i]))
    same = _same_scene(b["agent_batch"], b["agent_batch"], exclude_self=True)
    d = torch.linalg.vector_norm(p0[:, None] - p0[None], dim=-1)  # [A(src),A(dst)]
    j, i = ((d <= cfg.r_a2m) & valid[:, -1][:, None] & now_ok[None] & same).nonzero().T
    out["a2m"] = (torch.stack([j * t + t - 1, i]), relative_pose(p0[j], h0[j], p0[i], h0[i]))
    return out


def state_valid(valid: torch.Tensor) -> torch.Tensor:
    """vector_repr validity ``[A,T]``: a state counts when it and its predecessor were observed."""
    out = valid.clone()
    out[:, 0] = False
    out[:, 1:] &= valid[:, :-1]
    return out


@torch.no_grad()
def build_map_graph(b: dict, cfg: QCNetConfig) -> dict:
    """The map's edge sets alone (pt2pl, pl2pl, pl2pl_type): they depend on the polygons only."""
    return _map_graph(b, cfg)


def decoder_read_from(cfg: QCNetConfig, steps: int) -> int:
    """The first of ``steps`` history steps whose agent-encoder state can reach the decoder's outputs.

    The decoder reads the states of the last ``t2m_steps`` steps (t2m; a2m reads the last one); each
    agent layer's temporal attention reaches back ``time_span`` steps and its map and agent attention
    stay within one step. So the encoder's edges into earlier states change nothing the decoder reads.
    """
    return max(steps - cfg.t2m_steps - (cfg.agent_layers - 1) * cfg.time_span, 0)


@torch.no_grad()
def build_graph(b: dict, cfg: QCNetConfig, *, with_map: bool = True, decoder_states_only: bool = False) -> dict:
    """All edge sets: name → (``edges [2,E]`` int64, raw ``r [E,3|4]``), plus ``state_valid [A,T]``.

    ``with_map=False`` leaves out the map's own edges (for a caller with a cached map encoding).
    ``decoder_states_only``: the agent encoder's edges (t, pl2a, a2a) only into states from
    ``decoder_read_from`` on: the decoder's outputs are the same (the edges left out lead to
    states it never reads), the earlier encoder states are not (inference only).
    """
    valid = state_valid(b["valid"])
    g = {"state_valid": valid}
    if with_map:
        g.update(_map_graph(b, cfg))
    g.update(_agent_graph(b, cfg, valid, decoder_read_from(cfg, valid.shape[1]) if decoder_states_only else 0))
    g.update(_decoder_graph(b, cfg, valid))
    return g
