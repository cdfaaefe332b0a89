"""The one exception type for bad configuration and bad input."""


class ConfigError(ValueError):
    """A parameter has a bad value; the message names the parameter."""

    def __init__(self, parameter: str, problem: str):
        self.parameter = parameter
        self.problem = problem
        super().__init__(f"{parameter}: {problem}")
