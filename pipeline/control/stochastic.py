"""Linear loops driven by continuous-time white noise, sampled exactly.

A loop ``dz/dt = F z + G w`` with white noise ``w`` of intensity ``W`` is sampled on a grid
of step ``h`` as ``z[k+1] = Φ z[k] + ξ[k]``, ``Φ = e^{Fh}``, ``ξ ~ N(0, Qd)`` with
``Qd = ∫₀^h e^{Fs} G W Gᵀ e^{Fᵀs} ds`` (Van Loan, 1978). This is exact in distribution at the
grid points, whatever the step; the noise does not depend on the output step of a plot.

Realizations come from ``numpy.random.default_rng(seed)``, one seed per run, so every
noisy result is reproducible bit for bit from its recorded seed.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag, expm

__all__ = ["discretize", "noise_factor", "simulate", "steady_state_error",
           "lqr_measured_loop", "common_noise", "transmission_zeros", "NoiseScale",
           "noise_scale"]


def discretize(F, G, W, h):
    """``(Φ, Qd)`` of ``dz = F z dt + G dβ``, ``E[dβ dβᵀ] = W dt``, for the step ``h``."""
    F, G, W = np.asarray(F, float), np.atleast_2d(G), np.atleast_2d(W)
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n], M[:n, n:], M[n:, n:] = -F, G @ W @ G.T, F.T
    E = expm(M * h)
    Phi = E[n:, n:].T
    Qd = Phi @ E[:n, n:]
    return Phi, (Qd + Qd.T) / 2


def noise_factor(Qd):
    """A matrix R with ``R Rᵀ = Qd`` (eigen-decomposition: Qd may be singular)."""
    lam, U = np.linalg.eigh(Qd)
    return U * np.sqrt(np.clip(lam, 0.0, None))


def simulate(Phi, factor, z0, steps, seeds, onset=0, modes=None, rule=None):
    """Sampled noisy runs, one column per seed.

    Parameters
    ----------
    Phi, factor : ndarray or dict
        One-step matrix and noise factor; dicts keyed by mode when switching.
    z0 : array_like
        Initial state (same for every seed).
    steps : int
        Number of steps.
    seeds : sequence of int
        One independent noise realization per seed.
    onset : int
        Step from which the noise acts (before it the loop runs noise-free).
    rule : callable, optional
        ``rule(Z) -> array of modes 1 or 2`` (one per column), evaluated at every step; the
        mode is held over the step (the switching law sees only the sampled, noisy state).

    Returns
    -------
    Z : ndarray (steps + 1, n, len(seeds))
    sigma : ndarray (steps + 1, len(seeds)) or None
    """
    seeds = list(seeds)
    n = np.asarray(z0).size
    gens = [np.random.default_rng(s) for s in seeds]
    Z = np.empty((steps + 1, n, len(seeds)))
    Z[0] = np.asarray(z0, float)[:, None]
    sig = None if rule is None else np.empty((steps + 1, len(seeds)), dtype=np.int8)
    # all noise drawn up front, per seed, so a realization does not depend on the others
    xi = np.stack([g.standard_normal((steps, factor_dim(factor))) for g in gens], axis=-1)
    xi[:onset] = 0.0                                   # no noise before the onset
    if rule is None:
        kicks = np.einsum("ij,kjs->kis", factor, xi)   # factor · ξ[k], every step at once
        for k in range(steps):
            Z[k + 1] = Phi @ Z[k] + kicks[k]
    else:
        kicks = {m: np.einsum("ij,kjs->kis", f, xi) for m, f in factor.items()}
        for k in range(steps):
            z = Z[k]
            m = rule(z)
            sig[k] = m
            Z[k + 1] = np.where(m == 1, Phi[1] @ z + kicks[1][k], Phi[2] @ z + kicks[2][k])
    if sig is not None:
        sig[steps] = sig[steps - 1] if steps else 1
    return Z, sig


def factor_dim(factor):
    f = next(iter(factor.values())) if isinstance(factor, dict) else factor
    return f.shape[1]


def steady_state_error(t, y, window):
    """Ess: RMS of ``y`` over the last ``window`` seconds (its final value is 0)."""
    tail = t >= t[-1] - window
    return np.sqrt(np.mean(np.asarray(y)[tail] ** 2, axis=0))


def lqr_measured_loop(A, B, G, K, E):
    """An LQR fed a measured state ``x + E v`` instead of the true one.

    Plant ``dx = A x + B u + G w``, control ``u = −K (x + E v)``, so
    ``dx = (A − BK) x + G w − BKE v``. ``E`` maps the measurement noise ``v`` onto the
    states it corrupts (the identity: every state measured; ``Cᵀ``: only the measured
    output's state, as the Kalman filter sees it).

    Returns
    -------
    F : ndarray (n x n)
    N : ndarray (n x (q + p))
        Input matrix of the stacked noise ``[w; v]``.
    """
    A, B, G, K, E = (np.atleast_2d(np.asarray(M, float)) for M in (A, B, G, K, E))
    return A - B @ K, np.hstack([G, -B @ K @ E])


def common_noise(*loops):
    """Several loops ``(F_i, N_i)`` driven by one and the same noise: block-diagonal F,
    stacked N. Sampled with :func:`discretize`, every realization then drives all loops
    alike (common random numbers), so a comparison between them is paired, seed by seed.
    """
    Fs = [np.atleast_2d(F) for F, _ in loops]
    Ns = [np.atleast_2d(N) for _, N in loops]
    if len({N.shape[1] for N in Ns}) != 1:
        raise ValueError("common_noise: every loop needs the same noise inputs")
    return block_diag(*Fs), np.vstack(Ns)


def transmission_zeros(A, B, C):
    """The finite zeros of ``C (sI − A)⁻¹ B`` (one input, one output): the finite
    generalized eigenvalues of the Rosenbrock pencil."""
    from scipy.linalg import eigvals
    n = A.shape[0]
    pencil = np.block([[A, B], [C, np.zeros((1, 1))]])
    mass = np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n + 1))]])
    lam = eigvals(pencil, mass)
    return lam[np.isfinite(lam)]


@dataclass(frozen=True)
class NoiseScale:
    """What sets the size of an output under noise (:func:`noise_scale`).

    Attributes
    ----------
    slowest_filter_pole : float
        The largest real part of the Kalman filter's poles, eig(A − L C) (1/s).
    slow_direction : numpy.ndarray
        That pole's eigenvector (real part), scaled to 1 at its largest entry.
    zeros : numpy.ndarray
        The finite zeros of C (sI − A)⁻¹ B, which the filter's poles approach as W/V grows.
    std_lqr, std_lqg, std_lqg_process_only : float
        The output's stationary standard deviation (Lyapunov equation) under state feedback
        with process noise, under LQG with both noises, and under LQG with process noise alone.
    """
    slowest_filter_pole: float
    slow_direction: np.ndarray
    zeros: np.ndarray
    std_lqr: float
    std_lqg: float
    std_lqg_process_only: float


def noise_scale(A, B, C, K, L, W, V, output):
    """The size of output ``output`` (a state index) under process noise ``W`` (entering
    with B) and measurement noise ``V`` (on y = C x): state feedback u = −K x against LQG
    with the Kalman gain L (:func:`pipeline.control.design.lqg_loop`)."""
    from scipy.linalg import solve_continuous_lyapunov
    from pipeline.control.design import lqg_loop
    F, N = lqg_loop(A, B, C, B, K, L)
    noise = block_diag(W, V)
    lqr_cov = solve_continuous_lyapunov(A - B @ K, -B @ W @ B.T)
    lqg_cov = solve_continuous_lyapunov(F, -N @ noise @ N.T)
    process = block_diag(W, np.zeros_like(V))
    process_cov = solve_continuous_lyapunov(F, -N @ process @ N.T)
    poles, vectors = np.linalg.eig(A - L @ C)
    slow = vectors[:, np.argmax(poles.real)].real
    return NoiseScale(float(poles.real.max()), slow / slow[np.abs(slow).argmax()],
                      transmission_zeros(A, B, C), float(np.sqrt(lqr_cov[output, output])),
                      float(np.sqrt(lqg_cov[output, output])),
                      float(np.sqrt(process_cov[output, output])))
