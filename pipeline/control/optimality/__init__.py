"""How far from optimal is a switching law? Certified lower bounds and better laws.

The problem: closed loops ``dx/dt = Aᵢ x`` (i = 1…N), ``y = C x``,
``J(x₀, σ) = ∫₀^∞ yᵀy dt`` for any switching signal σ (Filippov sliding included) whose state
tends to 0. ``J*(x₀)`` is the infimum over σ.

**Lower bound.** Any symmetric P with ``Lᵢ(P) = AᵢᵀP + PAᵢ + CᵀC ⪰ 0`` for every i gives
``dV/dt ≥ −yᵀy`` for ``V = xᵀPx`` along every mode and (the LMIs being affine in Aᵢ) every
Filippov convex combination, so ``x₀ᵀPx₀ ≤ J(x₀, σ)`` whenever ``x(t) → 0``. P need not be
positive definite. :func:`lower_bound` computes the best such P for one x₀ as a semidefinite
program (cvxpy, the bundled Clarabel interior-point solver) and then *certifies* it:

1. Scaling, exact in floating point: ``x = D z`` with D diagonal of powers of two (scipy's
   ``matrix_balance`` of ``Σ|Aᵢ|``), so ``Ãᵢ = D⁻¹AᵢD``, ``C̃ = CD``, ``z₀ = D⁻¹x₀`` carry no
   rounding; the LMIs in z are congruent to those in x (Sylvester: same inertia), and
   ``z₀ᵀP̃z₀ = x₀ᵀPx₀``. The solver sees them further divided by ``‖Ãᵢ‖`` and ``‖C̃ᵀC̃‖`` (a
   positive scaling of each LMI) and the objective normalised by ``|z₀|²``.
2. The SDP asks for ``Lᵢ ⪰ τ·‖…‖ I`` with a small margin τ so its solution is interior.
3. Check: ``L̂ᵢ = fl(ÃᵢᵀP̃ + P̃Ãᵢ + C̃ᵀC̃)`` and ``λ_min(L̂ᵢ)`` by ``numpy.linalg.eigvalsh``
   must be at least ``e_round + e_eig``, where
   ``e_round = γ_{n+3}(2‖|Ãᵢ|ᵀ|P̃|‖_F + 2‖|C̃|ᵀ|C̃|‖_F)``
   bounds the rounding in forming L̂ᵢ (γ_k = ku/(1−ku), u = 2⁻⁵³) and
   ``e_eig = 10·n·u·‖L̂ᵢ‖_F`` the eigensolver's (backward stable: an O(n)·u·‖L‖ perturbation,
   Weyl). By Weyl's inequality the exact ``Lᵢ(P̃)`` is then positive semidefinite.
4. If the check fails, back off towards a strictly feasible ``P̃₀`` (the Chebyshev centre of
   the LMIs, ``max t: Lᵢ ⪰ tI``): ``P̃ ← (1−δ)P̃ + δP̃₀`` with δ = 10⁻¹², 4·10⁻¹², … until the
   check passes (λ_min is concave in P, so every larger δ keeps it).
5. The certified value is ``z₀ᵀP̃z₀`` rounded down by its own rounding bound.

The certificate is the pair (D, P̃): anyone can recheck it with :func:`check_certificate`.
The bound is a *quadratic* certificate (a common quadratic lower Lyapunov function); it can
be loose where J* is not quadratic in x₀, never wrong.

**Single loops over [0, ∞):** ``x₀ᵀPᵢx₀`` with ``AᵢᵀPᵢ + PᵢAᵢ = −CᵀC`` (:func:`cost_matrix`).

**Laws with a Lyapunov value.** Each law here has a V with ``dV/dt ≤ −yᵀy`` along its own
motion, so ``J ≤ V(x₀)`` (its guaranteed cost) and the tail of a finite-horizon run obeys
``∫_T^∞ yᵀy dt ≤ V(x(T))``: :func:`infinite_horizon_J` brackets J over [0, ∞) exactly that
way, doubling the horizon until the bracket is narrow.

* Algorithm II: ``V = xᵀT₀x`` (T₀ the master's cost matrix).
* Min-switching: σ = argminᵢ xᵀPᵢx, ``V = minᵢ xᵀPᵢx`` (:func:`min_switching_matrix`); for
  two loops the surface is ``xᵀ(P₁ − P₂)x = 0`` and ``S = P₁ − P₂`` is the simulator's rule.
  ``dV/dt = −yᵀy`` inside each region; while sliding, both fields push into the surface,
  which gives ``dV/dt < −yᵀy``. So it never does worse than the best single loop.
* Lyapunov–Metzler (Geromel & Colaneri 2006): Pᵢ ≻ 0 with
  ``AᵢᵀPᵢ + PᵢAᵢ + γ(Pⱼ − Pᵢ) + CᵀC ⪯ 0`` (two loops, the Metzler matrix with equal rates
  γ ≥ 0), the same argmin law, and
  the guaranteed cost ``minᵢ x₀ᵀPᵢx₀`` (:func:`lyapunov_metzler`); γ = 0 is min-switching.
* The DP law (:mod:`~pipeline.control.optimality.value_iteration`): value iteration over a
  minimum of quadratics (homogeneity: J*(λx) = λ²J*(x)), exact mode propagation, switching
  on a grid of h among the loops and their Filippov midpoints; its value V(x₀) is the cost of
  a concrete switching signal and a Lyapunov value of its own motion (J ≤ V(x₀)).

Modules: ``bound``, ``laws``, ``value_iteration``, ``horizon``, ``timed``, ``n_loops``,
``gap``.
"""
from __future__ import annotations

from pipeline.control.optimality.bound import (EIG_FACTOR, MARGIN, MARGINS, SOLVER, U, Bound,  # noqa: F401
                                               _lmi_slack, check_certificate, cost_matrix,
                                               lower_bound, scaling, single_J_infinite,
                                               zero_output_equilibrium)
from pipeline.control.optimality.gap import ALG_I_HORIZONS, gap_row  # noqa: F401
from pipeline.control.optimality.horizon import InfiniteJ, infinite_horizon_J  # noqa: F401
from pipeline.control.optimality.laws import MetzlerLaw, lyapunov_metzler, min_switching_matrix  # noqa: F401
from pipeline.control.optimality.n_loops import SampledRun, min_switching_N, min_switching_sampled  # noqa: F401
from pipeline.control.optimality.timed import Timed, best_timed_switching, timed_cost  # noqa: F401
from pipeline.control.optimality.value_iteration import DPLaw, dp_infinite, dp_law, dp_run  # noqa: F401

__all__ = ["cost_matrix", "single_J_infinite", "scaling", "lower_bound", "Bound",
           "check_certificate", "min_switching_matrix", "lyapunov_metzler", "MetzlerLaw",
           "infinite_horizon_J", "InfiniteJ", "SOLVER", "zero_output_equilibrium", "gap_row",
           "Timed", "timed_cost", "best_timed_switching", "SampledRun", "min_switching_sampled",
           "min_switching_N", "DPLaw", "dp_law", "dp_run", "dp_infinite"]
