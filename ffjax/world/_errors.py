"""The one exception type of the world layer."""


class ScenarioError(ValueError):
    """A scenario file or map cannot be used; the message names the file and the problem."""

    def __init__(self, source: object, problem: str):
        self.source = str(source)
        self.problem = problem
        super().__init__(f"{self.source}: {problem}")
