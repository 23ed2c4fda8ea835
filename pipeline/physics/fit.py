"""Fit the physical plant of :mod:`pipeline.physics.plant` to a printed linear model.

The thesis prints Heffron–Phillips models (``A``, ``B``) taken from other papers without
their data. This module searches plant parameters and an operating point so that
:func:`pipeline.physics.plant.linearize` reproduces a printed model, and says how well it can.

What is read off the print, not fitted
---------------------------------------
The model's structure fixes four constants exactly (indices are zero-based, states
``d_delta, d_omega, d_Eq, d_Efd``)::

    A[0][1] = omega0        A[1][1] = -D / M        A[2][3] = 1 / T'do      A[3][3] = -1 / TA

so :func:`read_constants` takes ``omega0``, ``D/M``, ``T'do`` and ``TA`` from the target
and they are never free parameters.

Objective
---------
One residual per printed entry, ``(regenerated - printed) / |printed|`` for non-zero
entries (relative error, so a 4-digit ``1513`` and a 4-digit ``0.0214`` weigh the same).
A printed exact zero gets ``regenerated / s`` with ``s`` the largest ``|printed|`` of its
matrix row (1 for an all-zero row): an absolute error on the row's scale. In the thesis
models every printed zero is a structural zero of the Heffron–Phillips form (row 0 of
``B``, ``A[1][1]`` with ``D = 0``, ...), so those residuals are identically 0.

The column assignment
---------------------
An :class:`Assignment` says which of our inputs (``mE, deltaE, mB, deltaB``; ``PSS``
stays ``PSS``) each printed column is, with a sign: ``B_print[:, j] = s_j B_ours[:, k_j]``.
:func:`search_assignments` tries all ``4! * 2^4 = 384`` of them.

The E'q row
-----------
Because the network is purely reactive, ``i_d`` depends only on q-axis source voltages,
so row 2 of ``A`` and ``B`` has a closed form (``h = Vdc/2``; ``cE, cB > 0`` depend on
the reactances only, see :func:`eq_row_coefficients`)::

    B[2][mE] = cE sin dE      B[2][dE] = cE mE cos dE      A[2][0] = -(cB/h) Vb sin delta
    B[2][mB] = cB sin dB      B[2][dB] = cB mB cos dB      cE + cB = h (-A[2][2] - A[2][3])

It gives the starting points (:func:`starting_points`) and a fit-free test of whether a
print can be matched at all (:func:`eq_row_feasibility`).
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd
from scipy.optimize import brentq, least_squares

from pipeline.physics import plant as physics
from pipeline.errors import PipelineError
from pipeline.physics.plant import OperatingPoint, Plant, UPFC_INPUTS

__all__ = ["PARAMETERS", "FitError", "Assignment", "FitResult", "JointFit", "Search",
           "read_constants", "labelled_assignment", "all_assignments", "eq_row_coefficients",
           "eq_row_feasibility", "printed_resolution", "rank_test", "thevenin", "state_point",
           "plant_with", "regenerate", "residuals", "entry_table", "starting_points", "fit",
           "fit_joint", "fit_at", "fit_joint_at", "search_assignments"]

OUR_INPUTS = UPFC_INPUTS + ("PSS",)
PARAMETERS = ("P", "Vt", "Q", "mE", "deltaE", "mB", "deltaB", "Vdc", "Vb",
              "xtE", "xE", "xB", "xBV", "xd", "xd1", "xq", "KA", "M")
_MACHINE = ("xd", "xd1", "xq", "M")
_NETWORK = ("xtE", "xE", "xB", "xBV", "Vb")
_UPFC = ("mE", "deltaE", "mB", "deltaB", "Vdc")
# internal operating-point variables, used when P and Vt (or Q) are both free
_STATE = ("delta", "Eq")
_POSITIVE = {"mE", "mB", "Vdc", "Vb", "xtE", "xE", "xB", "xBV", "xd", "xd1", "xq", "KA", "M",
             "Eq"}
_BOUNDS = {"P": (-3.0, 3.0), "Vt": (0.3, 3.0), "Q": (-10.0, 10.0),
           "mE": (1e-6, 5.0), "mB": (1e-6, 5.0),
           "deltaE": (-3 * math.pi, 3 * math.pi), "deltaB": (-3 * math.pi, 3 * math.pi),
           "Vdc": (0.05, 50.0), "Vb": (0.1, 5.0), "KA": (1.0, 1e5), "M": (0.1, 100.0),
           "delta": (1e-4, math.pi - 1e-4), "Eq": (0.01, 20.0),
           **{x: (1e-3, 10.0) for x in ("xtE", "xE", "xB", "xBV", "xd", "xd1", "xq")}}
_FAILED = 10.0          # residual of every entry when the plant has no operating point


class FitError(PipelineError):
    """A fit that cannot be set up (unknown parameter, inconsistent operating point)."""


# -- constants and assignments --------------------------------------------------------------
def read_constants(target):
    """The constants the Heffron–Phillips structure shows directly in ``target.A``.

    Parameters
    ----------
    target : Model
        A printed model with states ``d_delta, d_omega, d_Eq, d_Efd``.

    Returns
    -------
    dict
        ``omega0 = A[0][1]``, ``D_over_M = -A[1][1]``, ``Td0 = 1/A[2][3]``,
        ``TA = -1/A[3][3]``.
    """
    A = np.asarray(target.A, dtype=float)
    if A.shape != (4, 4) or A[2, 3] == 0 or A[3, 3] == 0:
        raise FitError(f"{target.name}: not a 4-state Heffron–Phillips A "
                       "(A[2][3] = 1/T'do and A[3][3] = -1/TA must be non-zero)")
    return {"omega0": float(A[0, 1]), "D_over_M": float(-A[1, 1]),
            "Td0": float(1.0 / A[2, 3]), "TA": float(-1.0 / A[3, 3])}


@dataclass(frozen=True)
class Assignment:
    """Which of our inputs each printed column is: ``B_print[:, j] = signs[j] B_ours[:, k]``
    with ``k`` the index of ``columns[j]`` in ``mE, deltaE, mB, deltaB, PSS``."""

    columns: tuple
    signs: tuple

    def __post_init__(self):
        if len(self.columns) != len(self.signs) or any(s not in (1, -1) for s in self.signs):
            raise FitError(f"assignment {self.columns}, {self.signs}: one sign of +-1 per "
                           "column is needed")
        unknown = [c for c in self.columns if c not in OUR_INPUTS]
        if unknown or len(set(self.columns)) != len(self.columns):
            raise FitError(f"assignment {self.columns}: columns must be distinct names "
                           f"from {', '.join(OUR_INPUTS)}")

    def label(self, printed):
        """``"printed->[-]ours"`` per column, e.g. ``"mB->-mE deltaB->deltaE ..."``."""
        return " ".join(f"{p}->{'-' if s < 0 else ''}{c}"
                        for p, c, s in zip(printed, self.columns, self.signs))

    def indices(self):
        """Indices of ``columns`` in our ``B`` (4 × 5)."""
        return [OUR_INPUTS.index(c) for c in self.columns]


def labelled_assignment(target):
    """The assignment that takes the printed input labels at their word."""
    return Assignment(tuple(target.inputs), (1,) * len(target.inputs))


def all_assignments(target):
    """All permutations of the printed UPFC columns over our four UPFC inputs, each with a
    sign of +-1 (``PSS`` columns stay ``PSS`` with sign +1); the labelled one first.

    Returns
    -------
    list of Assignment
        ``24 * 16 = 384`` for a model with the four UPFC inputs.
    """
    labels = tuple(target.inputs)
    slots = [j for j, c in enumerate(labels) if c in UPFC_INPUTS]
    if any(c not in OUR_INPUTS for c in labels):
        raise FitError(f"{target.name}: inputs {labels} are not all in {OUR_INPUTS}")
    pool = [labels[j] for j in slots]
    out = [labelled_assignment(target)]
    for perm in itertools.permutations(pool):
        for signs in itertools.product((1, -1), repeat=len(slots)):
            cols, sg = list(labels), [1] * len(labels)
            for j, c, s in zip(slots, perm, signs):
                cols[j], sg[j] = c, s
            a = Assignment(tuple(cols), tuple(sg))
            if a != out[0]:
                out.append(a)
    return out


# -- plant, operating point, regenerated model ------------------------------------------------
def plant_with(base, values, constants):
    """``base`` with the parameters in ``values`` and the constants of :func:`read_constants`.

    Parameters
    ----------
    base : Plant
        Supplies every parameter not in ``values`` (it must have a UPFC).
    values : dict
        Any of :data:`PARAMETERS` except the operating-point ones (ignored here).
    constants : dict
        From :func:`read_constants`.
    """
    m = base.machine
    M = values.get("M", m.M)
    machine = replace(m, **{k: values[k] for k in _MACHINE if k in values},
                      Td0=constants["Td0"], omega0=constants["omega0"],
                      D=constants["D_over_M"] * M)
    exciter = replace(base.exciter, KA=values.get("KA", base.exciter.KA), TA=constants["TA"])
    network = replace(base.network, **{k: values[k] for k in _NETWORK if k in values})
    upfc = replace(base.upfc, **{k: values[k] for k in _UPFC if k in values})
    return replace(base, machine=machine, exciter=exciter, network=network, upfc=upfc)


def state_point(plant, delta, Eq):
    """The equilibrium at rotor angle ``delta`` and ``E'q`` (what :func:`operating_point`
    returns for the ``P`` and ``Vt`` it has), without solving anything."""
    u = plant.upfc.inputs()
    x = np.array([delta, 0.0, Eq, 0.0])
    Pe, Vt, i_d, Q = physics.electrical(plant, x, u, physics.network_inverse(plant))
    x[3] = Eq + (plant.machine.xd - plant.machine.xd1) * i_d
    return OperatingPoint(x, u, Pe, Vt + x[3] / plant.exciter.KA, Pe, Q, Vt)


def regenerate(plant, op, assignment):
    """``(A, B)`` of :func:`pipeline.physics.plant.linearize`, ``B`` in the printed column order
    of ``assignment`` (signs applied)."""
    lin = physics.linearize(plant, op)
    return lin.A, lin.B[:, assignment.indices()] * np.asarray(assignment.signs, float)


def _scales(M):
    """Per-entry denominators: ``|printed|``, or the row's largest ``|printed|`` for a 0."""
    M = np.asarray(M, dtype=float)
    row = np.max(np.abs(M), axis=1, keepdims=True)
    row = np.where(row > 0, row, 1.0)
    return np.where(M != 0, np.abs(M), row)


def residuals(target, A, B):
    """The fit's residual vector: ``A`` entries then ``B`` entries, row by row (see the
    module docstring for how exact zeros are treated)."""
    return np.concatenate([((A - target.A) / _scales(target.A)).ravel(),
                           ((B - target.B) / _scales(target.B)).ravel()])


def _kinds(target):
    """Per-entry role: ``fitted``, ``read`` (gave a constant), ``zero`` (printed 0)."""
    kA = np.where(np.asarray(target.A) != 0, "fitted", "zero").astype(object)
    kA[0, 1] = kA[2, 3] = kA[3, 3] = "read"
    kB = np.where(np.asarray(target.B) != 0, "fitted", "zero").astype(object)
    return kA, kB


def entry_table(target, A, B):
    """Per-entry comparison of a regenerated model with the print.

    Returns
    -------
    pandas.DataFrame
        One row per entry: ``matrix`` (``A``/``B``), ``row``, ``col`` (zero-based),
        ``state``, ``input`` (printed label; ``""`` for ``A``), ``printed``,
        ``regenerated``, ``abs_err``, ``rel_err`` (signed; NaN for printed zeros) and
        ``kind``: ``fitted``, ``read`` (``A[0][1]``, ``A[2][3]``, ``A[3][3]``, which set
        constants) or ``zero``.
    """
    rows = []
    kA, kB = _kinds(target)
    for name, P, R, kinds, labels in (("A", target.A, A, kA, target.states),
                                      ("B", target.B, B, kB, target.inputs)):
        for i, j in itertools.product(range(P.shape[0]), range(P.shape[1])):
            p, r = float(P[i, j]), float(R[i, j])
            rows.append({"matrix": name, "row": i, "col": j, "state": target.states[i],
                         "input": labels[j] if name == "B" else "", "printed": p,
                         "regenerated": r, "abs_err": r - p,
                         "rel_err": (r - p) / abs(p) if p != 0 else math.nan,
                         "kind": kinds[i, j]})
    return pd.DataFrame(rows)


def thevenin(plant):
    """The two network combinations the model can identify (the four reactances cannot be
    told apart): ``w = xE / (xE + xB + xBV)``, the share of ``v_Bt + v_b`` in the Thevenin
    voltage seen from bus E (``1 - w`` is ``v_Et``'s), and ``Xth = xtE + xE || (xB + xBV)``,
    the reactance from the machine terminal to that Thevenin source."""
    n = plant.network
    line = n.xB + n.xBV
    return {"w": n.xE / (n.xE + line), "Xth": n.xtE + n.xE * line / (n.xE + line)}


# -- the E'q row ----------------------------------------------------------------------------
def eq_row_coefficients(plant):
    """``(cE, cB)`` with ``B[2][mE] = cE sin dE``, ``B[2][dE] = cE mE cos dE``,
    ``B[2][mB] = cB sin dB``, ``B[2][dB] = cB mB cos dB`` and
    ``A[2][0] = -(cB / h) Vb sin delta`` (``h = Vdc/2``); ``cE + cB = h (1/K3 - 1)/T'do``.
    They depend on the machine, the reactances and ``Vdc`` only."""
    N_inv = physics.network_inverse(plant)
    row = N_inv[2] + N_inv[4] + N_inv[6]              # i_d = row . r
    m = plant.machine
    k = -(m.xd - m.xd1) * plant.upfc.Vdc / 2.0 / m.Td0
    return k * row[3], k * row[5]


def _pairs(target, assignment):
    """Row-2 entries of our (mE, deltaE, mB, deltaB) columns implied by the print."""
    out = {}
    for j, (c, s) in enumerate(zip(assignment.columns, assignment.signs)):
        if c in UPFC_INPUTS:
            out[c] = s * float(target.B[2, j])
    return out


def eq_row_feasibility(target, assignment, Vdc=2.0, Vb=1.0):
    """Can row 2 of the print (``A[2][0]``, ``A[2][2]``, ``A[2][3]``, ``B[2][:]``) be
    matched exactly by *any* positive reactances, converter settings and angle?

    From the identities of :func:`eq_row_coefficients`: ``cE >= |B[2][mE]|``,
    ``cB >= |B[2][mB]|``, ``cB >= h |A[2][0]| / Vb`` (``sin`` at most 1) and
    ``cE + cB = h sigma`` with ``sigma = -A[2][2] - A[2][3]``. Sign conventions do not
    matter here (only magnitudes), so the result is the same for every sign choice.

    Returns
    -------
    dict
        ``sigma``, ``need`` (smallest ``cE + cB`` the entries require), ``have``
        (``h sigma``), ``slack = have - need`` (negative: impossible), ``Vdc_min`` (the
        smallest ``Vdc`` that would do with this ``Vb``; inf if none) and ``binding``
        (which bound on ``cB`` is active).
    """
    A = np.asarray(target.A, float)
    p = _pairs(target, assignment)
    h = Vdc / 2.0
    sigma = -A[2, 2] - A[2, 3]
    aE, aB, a20 = abs(p.get("mE", 0.0)), abs(p.get("mB", 0.0)), abs(A[2, 0])
    cB_min = max(aB, h * a20 / Vb)
    need = aE + cB_min
    # Vdc_min: smallest h with aE + max(aB, h a20/Vb) <= h sigma
    cand = []
    if sigma > 0:
        h1 = (aE + aB) / sigma
        if aB >= h1 * a20 / Vb:
            cand.append(h1)
        if sigma > a20 / Vb:
            h2 = aE / (sigma - a20 / Vb)
            if aB <= h2 * a20 / Vb:
                cand.append(h2)
    return {"sigma": sigma, "need": need, "have": h * sigma, "slack": h * sigma - need,
            "Vdc_min": 2.0 * min(cand) if cand else math.inf,
            "binding": "A[2][0]" if h * a20 / Vb >= aB else "B[2][mB]"}


# -- the rank-2 test ------------------------------------------------------------------------
def printed_resolution(x):
    """Half a unit in the last digit of ``x`` as stored (``1513.0`` -> 0.5, ``0.0474`` ->
    5e-5). A print with trailing zeros (``0.20``) is stored as ``0.2`` and gets the looser
    0.05, so tests built on this are conservative. 0 for 0."""
    from decimal import Decimal
    if x == 0:
        return 0.0
    exp = Decimal(repr(float(x))).normalize().as_tuple().exponent
    return 0.5 * 10.0 ** exp


def _rank2_matrix(target):
    """The 3 × 5 block ``[A[1:, 0], B[1:, UPFC columns]]`` of the print."""
    cols = [j for j, c in enumerate(target.inputs) if c in UPFC_INPUTS]
    return np.column_stack([np.asarray(target.A, float)[1:, 0],
                            np.asarray(target.B, float)[1:, cols]]), cols


def rank_test(target):
    """A test that needs no parameters at all: the rotor-angle column ``A[1:, 0]`` and the
    four UPFC columns ``B[1:, :]`` span only two dimensions.

    Both converters and the infinite bus act on the machine only through the Thevenin
    voltage of bus E, ``v_th = (1 - w) v_Et + w (v_Bt + v_b)``, a d–q 2-vector, and rows
    1-3 are ``-dPe/M``, ``-(x_d - x'_d) di_d/T'do``, ``-KA dVt/TA`` of functions of
    ``(E'q, v_th)`` only; so that 3 × 5 block is ``G (dv_th/d(delta, u))``, ``G`` 3 × 2:
    rank 2 for *every* plant, operating point and column assignment or sign. The test
    finds the smallest change of the printed entries, in units of their printed
    resolution (:func:`printed_resolution`), that makes the block rank 2.

    Returns
    -------
    dict
        ``sv`` (singular values of the row-normalized block; the third is 0 for any
        plant), ``max_units`` and ``rms_units`` (the smallest such change, in printed
        resolutions: above ~1 the print cannot come from this model whatever the
        parameters) and ``table`` (a DataFrame of the change per entry: ``matrix``,
        ``row``, ``col``, ``printed``, ``rank2``, ``units``, ``rel``).
    """
    X, cols = _rank2_matrix(target)
    res = np.vectorize(printed_resolution)(X)
    floor = np.max(res) * 1e-6 if np.any(res > 0) else 1.0
    res = np.where(res > 0, res, floor)
    scale = np.abs(X).max(axis=1, keepdims=True)
    scale = np.where(scale > 0, scale, 1.0)
    U, sv, Vt = np.linalg.svd(X / scale)

    def f(p):
        return ((p[:6].reshape(3, 2) @ p[6:].reshape(2, 5) - X) / res).ravel()
    p0 = np.concatenate([(U[:, :2] * sv[:2] * scale).ravel(), Vt[:2].ravel()])
    sol = least_squares(f, p0, method="trf", xtol=1e-14, ftol=1e-14, gtol=1e-14,
                        max_nfev=5000)
    fitted = sol.x[:6].reshape(3, 2) @ sol.x[6:].reshape(2, 5)
    rows = []
    for i, j in itertools.product(range(3), range(5)):
        rows.append({"matrix": "A" if j == 0 else "B", "row": i + 1,
                     "col": 0 if j == 0 else cols[j - 1], "printed": X[i, j],
                     "rank2": fitted[i, j], "units": (fitted[i, j] - X[i, j]) / res[i, j],
                     "rel": (fitted[i, j] - X[i, j]) / abs(X[i, j]) if X[i, j] else math.nan})
    units = sol.fun
    return {"sv": sv, "max_units": float(np.abs(units).max()),
            "rms_units": float(np.sqrt(np.mean(units ** 2))), "table": pd.DataFrame(rows)}


# -- parameters ------------------------------------------------------------------------------
def _op_mode(free, point):
    """``("state", kind)`` when P and Vt/Q are free (fit delta, E'q instead), else
    ``("solve", kind)``; ``kind`` is ``"Vt"`` or ``"Q"``."""
    if "Vt" in free and "Q" in free:
        raise FitError("free parameters: Vt and Q cannot both be free (an operating point "
                       "has two degrees of freedom: P and one of them)")
    kind = "Vt" if "Vt" in free else "Q" if "Q" in free else \
        "Vt" if point.get("Vt") is not None else "Q"
    if point.get("P") is None and "P" not in free:
        raise FitError("operating point: P must be free or given")
    if "P" in free and kind in free:
        return "state", kind
    if point.get(kind) is None:
        raise FitError(f"operating point: {kind} must be free or given")
    return "solve", kind


def _to_x(name, v):
    lo, hi = _BOUNDS[name]
    v = min(max(v, lo * (1 + 1e-9) if lo > 0 else lo), hi)
    return math.log(v) if name in _POSITIVE else v


def _from_x(name, x):
    return math.exp(x) if name in _POSITIVE else x


def _x_bounds(names, bounds=None):
    b = dict(_BOUNDS, **(bounds or {}))
    lo = [math.log(b[n][0]) if n in _POSITIVE else b[n][0] for n in names]
    hi = [math.log(b[n][1]) if n in _POSITIVE else b[n][1] for n in names]
    return np.array(lo), np.array(hi)


def _internal(free, mode):
    """Names of the fitted variables for one target's ``free`` list."""
    names = [n for n in free if n not in ("P", "Vt", "Q")]
    if mode[0] == "state":
        return list(_STATE) + names
    return [n for n in free if n in ("P", "Vt", "Q")] + names


def _evaluate(target, base, values, point, mode, constants, assignment, guess=None):
    """``(plant, op, A, B)`` for one target, or ``None`` when there is no equilibrium."""
    try:
        plant = plant_with(base, values, constants)
        if mode[0] == "state":
            op = state_point(plant, values["delta"], values["Eq"])
        else:
            kind = mode[1]
            op = physics.operating_point(
                plant, values.get("P", point["P"]),
                **{kind: values.get(kind, point[kind])},
                guess=guess if guess is not None else (0.6, 1.0))
        A, B = regenerate(plant, op, assignment)
    except (physics.PhysicsError, np.linalg.LinAlgError, ValueError, ZeroDivisionError):
        return None
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        return None
    return plant, op, A, B


def _start_values(base, point):
    """Every parameter's value in ``base`` and ``point``."""
    m, e, n, u = base.machine, base.exciter, base.network, base.upfc
    v = {"xd": m.xd, "xd1": m.xd1, "xq": m.xq, "M": m.M, "KA": e.KA,
         "xtE": n.xtE, "xE": n.xE, "xB": n.xB, "xBV": n.xBV, "Vb": n.Vb,
         "mE": u.mE, "deltaE": u.deltaE, "mB": u.mB, "deltaB": u.deltaB, "Vdc": u.Vdc}
    v.update({k: point[k] for k in ("P", "Vt", "Q") if point.get(k) is not None})
    return v


N_SPREAD = 8            # quasi-random starts added to the three of starting_points


def starting_points(target, base, free, point, assignment, which=None, spread=N_SPREAD):
    """The fixed, deterministic starting points of a fit (dicts of parameter values).

    0. *seed*: ``base`` values, except the free converter settings solved from row 2 of
       the print (:func:`eq_row_coefficients` with ``base``'s reactances: ``sin dE =
       B[2][mE]/cE``, ``mE = B[2][dE]/(cE cos dE)`` with ``cos dE`` of the sign that makes
       ``mE > 0``; likewise for B; if ``|sin dE|`` would exceed 0.995, ``mE`` stays and
       ``dE = atan2(B[2][mE], B[2][dE]/mE)``), ``KA = B[3][PSS] TA`` when the print has a PSS column,
       and (P, Vt/Q free) ``sin delta = -h A[2][0] / (cB Vb)`` and ``E'q`` giving
       ``Vt = point["Vt"]`` (or 1);
    1. the seed with the other rotor-angle branch ``pi - delta``;
    2. ``base`` and ``point`` as given (the literal data).

    3. ... ``spread`` points of a scrambled Halton sequence with a fixed seed (so the same
       every run) around the seed: free angles anywhere in (-pi, pi], ``delta`` in
       (0.05, 1.5), positive parameters between half and twice the seed's value,
       ``P`` in (0, 1.2), ``Vt`` in (0.9, 1.1), ``Q`` in (-0.5, 1).

    Starts 1 and 2 exist only when the operating point is fitted as (delta, E'q).
    ``which`` (a sequence of indices) skips building the others (they are then ``None``).
    """
    mode = _op_mode(free, point)
    constants = read_constants(target)
    v = _start_values(base, point)
    plant = plant_with(base, v, constants)
    cE, cB = eq_row_coefficients(plant)
    seed = _converter_seed(target, free, v, cE, cB, _pairs(target, assignment), constants)
    _rotor_seed(seed, base, v, target, constants, point)
    extra = _spread(seed, _internal(free, mode), spread)
    if mode[0] != "state":
        return [seed] + extra
    if which is not None and set(which) <= {0}:
        return [seed, None, None] + [None] * len(extra)
    return [seed, *_state_starts(seed, base, v, plant, constants, point, mode)] + extra


def _converter_seed(target, free, v, cE, cB, p, constants):
    """Start 0's values before the rotor angle: ``v`` with the free converter settings
    solved from row 2 of the print (``p``: its entries, ``cE, cB``: base's coefficients),
    and ``KA`` from the PSS column."""
    seed = dict(v)
    for conv, c in (("E", cE), ("B", cB)):
        m_name, d_name = f"m{conv}", f"delta{conv}"
        if m_name not in p or d_name not in p or c == 0:
            continue
        a, b = p[m_name] / c, p[d_name] / c                 # sin d, m cos d
        if m_name in free and d_name in free and abs(a) <= 0.995:
            cs = math.copysign(math.sqrt(1 - a * a), b if b != 0 else 1.0)
            seed[d_name], seed[m_name] = math.atan2(a, cs), max(b / cs, 1e-3)
        elif d_name in free:                 # (or |sin| > 1 with base's network: keep m)
            seed[d_name] = math.atan2(a, b / v[m_name])
    if "KA" in free and "PSS" in target.inputs:
        seed["KA"] = float(target.B[3, list(target.inputs).index("PSS")]) * constants["TA"]
    return seed


def _rotor_seed(seed, base, v, target, constants, point):
    """Add to ``seed`` the rotor angle read off ``A[2][0]`` (also the solver's first guess
    in "solve" mode) and the ``E'q`` giving ``Vt`` (or 1) there."""
    h = v["Vdc"] / 2.0
    cB = eq_row_coefficients(plant_with(base, seed, constants))[1]
    sd = -h * float(target.A[2, 0]) / (cB * v["Vb"]) if cB else 0.5
    delta = math.asin(min(max(sd, 0.02), 0.995))
    seed["delta"] = delta
    seed["Eq"] = _eq_for_vt(plant_with(base, seed, constants), delta,
                            point.get("Vt") or 1.0)


def _state_starts(seed, base, v, plant, constants, point, mode):
    """Starts 1 and 2 (operating point fitted as delta, E'q): the other rotor-angle branch,
    and the literal data's own operating point (the seed's where it has none)."""
    alt = dict(seed, delta=math.pi - seed["delta"])
    alt["Eq"] = _eq_for_vt(plant_with(base, alt, constants), alt["delta"],
                           point.get("Vt") or 1.0)
    literal = dict(v)
    try:
        op = physics.operating_point(plant, point.get("P", 0.8),
                                     **{mode[1]: point.get(mode[1], 1.0)})
        literal["delta"], literal["Eq"] = float(op.x[0]), float(op.x[2])
    except physics.PhysicsError:
        literal["delta"], literal["Eq"] = seed["delta"], seed["Eq"]
    return [alt, literal]


def _spread(seed, names, n):
    """``n`` deterministic quasi-random variations of ``seed`` in the fitted ``names``."""
    if n <= 0:
        return []
    from scipy.stats import qmc
    pts = qmc.Halton(d=len(names), scramble=True, seed=12345).random(n)
    out = []
    for row in pts:
        v = dict(seed)
        for name, q in zip(names, row):
            if name in ("deltaE", "deltaB"):
                v[name] = -math.pi + 2 * math.pi * q
            elif name == "delta":
                v[name] = 0.05 + 1.45 * q
            elif name == "P":
                v[name] = 1.2 * q
            elif name == "Vt":
                v[name] = 0.9 + 0.2 * q
            elif name == "Q":
                v[name] = -0.5 + 1.5 * q
            else:
                v[name] = seed[name] * 2.0 ** (2 * q - 1)
        out.append(v)
    return out


def _eq_for_vt(plant, delta, Vt):
    """``E'q`` with terminal voltage ``Vt`` at angle ``delta`` (1.0 if there is none)."""
    N_inv = physics.network_inverse(plant)
    u = plant.upfc.inputs()

    def f(Eq):
        return physics.electrical(plant, np.array([delta, 0.0, Eq, 0.0]), u, N_inv)[1] - Vt
    try:
        return brentq(f, 0.05, 10.0, xtol=1e-12)
    except ValueError:
        return 1.0


# -- results ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitResult:
    """One target's fitted plant and how well it reproduces the print.

    Attributes
    ----------
    name : str
        The target model's name.
    params : dict
        Every plant parameter (fitted or fixed), the constants read off the print and the
        operating point: ``P``, ``Q``, ``Vt``, ``delta`` (rad), ``delta_deg``, ``Eq``,
        ``Efd``; angles ``deltaE``, ``deltaB`` wrapped to (-pi, pi] with ``_deg`` copies.
    free : tuple
        The fitted parameter names.
    plant : Plant
    op : OperatingPoint
    A, B : ndarray
        The regenerated model, ``B`` in the printed column order.
    table : pandas.DataFrame
        :func:`entry_table`.
    assignment : Assignment
    max_rel, median_rel, rms_rel : float
        Over the non-zero ``fitted`` entries (``kind == "fitted"``), absolute values.
    start : int
        Index of the starting point that won.
    success : bool
        The optimizer's own convergence flag.
    x : tuple
        The solution vector of the least-squares problem it came from (a joint fit: of all
        its targets); :func:`fit_at` and :func:`fit_joint_at` rebuild the fit from it.
    """

    name: str
    params: dict
    free: tuple
    plant: Plant
    op: OperatingPoint
    A: np.ndarray
    B: np.ndarray
    table: pd.DataFrame
    assignment: Assignment
    max_rel: float
    median_rel: float
    rms_rel: float
    start: int
    success: bool
    x: tuple = ()

    def label(self):
        """The assignment in ``printed->ours`` form."""
        return self.assignment.label(self.table.query("matrix == 'B'")
                                     .drop_duplicates("col")["input"].tolist())


@dataclass(frozen=True)
class JointFit:
    """A fit of several targets with some parameters shared.

    ``results``: one :class:`FitResult` per target; ``shared``: the names fitted once for
    all; ``local``: the names fitted per target; ``cost``: sum of squared residuals;
    ``max_rel``, ``median_rel``: over all targets' fitted entries.
    """

    results: tuple
    shared: tuple
    local: tuple
    cost: float
    max_rel: float
    median_rel: float
    x: tuple = ()


def _wrap(a):
    return math.atan2(math.sin(a), math.cos(a))


def _result(target, name, free, values, plant, op, A, B, assignment, constants, start, ok,
            x=()):
    table = entry_table(target, A, B)
    err = table.loc[table["kind"] == "fitted", "rel_err"].abs().to_numpy()
    params = {"xd": plant.machine.xd, "xd1": plant.machine.xd1, "xq": plant.machine.xq,
              "M": plant.machine.M, "D": plant.machine.D, "Td0": plant.machine.Td0,
              "omega0": plant.machine.omega0, "KA": plant.exciter.KA,
              "TA": plant.exciter.TA, "xtE": plant.network.xtE, "xE": plant.network.xE,
              "xB": plant.network.xB, "xBV": plant.network.xBV, "Vb": plant.network.Vb,
              "mE": plant.upfc.mE, "deltaE": _wrap(plant.upfc.deltaE), "mB": plant.upfc.mB,
              "deltaB": _wrap(plant.upfc.deltaB), "Vdc": plant.upfc.Vdc,
              "P": float(op.P), "Q": float(op.Q), "Vt": float(op.Vt),
              "delta": float(op.x[0]), "Eq": float(op.x[2]), "Efd": float(op.x[3])}
    for k in ("deltaE", "deltaB", "delta"):
        params[f"{k}_deg"] = math.degrees(params[k])
    params.update(thevenin(plant))
    return FitResult(name, params, tuple(free), plant, op, A, B, table, assignment,
                     float(err.max()) if err.size else 0.0,
                     float(np.median(err)) if err.size else 0.0,
                     float(np.sqrt(np.mean(err ** 2))) if err.size else 0.0, start, ok,
                     tuple(float(v) for v in x))


# -- fitting ---------------------------------------------------------------------------------
def _check_free(free):
    unknown = [n for n in free if n not in PARAMETERS]
    if unknown:
        raise FitError(f"free parameters: unknown {unknown} (known: {', '.join(PARAMETERS)})")
    if len(set(free)) != len(free):
        raise FitError(f"free parameters: {list(free)} repeats a name")


def fit_joint(targets, base, shared, local, *, points=None, assignments=None, starts=None,
              max_nfev=None, tol=1e-12, bounds=None, spread=N_SPREAD):
    """Fit several printed models at once: ``shared`` parameters common to all, ``local``
    ones (e.g. the operating point and converter settings) per target.

    Parameters
    ----------
    targets : sequence of Model
    base : Plant
        Supplies every parameter that is not free (and the starting values).
    shared, local : sequence of str
        Free parameters from :data:`PARAMETERS`; the operating-point ones (``P``, ``Vt``,
        ``Q``) must be local.
    points : sequence of dict, optional
        Per target, the operating point ``{"P": ..., "Vt": ...}`` (or ``"Q"``): the values
        of the fixed ones and starting values of the free ones; default P = 0.8, Vt = 1.
    assignments : sequence of Assignment, optional
        Per target; default the labelled one.
    starts : sequence of int, optional
        Which of :func:`starting_points` to try (default all); the start of target 0
        sets the shared values.
    max_nfev : int, optional
        Passed to :func:`scipy.optimize.least_squares` (default: its own).
    tol : float
        ``ftol = xtol = gtol``.
    bounds : dict, optional
        ``name -> (lo, hi)`` replacing the default box of a parameter (the defaults only
        keep the plant meaningful: positive reactances, 0 < delta < pi, ...).
    spread : int
        Number of quasi-random starts (see :func:`starting_points`).

    Returns
    -------
    JointFit
    """
    targets = list(targets)
    shared, local = tuple(shared), tuple(local)
    _check_free(shared + local)
    if set(shared) & {"P", "Vt", "Q"}:
        raise FitError("free parameters: P, Vt and Q can only be local")
    points = list(points) if points is not None else [{"P": 0.8, "Vt": 1.0}] * len(targets)
    assignments = list(assignments) if assignments is not None else \
        [labelled_assignment(t) for t in targets]
    free = shared + local
    problem = _JointProblem(targets, base, shared, free, points, assignments)
    per_target = [starting_points(t, base, free, p, a, which=starts, spread=spread)
                  for t, p, a in zip(targets, points, assignments)]
    cost, s, sol, guesses = _best_start(problem, per_target, starts, bounds, tol, max_nfev)
    problem.guesses = guesses
    return _joint_fit(problem, free, shared, local, sol.x, s, bool(sol.success), cost)


def _joint_fit(problem, free, shared, local, x, start, ok, cost):
    results = _joint_results(problem, free, x, start, ok)
    err = np.concatenate([r.table.loc[r.table["kind"] == "fitted", "rel_err"].abs()
                          .to_numpy() for r in results])
    return JointFit(tuple(results), shared, local, cost, float(err.max()),
                    float(np.median(err)), tuple(float(v) for v in x))


def fit_joint_at(targets, base, shared, local, x, *, points=None, assignments=None, start=0,
                 success=True):
    """The :class:`JointFit` of :func:`fit_joint` at a stored solution ``x`` (its
    ``JointFit.x``), without solving: the same plants, models and errors (the cost is
    recomputed). ``start`` and ``success`` are carried over as stored."""
    targets = list(targets)
    shared, local = tuple(shared), tuple(local)
    _check_free(shared + local)
    points = list(points) if points is not None else [{"P": 0.8, "Vt": 1.0}] * len(targets)
    assignments = list(assignments) if assignments is not None else \
        [labelled_assignment(t) for t in targets]
    free = shared + local
    problem = _JointProblem(targets, base, shared, free, points, assignments)
    if any(m[0] == "solve" for m in problem.modes):
        raise FitError("fit_joint_at: only fits with the operating point free (P and Vt or "
                       "Q: no operating-point solve, whose warm start is not stored)")
    x = np.asarray(x, dtype=float)
    if x.shape != (len(problem.names),):
        raise FitError(f"fit_joint_at: x has {x.size} values, the problem {len(problem.names)}")
    f = problem.residuals(x)
    return _joint_fit(problem, free, shared, local, x, start, success, float(f @ f))


def fit_at(target, base, free, x, *, point=None, assignment=None, start=0, success=True):
    """:func:`fit` at a stored solution ``x`` (its ``FitResult.x``; see :func:`fit_joint_at`)."""
    point = dict(point) if point is not None else {"P": 0.8, "Vt": 1.0}
    free = tuple(free)
    shared = tuple(n for n in free if n not in ("P", "Vt", "Q"))
    local = tuple(n for n in free if n in ("P", "Vt", "Q"))
    return fit_joint_at([target], base, shared, local, x, points=[point],
                        assignments=[assignment or labelled_assignment(target)],
                        start=start, success=success).results[0]


class _JointProblem:
    """The least-squares problem of :func:`fit_joint`.

    The vector ``x`` holds the shared parameters, then each target's own, each as
    :func:`_to_x` maps it; ``index[k]`` gives target ``k``'s ``(name, position)`` pairs.
    ``guesses[k]`` is the operating-point solver's warm start for target ``k`` ("solve"
    mode), updated by every evaluation of :meth:`residuals`.
    """

    def __init__(self, targets, base, shared, free, points, assignments):
        self.targets, self.base, self.points, self.assignments = \
            targets, base, points, assignments
        self.modes = [_op_mode(free, p) for p in points]
        self.constants = [read_constants(t) for t in targets]
        names_local = [[n for n in _internal(free, mode) if n not in shared]
                       for mode in self.modes]
        self.names = list(shared) + [n for nl in names_local for n in nl]
        self.n_shared = len(shared)
        self.index = _positions(shared, names_local)
        self.fixed = [_start_values(base, p) for p in points]
        self.size = [t.A.size + t.B.size for t in targets]
        self.guesses = [None] * len(targets)

    def unpack(self, x):
        """Each target's parameter values at ``x``."""
        return [dict(self.fixed[k], **{n: _from_x(n, x[i]) for n, i in self.index[k]})
                for k in range(len(self.targets))]

    def evaluate(self, k, values):
        """:func:`_evaluate` for target ``k``, from its current warm start."""
        return _evaluate(self.targets[k], self.base, values, self.points[k], self.modes[k],
                         self.constants[k], self.assignments[k], self.guesses[k])

    def residuals(self, x):
        """Every target's residuals at ``x``, stacked (:data:`_FAILED` for a target
        without an operating point)."""
        out = []
        for k, values in enumerate(self.unpack(x)):
            ev = self.evaluate(k, values)
            if ev is None:
                out.append(np.full(self.size[k], _FAILED))
                continue
            if self.modes[k][0] == "solve":             # warm start of the next solve
                self.guesses[k] = (float(ev[1].x[0]), float(ev[1].x[2]))
            out.append(residuals(self.targets[k], ev[2], ev[3]))
        return np.concatenate(out)

    def start(self, per_target, s, lo, hi):
        """``x`` at start ``s`` (the shared values from target 0's start), inside the
        bounds; the warm starts reset to that start's rotor angle and ``E'q``."""
        self.guesses = [(per_target[k][s]["delta"], per_target[k][s]["Eq"])
                        if self.modes[k][0] == "solve" else None
                        for k in range(len(self.targets))]
        x0 = np.empty(len(self.names))
        for k in range(len(self.targets)):
            for n, i in self.index[k]:
                if k == 0 or i >= self.n_shared:
                    x0[i] = _to_x(n, per_target[k][s][n])
        return np.clip(x0, lo + 1e-12, hi - 1e-12)


def _positions(shared, names_local):
    """Per target, its ``(name, position in x)`` pairs: the shared names, then its own."""
    index = []
    pos = len(shared)
    for nl in names_local:
        index.append([(n, i) for i, n in enumerate(shared)] +
                     [(n, pos + i) for i, n in enumerate(nl)])
        pos += len(nl)
    return index


def _best_start(problem, per_target, starts, bounds, tol, max_nfev):
    """Solve from each chosen start; ``(cost, start, solution, warm starts)`` of the
    cheapest (the first of equal ones)."""
    n_starts = min(len(s) for s in per_target)
    chosen = list(range(n_starts)) if starts is None else [s for s in starts if s < n_starts]
    lo, hi = _x_bounds(problem.names, bounds)
    best = None
    for s in chosen:
        x0 = problem.start(per_target, s, lo, hi)
        f0 = problem.residuals(x0)
        if not np.all(np.isfinite(f0)) or np.any(f0 == _FAILED):
            continue                      # no operating point here: not a usable start
        sol = least_squares(problem.residuals, x0, bounds=(lo, hi), method="trf",
                            x_scale=1.0, ftol=tol, xtol=tol, gtol=tol, max_nfev=max_nfev)
        cost = float(sol.fun @ sol.fun)
        if best is None or cost < best[0] - 1e-15:
            best = (cost, s, sol, list(problem.guesses))
    if best is None:
        raise FitError("no starting point has an operating point")
    return best


def _joint_results(problem, free, x, start, ok):
    """One :class:`FitResult` per target at the solution ``x``."""
    results = []
    for k, values in enumerate(problem.unpack(x)):
        target = problem.targets[k]
        ev = problem.evaluate(k, values)
        if ev is None:
            raise FitError(f"{target.name}: the fitted plant has no operating point")
        plant, op, A, B = ev
        results.append(_result(target, target.name, free, values, plant, op, A, B,
                               problem.assignments[k], problem.constants[k], start, ok, x))
    return results


def fit(target, base, free, *, point=None, assignment=None, starts=None, max_nfev=None,
        tol=1e-12, bounds=None, spread=N_SPREAD):
    """Fit one printed model (see :func:`fit_joint`, of which this is the one-target case).

    Parameters
    ----------
    target : Model
    base : Plant
    free : sequence of str
        Free parameters from :data:`PARAMETERS`.
    point : dict, optional
        ``{"P": ..., "Vt": ...}`` or with ``"Q"``; default P = 0.8, Vt = 1.
    assignment : Assignment, optional
        Default: the printed labels (:func:`labelled_assignment`).

    Returns
    -------
    FitResult
        With ``start`` the winning start and the cost available as ``rms_rel``.

    Examples
    --------
    >>> import math
    >>> from pipeline.physics.plant import (Machine, Exciter, Network, Upfc, Plant,
    ...                               operating_point, linearize)
    >>> plant = Plant(Machine(1.0, 0.3, 0.6, 5.044, 8.0), Exciter(100.0, 0.01),
    ...               Network(0.1, 0.1, 0.1, 0.3), Upfc(0.4, -1.4, 0.1, -1.2))
    >>> target = linearize(plant, operating_point(plant, 0.9, Vt=1.02)).to_model("t")
    >>> res = fit(target, plant, ["P", "Vt", "mE", "deltaE"], starts=[0])
    >>> bool(res.max_rel < 1e-9), round(res.params["P"], 6), round(res.params["Vt"], 6)
    (True, 0.9, 1.02)
    """
    point = dict(point) if point is not None else {"P": 0.8, "Vt": 1.0}
    free = tuple(free)
    shared = tuple(n for n in free if n not in ("P", "Vt", "Q"))
    local = tuple(n for n in free if n in ("P", "Vt", "Q"))
    joint = fit_joint([target], base, shared, local, points=[point],
                      assignments=[assignment or labelled_assignment(target)],
                      starts=starts, max_nfev=max_nfev, tol=tol, bounds=bounds,
                      spread=spread)
    return joint.results[0]


# -- assignment search ------------------------------------------------------------------------
@dataclass(frozen=True)
class Search:
    """The outcome of :func:`search_assignments`.

    Attributes
    ----------
    ranking : pandas.DataFrame
        One row per assignment, best first: ``assignment`` (label), ``labelled`` (bool),
        ``screen_rms``, ``screen_max`` (relative errors after the short screening fit),
        ``refined_rms``, ``refined_max``, ``refined_median`` (NaN if not refined).
    best, labelled : FitResult
        The best refined fit and the fit with the printed labels (fully refined).
    gain : float
        ``labelled.rms_rel / best.rms_rel`` (1: the labels are as good as any).
    """

    ranking: pd.DataFrame
    best: FitResult
    labelled: FitResult
    gain: float


def _screen(target, base, free, point, assignments, max_nfev, bounds):
    """Short seed-only fits of several assignments: ``[(rms, max), ...]``."""
    out = []
    for a in assignments:
        try:
            r = fit(target, base, free, point=point, assignment=a, starts=[0],
                    max_nfev=max_nfev, tol=1e-8, bounds=bounds)
            out.append((r.rms_rel, r.max_rel))
        except FitError:
            out.append((math.inf, math.inf))
    return out


def search_assignments(target, base, free, *, point=None, refine=3, screen_free=None,
                       screen_nfev=15, workers=1, bounds=None, candidates=None):
    """Try every column assignment (:func:`all_assignments`) and rank them.

    Each assignment gets a short screening fit of ``screen_free`` from its own seed
    (start 0 of :func:`starting_points`, at most ``screen_nfev`` iterations); the
    ``refine`` best and the labelled one are then fitted fully (all of ``free``, every
    starting point).

    Parameters
    ----------
    target : Model
    base : Plant
    free : sequence of str
    point : dict, optional
    refine : int
        How many of the best screened assignments to refit fully.
    screen_free : sequence of str, optional
        The parameters of the screening fits; default the operating point and converter
        settings in ``free`` (these are what a relabelling moves; the machine and network
        are then refined only for the short list).
    screen_nfev : int
    workers : int
        Processes for the screening (via :func:`pipeline.runtime.parallel.in_parallel`).
    bounds : dict, optional
        As in :func:`fit_joint`.
    candidates : sequence of Assignment, optional
        Search only these (the labelled one is always added, first); default all 384.

    Returns
    -------
    Search
    """
    point = dict(point) if point is not None else {"P": 0.8, "Vt": 1.0}
    cands = all_assignments(target)
    if candidates is not None:
        cands = [cands[0]] + [a for a in candidates if a != cands[0]]
    if screen_free is None:
        screen_free = [n for n in free if n in ("P", "Vt", "Q") + _UPFC[:4]]
    screened = _screen_all(target, base, tuple(screen_free), point, cands, screen_nfev,
                           bounds, workers)
    order = sorted(range(len(cands)), key=lambda i: (screened[i][0], i))
    refined = _refine(target, base, free, point, cands, sorted(set(order[:refine]) | {0}),
                      bounds)
    ranking = _ranking(target, cands, screened, refined)
    best = min(refined.values(), key=lambda r: r.rms_rel)
    labelled = refined[0]
    gain = labelled.rms_rel / best.rms_rel if best.rms_rel > 0 else math.inf
    return Search(ranking, best, labelled, gain)


def _screen_all(target, base, free, point, cands, max_nfev, bounds, workers):
    """:func:`_screen` of every candidate, in ``workers`` processes (candidate ``i`` in
    chunk ``i % workers``), in the candidates' order."""
    if workers <= 1:
        return _screen(target, base, free, point, cands, max_nfev, bounds)
    from pipeline.runtime.parallel import in_parallel
    chunks = [cands[i::workers] for i in range(workers)]
    parts = in_parallel(_screen, [(target, base, free, point, c, max_nfev, bounds)
                                  for c in chunks])
    screened = [None] * len(cands)
    for i, part in enumerate(parts):
        for k, v in enumerate(part):
            screened[i + k * workers] = v
    return screened


def _refine(target, base, free, point, cands, todo, bounds):
    """Full fits of the candidates ``todo`` (indices): ``{index: FitResult}``, without
    those that cannot be fitted."""
    refined = {}
    for i in todo:
        try:
            refined[i] = fit(target, base, free, point=point, assignment=cands[i],
                             bounds=bounds)
        except FitError:
            pass
    return refined


def _ranking(target, cands, screened, refined):
    """The ranking table of :class:`Search`: refined fits first (best first), then by
    screening error."""
    labels = list(target.inputs)
    rows = []
    for i, a in enumerate(cands):
        r = refined.get(i)
        rows.append({"assignment": a.label(labels), "labelled": i == 0,
                     "screen_rms": screened[i][0], "screen_max": screened[i][1],
                     "refined_rms": r.rms_rel if r else math.nan,
                     "refined_max": r.max_rel if r else math.nan,
                     "refined_median": r.median_rel if r else math.nan})
    ranking = pd.DataFrame(rows)
    ranking["_key"] = ranking["refined_rms"].fillna(np.inf)
    return ranking.sort_values(["_key", "screen_rms"], kind="stable") \
        .drop(columns="_key").reset_index(drop=True)
