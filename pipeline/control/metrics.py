"""Time-response metrics. The thesis does not define them; these are the definitions used.

All take a response ``y`` sampled on a uniform grid ``t`` that starts at 0 and whose final
(equilibrium) value is 0, as in every experiment of the thesis (regulation to the origin).
"""
from __future__ import annotations

import numpy as np

SETTLING_BANDS = (0.02, 0.05)


def peak_overshoot(t, y):
    """Signed peak overshoot ``Mp``.

    From a non-zero start ``y(0)`` (an initial-state response): the signed extreme value of
    ``y`` after it first crosses its final value 0, i.e. how far it swings past equilibrium;
    0 when it never crosses. From ``y(0) = 0`` (a disturbance response): the signed value of
    the largest excursion. The sign is kept because the thesis prints signed values
    (e.g. −0.15, Table 4.8).
    """
    y = np.asarray(y, float)
    scale = np.abs(y).max()
    if scale == 0.0:
        return 0.0
    if abs(y[0]) <= 1e-12 * scale:
        return float(y[np.argmax(np.abs(y))])
    crossed = np.nonzero(np.sign(y) == -np.sign(y[0]))[0]
    if crossed.size == 0:
        return 0.0
    tail = y[crossed[0]:]
    return float(tail[np.argmax(np.abs(tail))])


def settling_time(t, y, band=0.02):
    """Settling time ``Ts``: the last time ``|y|`` leaves the band ``band · max|y|``.

    The band is relative to the largest excursion (for an initial-state response that is
    ``|y(0)|``). The crossing is located by linear interpolation between samples. Returns
    ``inf`` when ``y`` is still outside the band at the end of the horizon (not settled).
    """
    t, y = np.asarray(t, float), np.abs(np.asarray(y, float))
    thr = band * y.max()
    if thr == 0.0:
        return 0.0
    outside = np.nonzero(y > thr)[0]
    if outside.size == 0:
        return 0.0
    k = outside[-1]
    if k == y.size - 1:
        return float("inf")
    # |y| falls through thr between samples k and k+1
    return float(t[k] + (y[k] - thr) / (y[k] - y[k + 1]) * (t[k + 1] - t[k]))


def output_energy(t, y):
    """Trapezoidal ``∫ y² dt`` on samples — only for checks; the simulator's ``J`` is exact."""
    y = np.asarray(y, float)
    return float(np.trapezoid(y * y, t))


DEFINITIONS = {
    "Mp": "signed peak overshoot: from y(0) ≠ 0, the signed extreme of y after its first "
          "crossing of the final value 0 (0 if it never crosses); from y(0) = 0, the signed "
          "largest excursion",
    "Ts": "settling time: last time |y| leaves the band of 2 % (Ts2) or 5 % (Ts5) of max|y|, "
          "interpolated between samples; 'inf' if not settled within the horizon",
    "J": "output energy J = ∫₀^T y² dt over the simulation horizon T, computed exactly "
         "segment by segment (Van Loan integrals; the ODE tolerance while sliding)",
}
