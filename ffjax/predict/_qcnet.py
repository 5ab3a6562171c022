"""The trained QCNet-style model behind the ``Predictor`` interface, and its checkpoints.

Hand-off: the model predicts K = 6 modes at its native 0.1 s grid up to 6 s in
each agent's frame; ``predict`` maps them to the scenario frame, resamples them
to t_k = k·dt (linear interpolation, t = 0 = the current position) and beyond
6 s continues every mode with its final velocity. Yaw comes from the
trajectory (the model predicts none): central differences, held while a mode
stands still. Obstacles not observed at now are not fed to the model; they
hold their last valid state (all K modes identical, probability 1 on mode 0). The map encoding
is cached per map (the map does not change between cycles), keyed by the ``MapFeatures`` object and
the set of its pieces in range; its attention over the polygons depends on that set, so a
different set is encoded anew (and cached too, a few sets per map). An observed step
whose state is NaN/inf counts as unobserved (``checked_history`` warns naming the agent): one bad
agent never reaches the model's other agents. The agent encoder and decoder run as one traced
TorchScript graph (``_inference.py``: traced on the first call, under a second; the same numbers
as the eager model up to float32 rounding).
"""
from __future__ import annotations

import weakref
from collections import OrderedDict
from pathlib import Path

import numpy as np
import torch

from ffjax.world import MapFeatures, ObstacleHistory

from ._config import QCNetConfig
from ._features import collate, model_history, scene_sample
from ._grid import checked_history, current_state, resample_modes, time_grid, trajectory_yaw
from ._inference import InferenceForward
from ._model import QCNet
from ._prediction import Prediction

__all__ = ["QCNetPredictor", "default_checkpoint", "save_checkpoint", "load_model"]


def default_checkpoint() -> Path:
    """The shipped checkpoint inside the package."""
    return Path(__file__).resolve().parent / "checkpoints" / "qcnet_small.pt"


def save_checkpoint(model: QCNet, path: str | Path, **meta) -> Path:
    """Write ``model`` (config + weights, plus JSON-able ``meta``) to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"config": model.cfg.to_dict(), "state_dict": model.state_dict(), "meta": meta}, path)
    return path


def load_model(path: str | Path | None = None, *, device: str = "cpu") -> QCNet:
    """The model stored at ``path`` (None: the shipped checkpoint), in eval mode."""
    path = Path(path) if path is not None else default_checkpoint()
    if not path.is_file():
        raise FileNotFoundError(f"QCNet checkpoint {path} does not exist (train one with experiments/train_qcnet.py)")
    blob = torch.load(path, map_location=device, weights_only=True)
    if not isinstance(blob, dict) or "config" not in blob or "state_dict" not in blob:
        raise ValueError(f"{path}: not a QCNet checkpoint (needs 'config' and 'state_dict')")
    model = QCNet(QCNetConfig.from_dict(blob["config"]))
    model.load_state_dict(blob["state_dict"])
    return model.to(device).eval()


class QCNetPredictor:
    """Predicts K modes per obstacle with a trained ``QCNet`` (see the module doc for the hand-off).

    Map pieces within ``map_radius`` m of an observed obstacle are used, nearest
    first, at most ``max_polygons``. ``traced``: run the agent encoder and decoder as one traced
    graph (``_inference.py``; the same numbers, less Python overhead) instead of eagerly.
    """

    def __init__(self, model: QCNet, *, device: str = "cpu", map_radius: float = 100.0, max_polygons: int = 96,
                 traced: bool = True):
        self.model = model.to(device).eval()
        self.device, self.map_radius, self.max_polygons = device, map_radius, max_polygons
        self._forward = InferenceForward(self.model, traced=traced)
        # MapFeatures → {pieces in range (bytes) → x_pl [L,D]}, least recently used first
        self._map_cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    MAP_SETS_PER_MAP = 16

    def _map_encoding(self, map_features: MapFeatures | None, batch: dict) -> torch.Tensor:
        """``x_pl`` of the batch's polygons, cached per map and set of pieces (no map: encoded here)."""
        if map_features is None or not len(batch["pl_piece"]):
            return self.model.map_encoding(batch)
        sets = self._map_cache.setdefault(map_features, OrderedDict())
        key = batch["pl_piece"].cpu().numpy().tobytes()
        if key in sets:
            sets.move_to_end(key)
            return sets[key]
        x_pl = sets[key] = self.model.map_encoding(batch)
        while len(sets) > self.MAP_SETS_PER_MAP:
            sets.popitem(last=False)
        return x_pl

    @staticmethod
    def from_checkpoint(path: str | Path | None = None, *, device: str = "cpu", **kwargs) -> "QCNetPredictor":
        """Load ``path`` (None: the shipped ``checkpoints/qcnet_small.pt``)."""
        return QCNetPredictor(load_model(path, device=device), device=device, **kwargs)

    @torch.inference_mode()
    def predict_native(self, history: ObstacleHistory, map_features: MapFeatures | None) -> dict[str, np.ndarray]:
        """Scenario-frame modes of the obstacles observed at now, on the model grid.

        Returns ``rows [A]`` (history rows), ``xy [A,K,F,2]`` float64 at t = 0.1·(1..F) s,
        ``prob [A,K]``, ``xy0 [A,2]``, ``yaw0 [A]``.
        """
        cfg = self.model.cfg
        history = checked_history(history)
        hist = model_history(history, cfg)
        rows = np.flatnonzero(np.asarray(history.valid, bool)[:, -1])
        sub = ObstacleHistory(hist.ids[rows], hist.t, hist.xy[rows], hist.yaw[rows], hist.v[rows], hist.valid[rows],
                              hist.length[rows], hist.width[rows])
        sample = scene_sample(sub, map_features, cfg, map_radius=self.map_radius, max_polygons=self.max_polygons)
        batch = collate([sample], self.device)
        loc_t, pi = self._forward(batch, self._map_encoding(map_features, batch))
        loc = loc_t.double().cpu().numpy()
        prob = torch.softmax(pi.double(), dim=-1).cpu().numpy()
        xy0 = np.asarray(sub.xy, np.float64)[:, -1]
        yaw0 = np.asarray(sub.yaw, np.float64)[:, -1]
        c, s = np.cos(yaw0)[:, None, None], np.sin(yaw0)[:, None, None]
        glob = np.stack([c * loc[..., 0] - s * loc[..., 1], s * loc[..., 0] + c * loc[..., 1]], -1)
        return {"rows": rows, "xy": glob + xy0[:, None, None], "prob": prob, "xy0": xy0, "yaw0": yaw0}

    def predict(self, history: ObstacleHistory, map_features: MapFeatures | None = None, *, dt: float,
                num_steps: int) -> Prediction:
        """K-mode ``Prediction`` of every history row on t_k = k·dt (t = 0 = now)."""
        history = checked_history(history)
        t = time_grid(dt, num_steps)
        st = current_state(history)
        m, k = len(st.xy), self.model.cfg.num_modes
        xy = np.repeat(np.repeat(st.xy[:, None, None], k, axis=1), len(t), axis=2)
        yaw = np.repeat(np.repeat(st.yaw[:, None, None], k, axis=1), len(t), axis=2)
        prob = np.zeros((m, k))
        prob[:, 0] = 1.0
        if st.valid_now.any():
            nat = self.predict_native(history, map_features)
            rows = nat["rows"]
            xy[rows] = resample_modes(nat["xy"], nat["xy0"], self.model.cfg.step_dt, t)
            yaw[rows] = trajectory_yaw(xy[rows], nat["yaw0"][:, None])
            prob[rows] = nat["prob"]
        return Prediction(t, xy, yaw, prob, np.asarray(history.length), np.asarray(history.width),
                          np.asarray(history.ids))
