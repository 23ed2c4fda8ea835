"""Linear models of an ANDES case with a UPFC's inputs:
``dx/dt = A x + B u``, ``z = C x + D u`` around the initialized operating point.

ANDES writes its DAE as ``T dx/dt = f(x, y)``, ``0 = g(x, y)``; our UPFC's inputs are
algebraic variables with equations ``u0 − u = 0`` (:mod:`pipeline.physics.grid.upfc_model`),
so with ``e_u`` their unit columns in ``g``:

    A = T⁻¹ (f_x − f_y g_y⁻¹ g_x),   B = T⁻¹ (0 − f_y g_y⁻¹ e_u),

from ANDES's own Jacobians (states with a zero time constant are folded into the algebraic
set, as ANDES's eigenvalue routine does). The algebraic response ``δy = −g_y⁻¹(g_x δx +
e_u δu)`` gives the outputs: bus voltages and angles, bus frequency deviations
(``dθ/dt / ω0``, without the feed-through of input rates), active power of lines (the UPFC's
series source included on its line), and any state (rotor speeds).

:func:`fd_input_columns` checks B independently: it perturbs the input's set-point, solves
ANDES's algebraic equations again at the same state (Newton on ANDES's residuals) and takes
central differences of ANDES's ``f``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from pipeline.control.model import Model
from pipeline.physics.grid.errors import GridError

__all__ = ["GridLinearization", "linearize_case", "linear_model", "state_names", "eliminate",
           "upfc_inputs", "fd_input_columns", "fd_output_columns", "INPUT_VARS"]

INPUT_VARS = ("mE", "dE", "mB", "dB")
UPFC_MODELS = ("UPFC",)


@dataclass(frozen=True)
class GridLinearization:
    """A case's linear model: ``model`` (A, B, state and input names) and outputs."""

    model: Model
    C: np.ndarray
    D: np.ndarray
    outputs: tuple
    x0: np.ndarray                # the operating point's states (ANDES order, kept states)
    seconds: float                # time to build (Jacobians → A, B, C)
    extra: dict = field(default_factory=dict)

    @property
    def A(self):
        return self.model.A

    @property
    def B(self):
        return self.model.B

    def mode(self, f_hz, tol=0.15):
        """The eigenvalue of A whose frequency is nearest ``f_hz`` (within ``tol`` Hz)."""
        mu = np.linalg.eigvals(self.A)
        mu = mu[mu.imag > 0]
        k = np.argmin(np.abs(mu.imag / (2 * math.pi) - f_hz))
        if abs(mu[k].imag / (2 * math.pi) - f_hz) > tol:
            raise GridError(f"no mode within {tol} Hz of {f_hz} Hz")
        return mu[k]

    def controllability(self, mu):
        """|wᵀ b| of mode ``mu`` (left eigenvector w normalized with its right one, wᵀv = 1)
        for each input: the modal controllability. Returns ``{input: value}``."""
        lam, W, V = _eig_lr(self.A)
        k = np.argmin(np.abs(lam - mu))
        w = W[:, k] / (W[:, k] @ V[:, k])
        return {name: float(abs(w @ self.B[:, j])) for j, name in enumerate(self.model.inputs)}


def _eig_lr(A):
    import scipy.linalg as sla
    lam, W, V = sla.eig(A, left=True, right=True)
    return lam, W.conj(), V


def _csc(m):
    """kvxopt spmatrix -> scipy csc."""
    I, J, V = np.array(m.I).ravel(), np.array(m.J).ravel(), np.array(m.V).ravel()
    return sp.csc_matrix((V, (I, J)), shape=m.size)


def state_names(ss):
    """State names ``"GENROU 1 omega"`` (model, device idx, variable), in ANDES's order."""
    names = [None] * ss.dae.n
    for mname, mdl in ss.models.items():
        if mdl.n == 0:
            continue
        for var in mdl.states.values():
            for i, addr in enumerate(np.asarray(var.a, dtype=int)):
                names[addr] = f"{mname} {mdl.idx.v[i]} {var.name}"
    return names


def upfc_inputs(ss):
    """``[(name, y address)]`` of every UPFC input (``"UPFC_1 mE"`` …), devices in order."""
    out = []
    for mname in UPFC_MODELS:
        mdl = ss.models.get(mname)
        if mdl is None or mdl.n == 0:
            continue
        for i, idx in enumerate(mdl.idx.v):
            for var in INPUT_VARS:
                out.append((f"{idx} {var}", int(getattr(mdl, var).a[i])))
    return out


def _jacobians(ss):
    ss.j_update(models=ss.exist.pflow_tds)
    dae = ss.dae
    return _csc(dae.fx), _csc(dae.fy), _csc(dae.gx), _csc(dae.gy), np.asarray(dae.Tf, float)


def _reduce(fx, fy, gx, gy, Tf, input_rows, gy_tol):
    """ANDES's reduction of its eigenvalue routine (``EIG.calc_As``), step by step, with the
    input columns carried along: zero-Tf states folded into the algebraic set (after the
    algebraic variables), dead algebraic rows (norm < ``gy_tol``) removed, their state
    couplings kept as constraints ``0 = C δx``, dead columns regularized, the Schur
    complement, then the constraints used to drop one dependent state each (ANDES's pivot:
    the largest unused coefficient)."""
    n, m = fx.shape[0], gy.shape[0]
    J = sp.bmat([[fx, fy], [gx, gy]], format="csr")
    diff = np.flatnonzero(Tf != 0)
    zero = np.flatnonzero(Tf == 0)
    alg = np.concatenate([n + np.arange(m), zero])          # ANDES's order: y, then zero-Tf x
    JAA = J[alg][:, alg].tocsr()
    JAD = J[alg][:, diff].tocsr()
    rown = np.sqrt(np.asarray(JAA.multiply(JAA).sum(axis=1)).ravel())
    dead = np.flatnonzero(rown < gy_tol)
    Cc = None
    if len(dead):
        gxn = np.sqrt(np.asarray(JAD[dead].multiply(JAD[dead]).sum(axis=1)).ravel())
        coupled = dead[gxn >= gy_tol]
        if len(coupled):
            Cc = JAD[coupled].toarray()
    alive = np.setdiff1d(np.arange(len(alg)), dead)
    JAA = JAA[alive][:, alive].tolil()
    coln = np.sqrt(np.asarray(JAA.tocsc().multiply(JAA.tocsc()).sum(axis=0)).ravel())
    for j in np.flatnonzero(coln < gy_tol):
        JAA[j, j] = 1.0
    full_alive = alg[alive]
    pos = {int(a - n): i for i, a in enumerate(full_alive) if a >= n}   # y address -> row
    Eu = np.zeros((len(alive), len(input_rows)))
    for k, a in enumerate(input_rows):
        Eu[pos[a], k] = 1.0
    lu = spla.splu(JAA.tocsc())
    XD = lu.solve(JAD[alive].toarray())
    XU = lu.solve(Eu)
    JDD = J[diff][:, diff].toarray()
    JDA = J[diff][:, full_alive]
    iT = 1.0 / Tf[diff]
    A = iT[:, None] * (JDD - JDA @ XD)
    B = iT[:, None] * (-(JDA @ XU))
    R = np.eye(len(diff))
    kept = diff
    if Cc is not None:
        dep, used = [], set()
        for row in np.abs(Cc):
            for piv in np.argsort(-row):           # as ANDES (same sort, same ties)
                if piv not in used and row[piv] > 0:
                    dep.append(int(piv))
                    used.add(int(piv))
                    break
        dep = np.array(dep, dtype=int)
        free = np.setdiff1d(np.arange(len(diff)), dep)
        R = np.zeros((len(diff), len(free)))
        R[free, np.arange(len(free))] = 1.0
        R[dep] = -np.linalg.solve(Cc[:, dep], Cc[:, free])
        A, B = A[free] @ R, B[free]
        kept = diff[free]
    return dict(A=A, B=B, R=R, pos=pos, XD=XD, XU=XU, kept=kept, n_zero_Tf=int(len(zero)),
                n_dead=int(len(dead)), n_constraints=0 if Cc is None else int(len(Cc)))


def _line_power(ss, line, y):
    """Active power into ``line`` at its bus1 (pu), the UPFC's series source included,
    as a function of the algebraic vector ``y``."""
    L = ss.Line
    k = L.idx.v.index(line)
    if L.tap.v[k] != 1.0 or L.phi.v[k] != 0.0:
        raise GridError(f"line {line!r}: outputs of transformers with a tap are not supported")
    b1, b2 = L.bus1.v[k], L.bus2.v[k]
    a1, v1 = int(ss.Bus.a.a[ss.Bus.idx.v.index(b1)]), int(ss.Bus.v.a[ss.Bus.idx.v.index(b1)])
    a2, v2 = int(ss.Bus.a.a[ss.Bus.idx.v.index(b2)]), int(ss.Bus.v.a[ss.Bus.idx.v.index(b2)])
    ysr = 1.0 / (L.r.v[k] + 1j * L.x.v[k])
    ysh = L.g.v[k] / 2 + L.g1.v[k] + 1j * (L.b.v[k] / 2 + L.b1.v[k])
    series = []
    for mname in UPFC_MODELS:
        mdl = ss.models.get(mname)
        if mdl is None:
            continue
        for i in range(mdl.n):
            if mdl.line.v[i] == line:
                series.append((mdl, i))

    def power(yv):
        V1 = yv[v1] * np.exp(1j * yv[a1])
        V2 = yv[v2] * np.exp(1j * yv[a2])
        VB = 0.0
        for mdl, i in series:
            th = yv[int(mdl.thB.a[i])]
            VB = VB + mdl.se.v[i] * yv[int(mdl.mB.a[i])] * mdl.Vdc.v[i] / 2 * np.exp(1j * th)
        i1 = (V1 - V2 - VB) * ysr + V1 * ysh
        return float((V1 * np.conj(i1)).real)

    return power, [a1, v1, a2, v2] + [int(m.mB.a[i]) for m, i in series] + \
        [int(m.thB.a[i]) for m, i in series]


def linearize_case(ss, *, name="grid", lines=(), buses=None, speeds=True, devices=True,
                   location=""):
    """The linear model of an initialized case ``ss`` (see the module's notes).

    Outputs (rows of C, D): ``"Bus B v"``, ``"Bus B a"``, ``"Bus B f"`` (pu frequency
    deviation) for each bus in ``buses`` (default: all), ``"Line L P"`` for each line in
    ``lines``, ``"GENROU g omega"``-style rows for the rotor speeds (``speeds``), and each
    UPFC's squared converter currents and DC-link power ``"UPFC_1 iE2"``, ``"… iB2"``,
    ``"… pdc"``
    (``devices``).
    """
    t0 = time.perf_counter()
    fx, fy, gx, gy, Tf = _jacobians(ss)
    n, m = fx.shape[0], gy.shape[0]
    names = state_names(ss)
    inputs = upfc_inputs(ss)
    red = _reduce(fx, fy, gx, gy, Tf, [a for _, a in inputs], ss.EIG.config.gy_tol)
    A, B, R, pos = red["A"], red["B"], red["R"], red["pos"]
    XD, XU = red["XD"], red["XU"]

    def yrow(addr):
        """(C, D) of algebraic variable ``addr`` on the kept states."""
        if addr not in pos:
            raise GridError(f"output {ss.dae.y_name[addr]!r} is a dead algebraic variable")
        return -XD[pos[addr]] @ R, -XU[pos[addr]]

    out_names, Crows, Drows = [], [], []
    w0 = 2 * math.pi * ss.config.freq
    bus_list = list(ss.Bus.idx.v) if buses is None else list(buses)
    for b in bus_list:
        k = ss.Bus.idx.v.index(b)
        for tag, var in (("v", ss.Bus.v), ("a", ss.Bus.a)):
            c, d = yrow(int(var.a[k]))
            out_names.append(f"Bus {b} {tag}")
            Crows.append(c)
            Drows.append(d)
            if tag == "a":               # dθ/dt / ω0 (input rates not fed through)
                out_names.append(f"Bus {b} f")
                Crows.append(c @ A / w0)
                Drows.append(c @ B / w0)
    y0 = np.array(ss.dae.y, dtype=float)
    for line in lines:
        power, addrs = _line_power(ss, line, y0)
        grad = np.zeros(XD.shape[0])
        for a in addrs:
            h = 1e-6 * max(1.0, abs(y0[a]))
            yp, ym = y0.copy(), y0.copy()
            yp[a] += h
            ym[a] -= h
            grad[pos[a]] = (power(yp) - power(ym)) / (2 * h)
        c = -(grad @ XD) @ R
        d = -(grad @ XU)
        out_names.append(f"Line {line} P")
        Crows.append(c)
        Drows.append(d)
    up = ss.models.get("UPFC")
    if devices and up is not None:
        for i, idx in enumerate(up.idx.v):
            for var in ("iE2", "iB2", "pdc"):
                c, d = yrow(int(getattr(up, var).a[i]))
                out_names.append(f"{idx} {var}")
                Crows.append(c)
                Drows.append(d)
    kept = [names[i] for i in red["kept"]]
    if speeds:
        for i, s in enumerate(kept):
            if s.endswith(" omega"):
                row = np.zeros(len(kept))
                row[i] = 1.0
                out_names.append(s)
                Crows.append(row)
                Drows.append(np.zeros(len(inputs)))
    C = np.array(Crows).reshape(len(Crows), len(kept))
    D = np.array(Drows).reshape(len(Drows), len(inputs))
    model = Model(name, A, B, tuple(kept), tuple(n_ for n_, _ in inputs),
                  location or "linearized from ANDES's Jacobians (pipeline.physics.grid)")
    x0 = np.array(ss.dae.x, dtype=float)[red["kept"]]
    return GridLinearization(model, C, D, tuple(out_names), x0, time.perf_counter() - t0,
                             {k: red[k] for k in ("n_zero_Tf", "n_dead", "n_constraints")})


def linear_model(ss, name="grid", **kw):
    """The :class:`~pipeline.control.model.Model` (A, B, states, inputs) of ``ss``."""
    return linearize_case(ss, name=name, **kw).model


def _newton(ss, x, y, tol=1e-12, max_iter=20):
    """ANDES's residuals ``(f, g, y)`` at state ``x`` with the algebraic equations solved
    for ``y`` (Newton on ANDES's ``g`` and ``g_y``, from ``y``)."""
    dae, models = ss.dae, ss.exist.pflow_tds

    def residuals(yv):
        dae.x[:] = x
        dae.y[:] = yv
        ss.vars_to_models()
        ss.TDS.fg_update(models)
        return np.array(dae.f, float), np.array(dae.g, float)

    y = np.array(y, float)
    for _ in range(max_iter):
        f, g = residuals(y)
        if np.max(np.abs(g)) < tol:
            return f, g, y
        ss.j_update(models)
        y = y - spla.spsolve(_csc(dae.gy), g)
    raise GridError("the algebraic equations did not converge (Newton)")


def _restore(ss, x0, y0):
    _newton(ss, x0, y0)
    ss.j_update(ss.exist.pflow_tds)


def fd_input_columns(ss, h=1e-6):
    """B by central differences of ANDES's residuals: for each UPFC input, its set-point
    ``u0 ± h`` (the parameter ``mE0`` …), the algebraic equations solved again at the same
    state by Newton's method on ANDES's ``g``, and ``T⁻¹ (f⁺ − f⁻) / 2h``. Leaves ``ss`` at
    its operating point. Needs a case without zero time constants."""
    dae = ss.dae
    Tf = np.asarray(dae.Tf, float)
    if np.any(Tf == 0):
        raise GridError("fd_input_columns: the case has states with zero time constants")
    x0, y0 = np.array(dae.x, float), np.array(dae.y, float)
    cols = []
    for mname in UPFC_MODELS:
        mdl = ss.models.get(mname)
        if mdl is None or mdl.n == 0:
            continue
        for i in range(mdl.n):
            for var in INPUT_VARS:
                par = getattr(mdl, var + "0")
                base = par.v[i]
                fs = []
                for s in (h, -h):
                    par.v[i] = base + s
                    fs.append(_newton(ss, x0, y0)[0])
                par.v[i] = base
                cols.append((fs[0] - fs[1]) / (2 * h) / Tf)
    _restore(ss, x0, y0)
    return np.array(cols).T


def fd_output_columns(ss, lin, states, h=1e-6):
    """Columns of C for the bus-voltage (``Bus B v``/``a``), line-power and UPFC outputs of
    ``lin`` by central differences: the state ``states[k]`` moved by ``±h``, ANDES's
    algebraic equations solved again, the outputs evaluated. Returns ``(rows, C_fd)`` with
    ``rows`` the indices of those outputs in ``lin.outputs``. Leaves ``ss`` as it was."""
    dae = ss.dae
    x0, y0 = np.array(dae.x, float), np.array(dae.y, float)
    names = state_names(ss)
    rows, funcs = [], []
    for r, out in enumerate(lin.outputs):
        parts = out.rsplit(" ", 1)
        if out.startswith("Bus ") and parts[1] in ("v", "a"):
            b = parts[0][4:]
            k = [str(i) for i in ss.Bus.idx.v].index(b)
            addr = int((ss.Bus.v if parts[1] == "v" else ss.Bus.a).a[k])
            funcs.append(lambda yv, addr=addr: yv[addr])
            rows.append(r)
        elif out.startswith("Line ") and parts[1] == "P":
            funcs.append(_line_power(ss, parts[0][5:], y0)[0])
            rows.append(r)
        elif parts[1] in ("iE2", "iB2", "pdc") and "UPFC" in ss.models and \
                parts[0] in ss.UPFC.idx.v:
            addr = int(getattr(ss.UPFC, parts[1]).a[ss.UPFC.idx.v.index(parts[0])])
            funcs.append(lambda yv, addr=addr: yv[addr])
            rows.append(r)
    C = np.zeros((len(rows), len(states)))
    for j, s in enumerate(states):
        a = names.index(s)
        vals = []
        for sign in (1, -1):
            x = x0.copy()
            x[a] += sign * h
            y = _newton(ss, x, y0)[2]
            vals.append(np.array([fn(y) for fn in funcs]))
        C[:, j] = (vals[0] - vals[1]) / (2 * h)
    _restore(ss, x0, y0)
    return rows, C


def eliminate(model, keep):
    """``model`` with every state not in ``keep`` made algebraic (its derivative set to 0
    and solved for: ``A11 − A12 A22⁻¹ A21``, ``B1 − A12 A22⁻¹ B2``), the kept states in
    ``keep``'s order. Exact in the limit of fast eliminated states (e.g. GENROU's
    sub-transient circuits with negligible time constants, which is how GENROU stands in
    for the one-axis machine)."""
    names = list(model.states)
    missing = [k for k in keep if k not in names]
    if missing:
        raise GridError(f"eliminate: no state {missing[0]!r}")
    k = [names.index(s) for s in keep]
    f = [i for i in range(len(names)) if i not in k]
    A, B = model.A, model.B
    X = np.linalg.solve(A[np.ix_(f, f)], np.hstack([A[np.ix_(f, k)], B[f]]))
    Ar = A[np.ix_(k, k)] - A[np.ix_(k, f)] @ X[:, :len(k)]
    Br = B[k] - A[np.ix_(k, f)] @ X[:, len(k):]
    return Model(model.name, Ar, Br, tuple(keep), model.inputs, model.location)
