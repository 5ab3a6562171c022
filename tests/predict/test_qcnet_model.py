"""QCNet-style model contracts: SE(2) invariance, permutation, masking, empty neighbourhoods, overfitting."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from ffjax.predict import QCNet, collate, evaluate_samples, make_optimizer, qcnet_loss, scene_sample
from ffjax.predict._layers import AttentionLayer, FourierEmbedding, segment_softmax
from ffjax.world import ObstacleHistory


def _model(cfg, seed=0):
    torch.manual_seed(seed)
    return QCNet(cfg).double().eval()


def _run(model, hist, mf, cfg):
    b = collate([scene_sample(hist, mf, cfg, dtype=np.float64)])
    with torch.no_grad():
        return {k: v.numpy() for k, v in model(b).items()}


def test_segment_softmax_sums_to_one_and_ignores_empty_segments():
    logits = torch.tensor([[1.0], [2.0], [-1e4], [3.0]])
    index = torch.tensor([0, 0, 2, 2])
    out = segment_softmax(logits, index, 4)  # segments 1 and 3 are empty
    assert torch.isfinite(out).all()
    np.testing.assert_allclose(out[:2].sum().item(), 1.0, rtol=1e-6)
    np.testing.assert_allclose(out[2:].sum().item(), 1.0, rtol=1e-6)


def test_layers_name_a_missing_input():
    with pytest.raises(ValueError, match="in_dim = 2 needs x"):
        FourierEmbedding(2, 8, 4)(None)
    with pytest.raises(ValueError, match="at least one categorical"):
        FourierEmbedding(0, 8, 4)(None, [])
    att = AttentionLayer(8, 2, 4, 0.0, bipartite=True, has_r=True)
    with pytest.raises(ValueError, match="needs edge encodings r"):
        att(torch.zeros(3, 8), torch.zeros(2, 8), None, torch.tensor([[0, 1], [1, 0]]))


@pytest.mark.parametrize("cv_prior", [False, True])
def test_se2_invariance(micro_config, scene_tools, cv_prior):
    cfg = dataclasses.replace(micro_config, cv_prior=cv_prior)
    rng = np.random.default_rng(0)
    hist = scene_tools.random_history(rng, 5, cfg.hist_steps)
    mf = scene_tools.straight_map(3)
    model = _model(cfg)
    ref = _run(model, hist, mf, cfg)
    phi, shift = 2.1, np.array([812.0, -377.0])
    moved = _run(model, scene_tools.transform_history(hist, phi, shift), scene_tools.transform_map(mf, phi, shift), cfg)
    for key in ("loc_propose", "scale_propose", "loc_refine", "scale_refine", "pi"):
        np.testing.assert_allclose(moved[key], ref[key], atol=1e-8, err_msg=key)


def test_agent_permutation_permutes_outputs(micro_config, scene_tools):
    cfg = micro_config
    hist = scene_tools.random_history(np.random.default_rng(1), 6, cfg.hist_steps)
    mf = scene_tools.straight_map(2)
    perm = np.array([3, 0, 5, 1, 4, 2])
    shuffled = ObstacleHistory(hist.ids[perm], hist.t, hist.xy[perm], hist.yaw[perm], hist.v[perm], hist.valid[perm],
                               hist.length[perm], hist.width[perm])
    model = _model(cfg)
    ref, out = _run(model, hist, mf, cfg), _run(model, shuffled, mf, cfg)
    for key in ("loc_refine", "scale_refine", "pi"):
        np.testing.assert_allclose(out[key], ref[key][perm], atol=1e-8, err_msg=key)


def test_map_permutation_changes_nothing(micro_config, scene_tools):
    cfg = micro_config
    hist = scene_tools.random_history(np.random.default_rng(2), 4, cfg.hist_steps)
    mf = scene_tools.straight_map(2)
    perm = np.random.default_rng(3).permutation(mf.num_pieces)
    inv = np.argsort(perm)
    shuffled = type(mf)(mf.lanelet_id[perm], mf.centre[perm], mf.left[perm], mf.right[perm], mf.left_marking[perm],
                        mf.right_marking[perm], mf.is_intersection[perm], inv[mf.edges], mf.edge_type)
    model = _model(cfg)
    np.testing.assert_allclose(_run(model, hist, shuffled, cfg)["loc_refine"], _run(model, hist, mf, cfg)["loc_refine"],
                               atol=1e-8)


@pytest.mark.parametrize("cv_prior", [False, True])
def test_garbage_in_invalid_steps_changes_nothing(micro_config, scene_tools, cv_prior):
    cfg = dataclasses.replace(micro_config, cv_prior=cv_prior)
    hist = scene_tools.random_history(np.random.default_rng(4), 4, cfg.hist_steps)
    valid = hist.valid.copy()
    valid[0, :4] = False
    valid[2, 5] = False
    mf = scene_tools.straight_map(2)
    model = _model(cfg)
    b = collate([scene_sample(ObstacleHistory(hist.ids, hist.t, hist.xy, hist.yaw, hist.v, valid, hist.length,
                                              hist.width), mf, cfg, dtype=np.float64)])
    noisy = dict(b)
    bad = ~b["valid"]
    for key, scale in (("pos", 1e4), ("head", 50.0), ("vel", 1e3)):
        garbage = torch.randn(b[key].shape, generator=torch.Generator().manual_seed(0), dtype=torch.float64) * scale
        mask = bad[..., None] if b[key].dim() == 3 else bad
        noisy[key] = torch.where(mask, garbage, b[key])
    with torch.no_grad():
        ref, out = model(b), model(noisy)
    for key in ref:
        torch.testing.assert_close(out[key], ref[key], atol=1e-9, rtol=0, msg=key)


def test_isolated_agent_with_one_valid_step_is_finite(micro_config, scene_tools):
    cfg = micro_config
    hist = scene_tools.random_history(np.random.default_rng(5), 1, cfg.hist_steps)
    valid = np.zeros_like(hist.valid)
    valid[0, -1] = True
    lonely = ObstacleHistory(hist.ids, hist.t, hist.xy + 5000.0, hist.yaw, hist.v, valid, hist.length, hist.width)
    out = _run(_model(cfg), lonely, scene_tools.straight_map(1), cfg)  # map is 5 km away
    for key, val in out.items():
        assert np.isfinite(val).all(), key


def test_micro_model_overfits_sixteen_windows(micro_config, scene_tools):
    """16 synthetic windows (4 agents each, smooth arcs): minFDE at the horizon < 0.5 m after a short run."""
    cfg = micro_config
    rng = np.random.default_rng(7)
    mf = scene_tools.straight_map(2)
    h, f = cfg.hist_steps, cfg.future_steps
    samples = []
    for _ in range(16):
        full = scene_tools.random_history(rng, 4, h + f)
        hist = ObstacleHistory(full.ids, full.t[:h], full.xy[:, :h], full.yaw[:, :h], full.v[:, :h], full.valid[:, :h],
                               full.length, full.width)
        samples.append(scene_sample(hist, mf, cfg, future_xy=full.xy[:, h:], future_valid=full.valid[:, h:]))
    torch.manual_seed(0)
    model = QCNet(cfg)
    opt = make_optimizer(model, lr=5e-3, weight_decay=0.0)
    batch = collate(samples)
    for it in range(400):
        model.train()
        loss, _ = qcnet_loss(model(batch), batch)
        opt.zero_grad()
        loss.backward()
        opt.step()
        if it % 25 == 24 and evaluate_samples(model, samples)["minFDE_3s"] < 0.5:
            break
    assert evaluate_samples(model, samples)["minFDE_3s"] < 0.5


@pytest.mark.parametrize("bad", ["future_steps", "anchor_stride"])
def test_config_rejects_indivisible_horizons(bad):
    from ffjax.predict import QCNetConfig
    with pytest.raises(ValueError, match=bad):
        QCNetConfig(**{bad: 61})
