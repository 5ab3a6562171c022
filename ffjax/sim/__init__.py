"""ffjax.sim: closed-loop episodes of the paper's set-ups, success criteria, OPM comfort."""
from ._episode import CYCLE_DT, EGO_LENGTH, EGO_WIDTH, EpisodeResult, run_episode
from ._opm import OPM_CLASSES, OPM_THRESHOLDS, ComfortMaxima, comfort_maxima, opm_class
from ._scenarios import HISTORY, V_DESIRED, Episode, make_episode

__all__ = ["CYCLE_DT", "EGO_LENGTH", "EGO_WIDTH", "Episode", "EpisodeResult", "HISTORY", "OPM_CLASSES",
           "OPM_THRESHOLDS", "ComfortMaxima", "V_DESIRED", "comfort_maxima", "make_episode", "opm_class", "run_episode"]
