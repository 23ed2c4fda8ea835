"""The nonlinear run of :func:`pipeline.physics.nonlinear.simulate` as one compiled loop (numba).

Same arithmetic as the Python reference path (:func:`pipeline.physics.nonlinear.simulate` with
``compiled=False``), which the tests compare it with: sampled control held over each step,
classical RK4 substeps (the field voltage clamped to its limits after each), the network as two precomputed rows of ``N⁻¹`` that give the
terminal current. Compiled once per fresh clone (cached beside this module).
"""
from __future__ import annotations

import math

import numpy as np

from pipeline.runtime.jit_cache import ensure_cache

_CACHE = ensure_cache(__file__)    # False: no writable cache folder (said in one line)

from numba import njit  # noqa: E402  (after ensure_cache sets NUMBA_CACHE_DIR)

# indices into the parameter vector
XD, XD1, XQ, TD0, M, D, OMEGA0, KA, TA, EFD_MIN, EFD_MAX, VB, HALF, HAS_UPFC, PM, VREF = range(16)


@njit(cache=_CACHE)
def _field(p, x, u, pss, rows, terminal, out):
    delta, w, Eq, Efd = x[0], x[1], x[2], x[3]
    if terminal:
        Pe, Vt, i_d = 0.0, 0.0, Eq / p[XD1]
    else:
        r1 = -Eq
        r2 = r3 = r4 = r5 = 0.0
        if p[HAS_UPFC] > 0.0:
            r2 = u[0] * p[HALF] * math.cos(u[1])
            r3 = u[0] * p[HALF] * math.sin(u[1])
            r4 = u[2] * p[HALF] * math.cos(u[3])
            r5 = u[2] * p[HALF] * math.sin(u[3])
        r4 += p[VB] * math.sin(delta)
        r5 += p[VB] * math.cos(delta)
        i_d = rows[0, 1] * r1 + rows[0, 2] * r2 + rows[0, 3] * r3 + rows[0, 4] * r4 + rows[0, 5] * r5
        i_q = rows[1, 1] * r1 + rows[1, 2] * r2 + rows[1, 3] * r3 + rows[1, 4] * r4 + rows[1, 5] * r5
        v_d = p[XQ] * i_q
        v_q = Eq - p[XD1] * i_d
        Pe = v_d * i_d + v_q * i_q
        Vt = math.sqrt(v_d * v_d + v_q * v_q)
    efd = min(max(Efd, p[EFD_MIN]), p[EFD_MAX])
    dEfd = (p[KA] * (p[VREF] - Vt + pss) - Efd) / p[TA]
    if (Efd >= p[EFD_MAX] and dEfd > 0.0) or (Efd <= p[EFD_MIN] and dEfd < 0.0):
        dEfd = 0.0
    out[0] = p[OMEGA0] * w
    out[1] = (p[PM] - Pe - p[D] * w) / p[M]
    out[2] = (efd - Eq - (p[XD] - p[XD1]) * i_d) / p[TD0]
    out[3] = dEfd


@njit(cache=_CACHE)
def run(p, rows_healthy, rows_fault, fault_kind, k_on, k_off, x_op, u_op, gains, S, has_S,
        band, hyst, dwell, at_point, which, low, high, n, step, n_sub):
    """Integrate ``n`` controller steps (the fault on steps ``k_on <= k < k_off``); returns
    states, modes and input deviations. ``band`` and ``hyst``: the dead band and hysteresis
    times ``max|S|``; ``dwell``: the minimum dwell in samples."""
    m = which.size
    X = np.empty((n + 1, 4))
    sig = np.ones(n + 1, dtype=np.int64)
    DU = np.zeros((n + 1, m))
    X[0] = x_op
    run_from(p, rows_healthy, rows_fault, fault_kind, k_on, k_off, x_op, u_op, gains, S,
             has_S, band, hyst, dwell, at_point, which, low, high, n, step, n_sub,
             X, sig, DU, 0, 1, -1000000000, -1.0)
    return X, sig, DU


@njit(cache=_CACHE)
def run_from(p, rows_healthy, rows_fault, fault_kind, k_on, k_off, x_op, u_op, gains, S,
             has_S, band, hyst, dwell, at_point, which, low, high, n, step, n_sub,
             X, sig, DU, k_start, previous, last, slip):
    """:func:`run` continued from sample ``k_start`` into the arrays ``X``, ``sig``, ``DU``
    (``X[k_start]`` the state there, ``previous`` and ``last`` the controller's mode and
    the sample of its last change of mode). With ``slip > 0`` the run stops after the
    first sample with ``|δ − δ₀| >= slip`` (or a non-finite angle). Returns the number of
    samples of ``X`` filled (``n + 1`` when the run reached the horizon)."""
    m = which.size
    x = X[k_start].copy()
    h = step / n_sub
    k1, k2, k3, k4 = np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    y, dx, u, du = np.empty(4), np.empty(4), np.empty(4), np.empty(m)
    for k in range(k_start, n):
        for i in range(4):
            dx[i] = x[i] - x_op[i]
        mode = 1
        if has_S:
            g, size = 0.0, 0.0
            for i in range(4):
                size += dx[i] * dx[i]
                for j in range(4):
                    g += dx[i] * S[i, j] * dx[j]
            threshold = band - hyst if previous == 2 else band + hyst
            mode = 1 if (size <= at_point or g <= threshold * size) else 2
            if mode != previous and k - last < dwell:
                mode = previous
            if mode != previous:
                last = k
            previous = mode
        for i in range(m):
            acc = 0.0
            for j in range(4):
                acc -= gains[mode - 1, i, j] * dx[j]
            du[i] = min(max(acc, low[i]), high[i])
        for i in range(4):
            u[i] = u_op[i]
        pss = 0.0
        for i in range(m):
            if which[i] == 4:
                pss += du[i]
            else:
                u[which[i]] += du[i]
        on = k_on <= k < k_off
        rows = rows_fault if (on and fault_kind == 1) else rows_healthy
        terminal = on and fault_kind == 2
        for _ in range(n_sub):
            _field(p, x, u, pss, rows, terminal, k1)
            for i in range(4):
                y[i] = x[i] + 0.5 * h * k1[i]
            _field(p, y, u, pss, rows, terminal, k2)
            for i in range(4):
                y[i] = x[i] + 0.5 * h * k2[i]
            _field(p, y, u, pss, rows, terminal, k3)
            for i in range(4):
                y[i] = x[i] + h * k3[i]
            _field(p, y, u, pss, rows, terminal, k4)
            for i in range(4):
                x[i] = x[i] + (h / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            x[3] = min(max(x[3], p[EFD_MIN]), p[EFD_MAX])      # windup-free: never past
        X[k + 1] = x
        sig[k] = mode
        for i in range(m):
            DU[k, i] = du[i]
        if slip > 0.0 and not abs(x[0] - x_op[0]) < slip:
            return k + 2
    sig[n] = sig[n - 1]
    for i in range(m):
        DU[n, i] = DU[n - 1, i]
    return n + 1


def parameters(plant, op):
    """The parameter vector of :func:`run`."""
    mc, e, nw = plant.machine, plant.exciter, plant.network
    half = plant.upfc.Vdc / 2.0 if plant.upfc is not None else 0.0
    return np.array([mc.xd, mc.xd1, mc.xq, mc.Td0, mc.M, mc.D, mc.omega0, e.KA, e.TA,
                     e.Efd_min, e.Efd_max, nw.Vb, half, float(plant.upfc is not None),
                     op.Pm, op.Vref], dtype=float)


def current_rows(N_inv):
    """The rows of ``N⁻¹`` that give the terminal current ``i_t = i_E + i_B + i_f``."""
    return np.ascontiguousarray(N_inv[2:4] + N_inv[4:6] + N_inv[6:8])
