"""The traced inference graph computes what the eager model computes, on every scene shape.

One trace serves every scene only if no size got baked in while tracing, so the traced graphs (edge
sets; encoder and decoder) are traced on one scene (a small one, a map-less one, a large one) and run
on all the others, and compared with the same computation run eagerly; and the inference graph
(without the encoder edges the decoder cannot see) is compared with the full ``QCNet.forward`` (the
training path).
"""
from __future__ import annotations

import numpy as np
import pytest
import torch
from test_qcnet_reference import reference_scenes

from ffjax.predict import QCNetPredictor, collate, model_history, scene_sample
from ffjax.predict._graph import build_graph, decoder_read_from
from ffjax.world import ObstacleHistory

EXACT = 1e-6  # m in the local frame: the same ATen ops in the same order
CLOSE = 2e-5  # m: float32 rounding of ~60 m offsets summed in another order (the issue allows 1e-4)


def _batches(scenarios_dir, predictor):
    """(name, batch, x_pl) of the fixture scenes plus a lone agent (no a2a/a2m edges) with a map."""
    cfg = predictor.model.cfg
    scenes = list(reference_scenes(scenarios_dir))
    name, hist, mf = scenes[1]
    lone = ObstacleHistory(hist.ids[:1], hist.t, hist.xy[:1], hist.yaw[:1], hist.v[:1], hist.valid[:1],
                           hist.length[:1], hist.width[:1])
    out = []
    for key, h, m in scenes + [("lone", lone, mf)]:
        h = model_history(h, cfg)
        rows = np.flatnonzero(h.valid[:, -1])
        h = ObstacleHistory(h.ids[rows], h.t, h.xy[rows], h.yaw[rows], h.v[rows], h.valid[rows], h.length[rows],
                            h.width[rows])
        batch = collate([scene_sample(h, m, cfg)])
        with torch.inference_mode():
            out.append((key, batch, predictor.model.map_encoding(batch)))
    return out


@pytest.fixture(scope="module")
def predictor():
    return QCNetPredictor.from_checkpoint()


@pytest.mark.parametrize("trace_on", ["scene4", "scene3", "scene0"])  # 3 agents; no map; 16 agents
def test_one_trace_serves_every_scene_like_the_eager_path(scenarios_dir, predictor, trace_on):
    batches = _batches(scenarios_dir, predictor)
    forward = QCNetPredictor.from_checkpoint()._forward
    eager = QCNetPredictor.from_checkpoint(traced=False)._forward
    first = next(b for b in batches if b[0] == trace_on)
    with torch.inference_mode():
        forward(first[1], first[2])
        traced_graph, traced_edges = forward._graph, forward._edges
        assert traced_graph is not None and traced_edges is not None
        for key, batch, x_pl in batches:
            loc, pi = forward(batch, x_pl)
            assert forward._graph is traced_graph and forward._edges is traced_edges, \
                "the trace was redone for another scene shape"
            ref_loc, ref_pi = eager(batch, x_pl)
            assert loc.shape == ref_loc.shape == (len(batch["pos"]), 6, 60, 2), key
            assert (loc - ref_loc).abs().max().item() <= EXACT, key
            assert (pi - ref_pi).abs().max().item() <= EXACT, key


def test_the_inference_graph_predicts_what_the_full_model_predicts(scenarios_dir, predictor):
    """Edges into encoder states the decoder never reads are left out (``decoder_states_only``): the
    outputs stay those of ``QCNet.forward`` (the training path, full graph, scale heads) up to rounding."""
    with torch.inference_mode():
        for key, batch, x_pl in _batches(scenarios_dir, predictor):
            loc, pi = predictor._forward(batch, x_pl)
            ref = predictor.model(batch, x_pl)
            assert (loc - ref["loc_refine"]).abs().max().item() <= CLOSE, key
            assert (pi - ref["pi"]).abs().max().item() <= CLOSE, key


def test_decoder_states_only_leaves_out_exactly_the_edges_into_unread_states(scenarios_dir, predictor):
    cfg = predictor.model.cfg
    t = cfg.hist_steps
    first = decoder_read_from(cfg, t)
    assert 0 < first < t - 1                              # the shipped config prunes something
    for key, batch, _ in _batches(scenarios_dir, predictor):
        full, pruned = build_graph(batch, cfg), build_graph(batch, cfg, decoder_states_only=True)
        for name in ("t", "pl2a", "a2a"):
            (edges, r), (edges_p, r_p) = full[name], pruned[name]
            keep = edges[1] % t >= first
            assert torch.equal(edges_p, edges[:, keep]), (key, name)
            # the same formulas on fewer elements: vectorised and scalar tails of atan2/cos may differ by an ulp
            torch.testing.assert_close(r_p, r[keep], rtol=1e-6, atol=1e-6, msg=f"{key} {name}")
        for name in ("t2m", "pl2m", "a2m"):
            assert all(torch.equal(x, y) for x, y in zip(full[name], pruned[name])), (key, name)
            if name == "t2m" and full[name][0].shape[1]:     # the decoder reads no state before `first`
                assert int((full[name][0][0] % t).min()) >= first, key


def test_lone_agent_and_no_map_give_finite_outputs(scenarios_dir, predictor):
    with torch.inference_mode():
        for key, batch, x_pl in _batches(scenarios_dir, predictor):
            loc, pi = predictor._forward(batch, x_pl)
            assert torch.isfinite(loc).all() and torch.isfinite(pi).all(), key


def test_changed_weights_are_traced_anew(scenarios_dir):
    """An in-place weight change (an optimiser step, ``load_state_dict``) must not run on stale constants."""
    predictor = QCNetPredictor.from_checkpoint()
    key, batch, x_pl = _batches(scenarios_dir, predictor)[0]
    with torch.inference_mode():
        before, _ = predictor._forward(batch, x_pl)
    with torch.no_grad():
        predictor.model.loc_ref[3].bias.add_(1.0)          # every refined offset moves by 1 m
    with torch.inference_mode():
        after, _ = predictor._forward(batch, x_pl)
        ref = predictor.model(batch, x_pl)["loc_refine"]
    assert (after - ref).abs().max().item() <= CLOSE
    assert (after - before).abs().min().item() > 0.5


def test_eager_and_traced_predictors_agree(scenarios_dir):
    traced, eager = QCNetPredictor.from_checkpoint(), QCNetPredictor.from_checkpoint(traced=False)
    for key, hist, mf in reference_scenes(scenarios_dir):
        a, b = traced.predict(hist, mf, dt=0.2, num_steps=51), eager.predict(hist, mf, dt=0.2, num_steps=51)
        assert np.abs(a.xy - b.xy).max() <= 1e-5, key
        np.testing.assert_allclose(a.prob, b.prob, atol=1e-6, err_msg=key)


def test_training_mode_is_refused(scenarios_dir):
    """Dropout on would make the prediction random; the traced graph is for eval mode only."""
    predictor = QCNetPredictor.from_checkpoint()
    key, hist, mf = next(iter(reference_scenes(scenarios_dir)))
    predictor.model.train()
    with pytest.raises(RuntimeError, match="eval mode"):
        predictor.predict(hist, mf, dt=0.2, num_steps=51)
