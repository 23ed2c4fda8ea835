"""The errors a user's input can cause. Each message is one line that names where the
problem is (file and key; model and input), so the command line prints it as it is."""
from __future__ import annotations

__all__ = ["PipelineError", "DataError", "DesignError", "SwitchingError", "SimulationError",
           "OutputError", "PipelineWarning", "USER_ERRORS"]


class PipelineError(ValueError):
    """Base of every error caused by the input rather than by a bug."""


class DataError(PipelineError):
    """A data file is missing, unreadable or invalid; the message names file and key."""

    def __init__(self, path, key, problem):
        self.path, self.key, self.problem = str(path), key, problem
        where = ": ".join(part for part in (str(path), key) if part)
        super().__init__(f"{where}: {problem}" if where else problem)


class DesignError(PipelineError):
    """A design problem has no solution (e.g. the pair is not stabilizable)."""


class SwitchingError(PipelineError):
    """The switching law's assumptions do not hold."""


class SimulationError(PipelineError):
    """A simulation cannot go on (e.g. more switching events than the cap)."""


class OutputError(PipelineError):
    """An output folder cannot be written without risking a user's files."""


class PipelineWarning(UserWarning):
    """Something in an input that runs but looks wrong (one line: file, key, what)."""


USER_ERRORS = (PipelineError,)
