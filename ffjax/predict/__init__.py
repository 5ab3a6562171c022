"""ffjax.predict: predictors behind one interface, all returning a ``Prediction``.

``Predictor`` implementations: ``ConstantVelocityPredictor``,
``ConstantAccelerationPredictor``, ``GroundTruthPredictor`` and the trained
QCNet-style model ``QCNetPredictor`` (torch; hands over numpy arrays). The
model, its features, losses, training and evaluation helpers are exported
for the scripts in ``experiments/``.
"""
from ._baselines import ConstantAccelerationPredictor, ConstantVelocityPredictor, GroundTruthPredictor, Predictor
from ._config import SMALL, TINY, QCNetConfig
from ._dataset import (
    HIGHWAY_DATASETS,
    KINDS,
    VALIDATION_FAMILIES,
    ScenarioWindows,
    crossing_lanelets,
    load_windows,
    map_kind,
    scenario_index,
    speed_consistency,
    split_families,
)
from ._features import Window, collate, make_windows, model_history, scene_sample
from ._grid import checked_history, current_state, resample_modes, time_grid, trajectory_yaw
from ._loss import local_targets, mode_metrics, qcnet_loss
from ._model import QCNet
from ._prediction import Prediction
from ._qcnet import QCNetPredictor, default_checkpoint, load_model, save_checkpoint
from ._training import HORIZONS, cosine_lr, evaluate_samples, make_optimizer, predict_local, train_epoch

__all__ = [
    "Prediction", "Predictor", "ConstantVelocityPredictor", "ConstantAccelerationPredictor", "GroundTruthPredictor",
    "QCNetPredictor", "QCNet", "QCNetConfig", "TINY", "SMALL", "default_checkpoint", "load_model", "save_checkpoint",
    "Window", "make_windows", "model_history", "scene_sample", "collate", "local_targets", "qcnet_loss",
    "mode_metrics", "time_grid", "current_state", "checked_history", "resample_modes", "trajectory_yaw",
    "VALIDATION_FAMILIES", "HIGHWAY_DATASETS", "ScenarioWindows", "scenario_index", "split_families", "load_windows",
    "map_kind", "crossing_lanelets", "KINDS", "speed_consistency",
    "HORIZONS", "make_optimizer", "cosine_lr", "train_epoch", "evaluate_samples", "predict_local",
]
