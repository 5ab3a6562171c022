"""The predictor's hot path as traced TorchScript graphs: the edge sets, then QCNet's agent encoder
and decoder.

Eager PyTorch spends a good part of a 16-agent call on Python dispatch of a few
thousand small ops; the traced graphs run the same ATen ops without it (same
numbers: they record exactly the eager ops). The one data-dependent size, the
decoder's edge slots (as wide as the largest in-degree), is computed in Python
between the two graphs and passed in as tensors. Every other size inside is read
from an input's shape, so one trace serves every scene (tests trace on one scene
and check it on others, with and without map, agents and edges); only the number
of history steps is baked in (it keys the edge-set trace). The edge sets leave out
the agent encoder's edges into states the decoder cannot reach
(``build_graph(decoder_states_only=True)``), and only the outputs the predictor
reads are computed: ``loc_refine [A,K,F,2]`` and ``pi [A,K]``.
"""
from __future__ import annotations

import warnings

import torch
from torch import nn
from torch.jit._fuser import optimized_execution  # torch.jit re-exports both without listing them
from torch.jit._trace import TracerWarning

from ._graph import build_graph
from ._model import QCNet

__all__ = ["InferenceForward", "EDGE_SETS"]

# the edge sets the traced graph takes, in order (each as edges [2,E] and raw encodings r [E,·])
EDGE_SETS = ("t", "pl2a", "a2a", "t2m", "pl2m", "a2m")
# the batch tensors the edge sets are built from
GRAPH_INPUTS = ("pos", "head", "valid", "pl_pos", "pl_head", "agent_batch", "pl_batch")


class _EdgeSets(nn.Module):
    """``build_graph`` of the inference graph over flat tensor inputs (traceable: its only sizes that
    do not follow the inputs' shapes come from the number of history steps, a part of the trace key)."""

    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg

    def forward(self, *tensors: torch.Tensor) -> tuple[torch.Tensor, ...]:
        g = build_graph(dict(zip(GRAPH_INPUTS, tensors)), self.cfg, with_map=False, decoder_states_only=True)
        return (g["state_valid"], *[t for name in EDGE_SETS for t in g[name]])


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
        self._edges: torch.jit.ScriptModule | None = None
        self._edges_steps = -1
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
        if not self.traced:
            g = build_graph(b, self.model.cfg, with_map=False, decoder_states_only=True)
            return _GraphForward(self.model)(*_inputs(self.model, b, g, x_pl))
        inputs = tuple(b[k] for k in GRAPH_INPUTS)
        if self._edges is None or self._edges_steps != b["valid"].shape[1]:
            self._edges, self._edges_steps = _trace(_EdgeSets(self.model.cfg), inputs), b["valid"].shape[1]
        with optimized_execution(False):
            sets = self._edges(*inputs)
        g = {"state_valid": sets[0], **{name: (sets[1 + 2 * i], sets[2 + 2 * i]) for i, name in enumerate(EDGE_SETS)}}
        args = _inputs(self.model, b, g, x_pl)
        key = self._weights_key()
        if self._graph is None or self._graph_key != key:
            self._graph, self._graph_key = _trace(_GraphForward(self.model), args), key
        # plain interpretation: the profiling executor would specialise on the first calls' shapes,
        # which change with every scene, and re-profile on each change (slower than no optimisation)
        with optimized_execution(False):
            return self._graph(*args)


def _trace(module: nn.Module, args: tuple) -> torch.jit.ScriptModule:
    """``module`` traced on ``args`` and frozen (constants in place of attribute reads)."""
    with warnings.catch_warnings():
        # the tracer warns about sizes read from shapes: here they are meant to stay dynamic;
        # freeze warns of its deprecation
        warnings.simplefilter("ignore", TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        return torch.jit.freeze(torch.jit.trace(module.eval(), args, check_trace=False))
