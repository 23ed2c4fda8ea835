"""Operating points of a case as scalings of its loads and generation."""
from __future__ import annotations

__all__ = ["scale"]


def scale(ss, load=1.0, generation=None):
    """Scale a set-up (not yet solved) case: PQ loads' ``p0, q0`` by ``load``, PV
    generators' ``p0`` by ``generation`` (default ``load``)."""
    generation = load if generation is None else generation
    if ss.PQ.n:
        ss.PQ.p0.v[:] = ss.PQ.p0.v * load
        ss.PQ.q0.v[:] = ss.PQ.q0.v * load
    if ss.PV.n:
        ss.PV.p0.v[:] = ss.PV.p0.v * generation
