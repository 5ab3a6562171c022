"""ffjax.sim: closed-loop episodes of the paper's set-ups and of any CommonRoad planning problem
(``run_scenario`` -> ``ScenarioEpisode``, with a checked CommonRoad solution), success criteria, OPM comfort.

``run_episode(make_episode(setup, seed), planner, predictor)`` drives any ``ffjax.interface.Planner`` at
its own ``timing``; the ego footprint is ``ffjax.vehicle.EGO_VEHICLE``.
"""
from ._episode import EpisodeResult, run_episode
from ._opm import OPM_CLASSES, OPM_THRESHOLDS, ComfortMaxima, comfort_maxima, opm_class
from ._scenario_run import SCENARIO_OUTCOMES, ScenarioEpisode, run_scenario
from ._scenarios import HISTORY, HISTORY_DT, V_DESIRED, Episode, make_episode

__all__ = ["Episode", "EpisodeResult", "HISTORY", "HISTORY_DT", "OPM_CLASSES", "OPM_THRESHOLDS", "ComfortMaxima",
           "V_DESIRED", "comfort_maxima", "make_episode", "opm_class", "run_episode",
           "SCENARIO_OUTCOMES", "ScenarioEpisode", "run_scenario"]
