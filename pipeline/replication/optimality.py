"""The chapters' "how far from optimal" sections: the generic gap tables of
:mod:`pipeline.study.optimality` (the study layer: studies and sweeps use them too)."""
from pipeline.study.optimality import *  # noqa: F401,F403
from pipeline.study.optimality import __all__  # noqa: F401
