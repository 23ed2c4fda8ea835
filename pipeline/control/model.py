"""One linearized plant ``dx/dt = A x + B u`` at one operating point, with named states
and inputs (model files are read by :mod:`pipeline.io.model_file`)."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from pipeline.errors import DataError

__all__ = ["Model"]


@dataclass(frozen=True)
class Model:
    """One linearized plant ``dx/dt = A x + B u`` at one operating point.

    Attributes
    ----------
    name : str
        Key of the model in its file (e.g. ``"light"``).
    A, B : ndarray
        State matrix (n x n) and input matrix (n x m), columns in ``inputs`` order.
    states, inputs : tuple of str
        State and input names (any names, unique within each).
    location : str
        Where the matrices come from (the thesis's page, a paper, a load flow).
    readings : tuple of str
        How garbled entries were read, with the evidence.
    source : str
        The file the model was read from ("" when built in code).
    """

    name: str
    A: np.ndarray
    B: np.ndarray
    states: tuple
    inputs: tuple
    location: str = ""
    readings: tuple = field(default=())
    source: str = ""
    section: str = "models"

    @property
    def key(self):
        """The model's key in its file, e.g. ``models.light``."""
        return f"{self.section}.{self.name}"

    def input_column(self, name):
        """The input matrix column of one input name, as an n x 1 array."""
        return self.input_columns((name,))

    def input_columns(self, names):
        """The input matrix columns of these input names, as an n x len(names) array."""
        for name in names:
            if name not in self.inputs:
                raise DataError(self.source, f"{self.key}.inputs",
                                f"model has no input {name!r} (has {', '.join(self.inputs)})")
        return self.B[:, [self.inputs.index(n) for n in names]]

    def output_row(self, state):
        """The output matrix C (1 x n) that measures one state."""
        if state not in self.states:
            raise DataError(self.source, f"{self.key}.states",
                            f"model has no state {state!r} (has {', '.join(self.states)})")
        C = np.zeros((1, len(self.states)))
        C[0, self.states.index(state)] = 1.0
        return C
