"""The exception types of the project's input boundaries (the world layer is the bottom one, so they live here).

``ScenarioError``: a scenario file or map cannot be used. ``InputError`` and its subclasses: one cycle's
inputs are refused (``WorldViewError`` for the planner's view, ``PredictionError`` for a predictor's
hand-off, ``HistoryError`` for an obstacle history); every message names the input and the field, e.g.
``WorldView.ego.v = nan: must be finite``. All are ``ValueError``s.
"""
from __future__ import annotations

__all__ = ["ScenarioError", "InputError", "WorldViewError", "PredictionError", "HistoryError", "HistoryWarning"]


class ScenarioError(ValueError):
    """A scenario file or map cannot be used; the message names the file and the problem."""

    def __init__(self, source: object, problem: str):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")


class InputError(ValueError):
    """A planning-cycle input is refused: ``"<input>.<field>[ = <value>]: <problem>"``."""

    def __init__(self, input_name: str, field: str, problem: str, value: object = None):
        self.input_name, self.field, self.problem, self.value = input_name, field, problem, value
        shown = "" if value is None else f" = {value!r}" if isinstance(value, str) else f" = {value:.6g}" \
            if isinstance(value, (int, float)) else f" = {value}"
        super().__init__(f"{input_name}.{field}{shown}: {problem}")


class WorldViewError(InputError):
    """The planner's ``WorldView`` is refused (non-finite ego state, reversing ego, bad sizes, ...)."""


class PredictionError(InputError):
    """A ``Prediction`` is refused (shapes, non-finite values, time grid, sizes, probabilities)."""


class HistoryError(InputError):
    """An ``ObstacleHistory`` is refused (shapes, time grid, sizes of an agent)."""


class HistoryWarning(UserWarning):
    """Bad steps of one agent's history were dropped (treated as unobserved); the message names the agent."""
