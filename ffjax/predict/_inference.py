"""The predictor's hot path: QCNet's agent encoder and decoder as one traced TorchScript graph.

Eager PyTorch spends a good part of a 16-agent call on Python dispatch of a few
thousand small ops; the traced graph runs the same ATen ops without it (same
numbers: it records exactly the eager ops). What holds a data-dependent size is
computed outside the trace and passed in as tensors: the edge sets, their raw
encodings and the decoder's edge slots. Every size inside is read from an
input's shape, so one trace serves every scene (tests trace on one scene and
check it on others, with and without map, agents and edges). Only the outputs
the predictor reads are computed: ``loc_refine [A,K,F,2]`` and ``pi [A,K]``.
"""
from __future__ import annotations

import warnings

import torch
from torch import nn

from ._graph import build_graph
from ._model import QCNet

__all__ = ["InferenceForward", "EDGE_SETS"]

# the edge sets the traced graph takes, in order (each as edges [2,E] and raw encodings r [E,·])
EDGE_SETS = ("t", "pl2a", "a2a", "t2m", "pl2m", "a2m")


class _GraphForward(nn.Module):
    """``QCNet`` from its built graph to (``loc_refine``, ``pi``) over flat tensor inputs (traceable)."""

    def __init__(self, model: QCNet):
        super().__init__()
        self.model = model

    def forward(self, pos: torch.Tensor, head: torch.Tensor, vel: torch.Tensor, state_valid: torch.Tensor,
                x_pl: torch.Tensor, *graph: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        n = len(EDGE_SETS)
        g: dict = {"state_valid": state_valid}
        g.update({name: (graph[2 * i], graph[2 * i + 1]) for i, name in enumerate(EDGE_SETS)})
        slots = [(graph[2 * n + 2 * j], graph[2 * n + 2 * j + 1]) for j in range(3)]
        x_a = self.model.encode_agents({"pos": pos, "head": head, "vel": vel}, g, x_pl)
        speed = torch.linalg.vector_norm(vel[:, -1], dim=-1)
        out = self.model.decode(g, x_a, x_pl, pos.shape[0], speed, slots=slots, scales=False)
        return out["loc_refine"], out["pi"]


def _inputs(model: QCNet, b: dict, g: dict, x_pl: torch.Tensor) -> tuple[torch.Tensor, ...]:
    graph = [t for name in EDGE_SETS for t in g[name]]
    graph += [t for pair in model.mode_slots(g, b["pos"].shape[0]) for t in pair]
    return (b["pos"], b["head"], b["vel"], g["state_valid"], x_pl, *graph)


class InferenceForward:
    """Local-frame ``(loc_refine [A,K,F,2], pi [A,K])`` of a batch with a given map encoding.

    ``traced=True`` traces the model on the first call (well under a second) and
    reuses that graph; the trace holds the weights as they were, so it is redone
    when any parameter changes (an optimiser step, ``load_state_dict``).
    ``traced=False`` runs the same computation eagerly.
    """

    def __init__(self, model: QCNet, *, traced: bool = True):
        self.model, self.traced = model, traced
        self._graph: torch.jit.ScriptModule | None = None
        self._graph_key: tuple | None = None
        self._params: list[torch.Tensor] = []

    def _weights_key(self) -> tuple:
        """Storage and version of every parameter (``load_state_dict`` and optimiser steps bump the
        versions; ``model.to`` swaps the storage). The parameter list is re-read on a miss only."""
        key = tuple((p.data_ptr(), p._version) for p in self._params)
        if key != self._graph_key:
            self._params = list(self.model.parameters())
            key = tuple((p.data_ptr(), p._version) for p in self._params)
        return key

    def __call__(self, b: dict, x_pl: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``b``: a ``collate`` batch; ``x_pl [L,D]``: its polygons' encoding (``QCNet.map_encoding``)."""
        if self.model.training:
            raise RuntimeError("InferenceForward needs the model in eval mode (dropout off)")
        g = build_graph(b, self.model.cfg, with_map=False, decoder_states_only=True)
        args = _inputs(self.model, b, g, x_pl)
        if not self.traced:
            return _GraphForward(self.model)(*args)
        key = self._weights_key()
        if self._graph is None or self._graph_key != key:
            with warnings.catch_warnings():
                # the tracer warns about sizes read from shapes: here they are meant to stay dynamic;
                # freeze (weights as constants: fewer attribute reads per op) warns of its deprecation
                warnings.simplefilter("ignore", torch.jit.TracerWarning)
                warnings.simplefilter("ignore", DeprecationWarning)
                traced = torch.jit.trace(_GraphForward(self.model).eval(), args, check_trace=False)
                self._graph, self._graph_key = torch.jit.freeze(traced), key
        # plain interpretation: the profiling executor would specialise on the first calls' shapes,
        # which change with every scene, and re-profile on each change (slower than no optimisation)
        with torch.jit.optimized_execution(False):
            return self._graph(*args)
