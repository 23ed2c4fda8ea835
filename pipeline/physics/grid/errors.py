"""The grid layer's error: a case that cannot be built, solved, initialized or linearized."""
from pipeline.errors import PipelineError

__all__ = ["GridError"]


class GridError(PipelineError):
    """A grid case that cannot be built, solved or initialized."""
