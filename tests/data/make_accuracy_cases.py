"""Make ``accuracy_cases.npz``: propagation test cases built to break ``expm``, with 50-digit
mpmath references (issue 26). Run once (minutes; mpmath 1.3.0)::

    PYTHONPATH=. python tests/data/make_accuracy_cases.py

Families (all seeded, so the file is reproducible):

* ``lqr``: a random stabilizable plant (:func:`random_plant`, 3 inputs), an LQR loop on two of
  them with Q = I, R = r·I for r = 1 … 1e-8, n = 2 … 30 states: high gains, non-normal loops.
* ``jordan``: ``λI + αN`` (N the shift), near-defective after an orthogonal rotation.
* ``study60``: the 60-state study of the issue, rebuilt (seed 1, spread 3: gains 1.3e6,
  eigenvector condition 3e10), x0 = {s1 = 0.3, s60 = −0.2}, output s60, horizon 6 s.
* ``study80``: the same construction with 80 states.

References: J = ∫₀^T (Cx)² dt and x(T) at 50 digits, by mpmath's eigendecomposition
(cond(V) ≤ 1e12 leaves ≥ 38 digits) or, for the Jordan family, mpmath's expm of Van Loan's
block matrix (no eigenvectors needed). The matrices are stored as the doubles they are: the
reference is the exact answer for those doubles.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

OUT = Path(__file__).with_name("accuracy_cases.npz")
DPS = 50


def random_plant(seed, n, spread=3.0, inputs=3):
    """A random plant whose states have scales spanning ``10**spread`` (a diagonal similarity
    of a random matrix): strongly non-normal once closed by a high-gain loop."""
    rng = np.random.default_rng(seed)
    d = 10.0 ** rng.uniform(-spread / 2, spread / 2, n)
    A0 = rng.standard_normal((n, n)) / np.sqrt(n) - 0.2 * np.eye(n)
    A = (d[:, None] * A0) / d[None, :]
    B = rng.standard_normal((n, inputs)) * d[:, None]
    return A, B


def lqr_loop(A, B, R):
    from pipeline.control.design import lqr_gain
    K = lqr_gain(A, B, np.eye(A.shape[0]), R)[0]
    return A - B @ K, K


def study_case(n, seed=1, spread=3.0, T=6.0):
    A, B = random_plant(seed, n, spread)
    Acl, K = lqr_loop(A, B[:, :2], np.diag([0.7, 0.4]))
    x0 = np.zeros(n)
    x0[0], x0[-1] = 0.3, -0.2
    C = np.zeros((1, n))
    C[0, -1] = 1.0
    return Acl, C, x0, T


def cases():
    out = []
    for n, seed in ((2, 11), (4, 12), (8, 13), (16, 14), (30, 15)):
        A, B = random_plant(seed, n, spread=2.0)
        for r in (1.0, 1e-2, 1e-4, 1e-6, 1e-8):
            Acl, _ = lqr_loop(A, B[:, :2], r * np.eye(2))
            rng = np.random.default_rng(seed + 100)
            x0 = rng.standard_normal(n)
            C = rng.standard_normal((1, n))
            out.append((f"lqr n={n} R={r:g}", "eig", Acl, C, x0, 5.0))
    for n, alphas in ((2, (1.0, 1e2, 1e4)), (4, (1.0, 1e2, 1e4)), (8, (1.0, 1e1, 1e2))):
        for alpha in alphas:
            A = -np.eye(n) + alpha * np.eye(n, k=1)
            rng = np.random.default_rng(n)
            Qr, _ = np.linalg.qr(rng.standard_normal((n, n)))
            x0, C = rng.standard_normal(n), rng.standard_normal((1, n))
            out.append((f"jordan n={n} a={alpha:g}", "expm", A, C, x0, 5.0))
            out.append((f"jordan rotated n={n} a={alpha:g}", "expm", Qr @ A @ Qr.T, C, x0,
                        5.0))
    out.append(("study60", "eig") + study_case(60))
    out.append(("study80", "eig") + study_case(80, seed=3))
    return out


def reference_eig(A, C, x0, T):
    import mpmath as mp
    n = A.shape[0]
    E, ER = mp.eig(mp.matrix(A.tolist()))
    c = mp.lu_solve(ER, mp.matrix(x0.tolist()))
    xT = [mp.re(sum(ER[k, i] * c[i] * mp.exp(E[i] * T) for i in range(n))) for k in range(n)]
    J = mp.mpf(0)
    for r in range(C.shape[0]):
        a = [sum(mp.mpf(C[r, k]) * ER[k, i] for k in range(n)) * c[i] for i in range(n)]
        for i in range(n):
            for j in range(n):
                s = E[i] + mp.conj(E[j])
                f = mp.expm1(s * T) / s if abs(s) > mp.mpf(10) ** (-40) else mp.mpf(T)
                J += a[i] * mp.conj(a[j]) * f
    return mp.re(J), xT


def reference_expm(A, C, x0, T):
    import mpmath as mp
    n = A.shape[0]
    Q = C.T @ C
    M = mp.zeros(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            M[i, j], M[i, n + j], M[n + i, n + j] = -A[j, i], Q[i, j], A[i, j]
    F = mp.expm(M * T)
    Phi = F[n:, n:]
    x = mp.matrix(x0.tolist())
    xT = Phi * x
    W = Phi.T * F[:n, n:]
    J = (x.T * W * x)[0]
    return J, [xT[k] for k in range(n)]


def main():
    import mpmath as mp
    mp.mp.dps = DPS
    names, kinds, As, Cs, x0s, Ts, Jref, xTref = [], [], [], [], [], [], [], []
    for name, how, A, C, x0, T in cases():
        t = time.time()
        J, xT = (reference_eig if how == "eig" else reference_expm)(A, C, x0, T)
        if how == "expm" and "rotated" in name and A.shape[0] <= 4:   # spot check: agree
            try:
                J2, _ = reference_eig(A, C, x0, T)
                print(f"  eig/expm reference agreement {float(abs(J2 / J - 1)):.1e}")
            except Exception:                 # exactly defective: no eigenvectors
                pass
        names.append(name), kinds.append(how), As.append(A), Cs.append(C), x0s.append(x0)
        Ts.append(T), Jref.append(mp.nstr(J, 30)), xTref.append([mp.nstr(v, 30) for v in xT])
        print(f"{name}: J = {mp.nstr(J, 15)} ({time.time() - t:.1f} s)", flush=True)
    nmax = max(A.shape[0] for A in As)
    pad = lambda v, shape: np.pad(v, [(0, s - d) for s, d in zip(shape, v.shape)])
    np.savez_compressed(
        OUT, name=np.array(names), reference=np.array(kinds),
        n=np.array([A.shape[0] for A in As]), T=np.array(Ts),
        A=np.array([pad(A, (nmax, nmax)) for A in As]),
        C=np.array([pad(C[0], (nmax,)) for C in Cs]),
        x0=np.array([pad(x, (nmax,)) for x in x0s]),
        # 30-digit strings: the references beyond double precision, and as doubles
        J_ref_text=np.array(Jref), J_ref=np.array([float(j) for j in Jref]),
        xT_ref=np.array([pad(np.array([float(v) for v in x]), (nmax,)) for x in xTref]))
    print(f"wrote {OUT}")


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    main()
