"""Make ``thesis_pieces.npz``: the mode pieces of the thesis's chapters 4 and 5 that fail the
accuracy screen (issue 26), with 50-digit mpmath references. Run once (minutes; mpmath 1.3.0)::

    PYTHONPATH=. python tests/data/make_thesis_pieces.py

It runs the two chapters in this process with :func:`pipeline.control.accuracy.assess_energy`
wrapped, keeps each distinct piece whose screen G exceeds CHECK_GATE (A, Q = CᵀC, τ, x0), and
computes its J = x0ᵀW(τ)x0 and e^{Aτ}x0 at 50 digits: Van Loan's block exponential on
τ/2^(k+2) (‖M‖δ ≤ 1/4) by mpmath's expm, then k + 2 doublings, all at 50 digits (at that
precision the doublings' rounding, eps·hump ≈ 1e-46, is negligible), cross-checked against
mpmath's eigendecomposition (cond(V) ≤ 1e4 here). These pieces decide chapter 4's and 5's
golden cells that moved with the stepped route (see the README, "The simulator").
"""
from __future__ import annotations

import runpy
import sys
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("thesis_pieces.npz")
DPS = 50


def collect(chapters=("chapter4", "chapter5")):
    from pipeline.control import accuracy
    orig, found = accuracy.assess_energy, {}

    def logged(A, Q, tau, x0, W, Phi, cond=None, energy=None, norm=None):
        out = orig(A, Q, tau, x0, W, Phi, cond, energy, norm)
        if out[2].how != "screen":
            key = (np.asarray(A).tobytes(), float(tau), np.asarray(x0).tobytes())
            found.setdefault(key, (found and len(found), chapter, np.array(A), np.array(Q),
                                   float(tau), np.array(x0)))
        return out

    accuracy.assess_energy = logged
    try:
        for chapter in chapters:
            sys.argv = ["pipeline", chapter]
            try:
                runpy.run_module("pipeline", run_name="__main__")
            except SystemExit:
                pass
    finally:
        accuracy.assess_energy = orig
    return [v[1:] for v in found.values()]


def reference_vanloan(A, Q, tau, x0):
    import mpmath as mp
    n = A.shape[0]
    M = mp.zeros(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            M[i, j], M[i, n + j], M[n + i, n + j] = -A[j, i], Q[i, j], A[i, j]
    norm = float(np.abs(A).sum(1).max() + np.abs(Q).sum(1).max()) * tau
    k = max(0, int(np.ceil(np.log2(norm)))) + 2
    F = mp.expm(M * (mp.mpf(tau) / 2 ** k))
    Phi, x = F[n:, n:], mp.matrix(x0.tolist())
    W = Phi.T * F[:n, n:]
    for _ in range(k):
        W = W + Phi.T * W * Phi
        Phi = Phi * Phi
    return (x.T * W * x)[0], Phi * x


def reference_eig(A, Q, tau, x0):
    import mpmath as mp
    n = A.shape[0]
    E, ER = mp.eig(mp.matrix(A.tolist()))
    c = mp.lu_solve(ER, mp.matrix(x0.tolist()))
    Qm = mp.matrix(Q.tolist())
    J = mp.mpf(0)
    for i in range(n):
        for j in range(n):
            s = mp.conj(E[i]) + E[j]
            f = mp.expm1(s * tau) / s
            vi = [ER[k, i] * c[i] for k in range(n)]
            vj = [ER[k, j] * c[j] for k in range(n)]
            J += sum(mp.conj(vi[a]) * Qm[a, b] * vj[b] for a in range(n) for b in range(n)) * f
    return mp.re(J)


def main():
    import mpmath as mp
    mp.mp.dps = DPS
    pieces = collect()
    rows = []
    for chapter, A, Q, tau, x0 in pieces:
        J, xT = reference_vanloan(A, Q, tau, x0)
        J2 = reference_eig(A, Q, tau, x0)
        agree = float(abs(J2 / J - 1))
        assert agree < 1e-30, agree
        rows.append((chapter, A, Q, tau, x0, mp.nstr(J, 30), [mp.nstr(v, 30) for v in xT]))
        print(f"{chapter} n={A.shape[0]} τ={tau:g}: J = {mp.nstr(J, 20)} "
              f"(eig reference agrees to {agree:.0e})", flush=True)
    np.savez_compressed(
        OUT, chapter=np.array([r[0] for r in rows]), A=np.array([r[1] for r in rows]),
        Q=np.array([r[2] for r in rows]), tau=np.array([r[3] for r in rows]),
        x0=np.array([r[4] for r in rows]), J_ref_text=np.array([r[5] for r in rows]),
        J_ref=np.array([float(r[5]) for r in rows]),
        xT_ref=np.array([[float(v) for v in r[6]] for r in rows]))
    print(f"wrote {OUT} ({len(rows)} pieces)")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    main()
