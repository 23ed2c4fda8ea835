"""Cross-check of our linearization against ANDES, a peer power-system simulator.

:func:`andes_smib_modes` builds a machine on an infinite bus (no UPFC: ANDES has no
Wang-type UPFC model) in ANDES from a :class:`pipeline.physics.plant.Plant` and its operating
point, runs ANDES's power flow and its own linearization and eigenvalue analysis, and
returns the modes of our four states, to be compared with the eigenvalues of
:func:`pipeline.physics.plant.linearize`.

ANDES has no one-axis machine, so GENROU stands in for it with its sub-transient and
q-axis time constants made negligible (``fast_time_constant``): those circuits then follow
the slow states algebraically, and the machine behaves as ``E'q`` behind ``x'd`` on the
d-axis and ``xq`` on the q-axis, which is exactly the flux-decay model. SEXS with
``TA/TB = 1`` (lead-lag cancelled), gain ``KA`` and time constant ``TE = TA`` is the static
exciter.

ANDES is optional (the ``peers`` extra: ``pip install andes==2.0.0``); it is imported only
inside :func:`andes_smib_modes`.
"""
from __future__ import annotations

import logging
import math
import os
import tempfile
from dataclasses import dataclass

import numpy as np

__all__ = ["AndesModes", "andes_smib_modes", "sort_eigenvalues"]


def sort_eigenvalues(mu) -> np.ndarray:
    """Eigenvalues ordered by real part (slowest first), then imaginary part."""
    mu = np.asarray(mu, dtype=complex)
    return mu[np.lexsort((mu.imag, -mu.real))]


@dataclass(frozen=True)
class AndesModes:
    """Result of the ANDES eigenvalue analysis.

    Attributes
    ----------
    kept : ndarray
        The 4 modes of our states, sorted as :func:`sort_eigenvalues`.
    dropped : ndarray
        The other modes (GENROU's fast e'd, e''d, e''q and SEXS's cancelled lead-lag).
    share : ndarray
        For each kept mode, the share of its participation (sum of |p|) in
        ``delta, omega, e1q, LAW_y``.
    x_name : tuple of str
        ANDES state names.
    mu, pfactors : ndarray
        All eigenvalues and the participation-factor matrix (row = mode) as ANDES gives.
    Vt, delta : float
        ANDES's own operating point from P and Q (terminal voltage, and GENROU's rotor angle
        against the infinite bus, rad): to compare with our operating-point solver.
    """

    kept: np.ndarray
    dropped: np.ndarray
    share: np.ndarray
    x_name: tuple
    mu: np.ndarray
    pfactors: np.ndarray
    Vt: float = math.nan
    delta: float = math.nan


# ANDES state names (model prefixes stripped) that are our 4 states, in our order.
OUR_STATES = ("delta", "omega", "e1q", "LAW_y")

_PYCODE_DIR = None


def _pycode_path(andes) -> str:
    """A temp-dir cache of ANDES's generated code (about 5 s to make, 1 MB).

    ANDES writes its generated equations to ``~/.andes/pycode`` by default; they are kept
    under the system temp dir instead, one folder per ANDES version, made once and reused.
    A lock file keeps two processes from generating into it at once.
    """
    global _PYCODE_DIR
    if _PYCODE_DIR is None:
        import fcntl

        root = os.path.join(tempfile.gettempdir(), f"andes-pycode-{andes.__version__}")
        path = os.path.join(root, "pycode")
        os.makedirs(root, exist_ok=True)
        with open(os.path.join(root, "lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)
            if not os.path.isfile(os.path.join(path, "__init__.py")):
                # Generated in place (ANDES imports it as module ``pycode`` from there).
                andes.System(pycode_path=path, no_output=True, default_config=True)
        _PYCODE_DIR = path
    return _PYCODE_DIR


def andes_smib_modes(plant, op, *, fast_time_constant: float = 1e-6,
                     f: float = 60.0) -> AndesModes:
    """Build the SMIB in ANDES, run power flow and eigenvalue analysis.

    ANDES is given P and Q of ``op`` (not our terminal voltage): a first power flow with
    the machine's output as a PQ injection at bus 1 gives ANDES's terminal voltage, which
    then sets the generator's PV bus; ``Vt`` and ``delta`` of the result are ANDES's
    operating point, to compare with ``op``.

    Case: bus 1 (PV, ``p0 = P``, ``v0`` from ANDES's P–Q flow) with GENROU + SEXS, line
    ``x = xe = x_tE + x_B + x_BV``
    (``r = b = 0``) to bus 2 (Slack, ``v0 = Vb``). The Slack has no machine, so in the
    dynamic model its voltage stays fixed: the infinite bus. GENROU: ``xd, xq, xd1``,
    ``Td10``, ``M``, ``D`` from the plant; ``ra = xl = 0``; no saturation; ``xd2 = xq2 =
    0.9 x'd`` and ``xq1 = (x'd + xq) / 2`` (any values with ``xd2 < x'd`` and
    ``xq2 <= xq1 <= xq`` would do, since their circuits are made fast);
    ``Td20 = Tq10 = Tq20 = fast_time_constant``. SEXS: ``K = KA``,
    ``TE = TA``, ``TA/TB = 1`` with ``TB = 1`` (the lead-lag cancels; its state leaves a
    mode at exactly ``-1/TB`` that the exciter output does not see), wide limits.

    The 4 modes kept are those whose participation lies mostly (largest share of the sum
    of |participation factors|) in ``delta, omega, e1q, LAW_y`` (SEXS's output state, our
    Efd). The 4 dropped ones are GENROU's e'd, e''d, e''q at about ``-1/fast_time_constant``
    and SEXS's ``LL_x`` at ``-1/TB``.

    Parameters
    ----------
    plant : pipeline.physics.plant.Plant
        Without a UPFC (``plant.upfc is None``).
    op : pipeline.physics.plant.OperatingPoint
    fast_time_constant : float
        GENROU's ``Td20``, ``Tq10``, ``Tq20`` (s). The difference from the flux-decay
        model shrinks in proportion to it: here the swing mode's real part is off by
        about 5e-6 1/s at 1e-6 s, 5e-5 1/s at 1e-5 s.
    f : float
        Nominal frequency (Hz): ANDES's base speed is ``2 pi f``; compare with a plant whose
        ``omega0`` is the same.

    Returns
    -------
    AndesModes

    Raises
    ------
    ImportError
        If ANDES is not installed.
    RuntimeError
        If the power flow does not converge or the 4 modes cannot be told apart.
    """
    import andes

    if plant.upfc is not None:
        raise ValueError("ANDES has no Wang-type UPFC model: give a plant without a UPFC")
    # No log file, errors only on screen. log_path given, else ANDES makes an (unused)
    # temp folder for the log on every call.
    andes.config_logger(stream_level=logging.ERROR, file=False,
                        log_path=tempfile.gettempdir())
    Vt = andes_terminal_voltage(andes, plant, op.P, op.Q, f)
    ss = _smib_case(andes, plant, op, fast_time_constant, f, Vt)
    _solve(ss)
    mu = np.asarray(ss.EIG.mu, dtype=complex)
    share = _our_share(ss)
    kept, dropped = _split_modes(share)
    ks = np.lexsort((mu[kept].imag, -mu[kept].real))
    return AndesModes(kept=mu[kept][ks], dropped=sort_eigenvalues(mu[dropped]),
                      share=share[kept][ks], x_name=tuple(ss.EIG.x_name), mu=mu,
                      pfactors=np.asarray(ss.EIG.pfactors), Vt=float(ss.Bus.v.v[0]),
                      delta=float(ss.GENROU.delta.v[0]))


def andes_terminal_voltage(andes, plant, P, Q, f=60.0):
    """ANDES's power flow of the SMIB with the machine as an injection of ``P`` and ``Q``
    at bus 1 (a PQ load of ``-P``, ``-Q``) against the infinite bus: the terminal voltage."""
    n = plant.network
    ss = andes.System(pycode_path=_pycode_path(andes), no_output=True, default_config=True)
    ss.add("Bus", dict(idx=1, name="gen", Vn=110.0))
    ss.add("Bus", dict(idx=2, name="inf", Vn=110.0))
    ss.add("Line", dict(idx="L1", bus1=1, bus2=2, r=0.0, x=n.xtE + n.xB + n.xBV, b=0.0, fn=f))
    ss.add("Slack", dict(idx="S2", bus=2, v0=n.Vb, a0=0.0))
    ss.add("PQ", dict(idx="G1", bus=1, p0=-float(P), q0=-float(Q)))
    ss.PQ.config.p2p, ss.PQ.config.q2q = 1.0, 1.0    # constant power in the flow
    ss.setup()
    ss.PFlow.config.tol = 1e-12                       # default 1e-6: well above rounding
    if not ss.PFlow.run():
        raise RuntimeError("ANDES power flow (P, Q given) did not converge")
    return float(ss.Bus.v.v[0])


def _smib_case(andes, plant, op, fast_time_constant, f, Vt=None):
    """The ANDES system of :func:`andes_smib_modes`'s case, set up (not yet solved)."""
    n = plant.network
    xe = n.xtE + n.xB + n.xBV
    # default_config: ignore any ~/.andes/andes.rc; no_output: write no result files.
    ss = andes.System(pycode_path=_pycode_path(andes), no_output=True, default_config=True)
    ss.add("Bus", dict(idx=1, name="gen", Vn=110.0))
    ss.add("Bus", dict(idx=2, name="inf", Vn=110.0))
    ss.add("Line", dict(idx="L1", bus1=1, bus2=2, r=0.0, x=xe, b=0.0, fn=f))
    ss.add("Slack", dict(idx="S2", bus=2, v0=n.Vb, a0=0.0))
    ss.add("PV", dict(idx="PV1", bus=1, p0=float(op.P), v0=float(op.Vt if Vt is None else Vt)))
    add_one_axis_machine(ss, plant, f, fast_time_constant)
    ss.setup()
    return ss


def add_one_axis_machine(ss, plant, f, fast_time_constant, bus=1, limits=(-99.0, 99.0)):
    """Our one-axis machine and static exciter in an ANDES system, as ``G1`` (GENROU with
    negligible sub-transient and q-axis constants, on the PV generator ``PV1`` at ``bus``)
    and ``E1`` (SEXS with the field limits ``limits``)."""
    m, e, eps = plant.machine, plant.exciter, fast_time_constant
    ss.add("GENROU", dict(idx="G1", bus=bus, gen="PV1", fn=f, M=m.M, D=m.D,
                          ra=0.0, xl=0.0, xd=m.xd, xq=m.xq, xd1=m.xd1,
                          xq1=0.5 * (m.xd1 + m.xq), xd2=0.9 * m.xd1,
                          xq2=0.9 * m.xd1, Td10=m.Td0,
                          Td20=eps, Tq10=eps, Tq20=eps, S10=0.0, S12=1.0))
    ss.add("SEXS", dict(idx="E1", syn="G1", TATB=1.0, TB=1.0, K=e.KA, TE=e.TA,
                        EMIN=limits[0], EMAX=limits[1]))



def _solve(ss):
    """Power flow, then the dynamic initialization and ANDES's eigenvalue analysis."""
    if not ss.PFlow.run():
        raise RuntimeError("ANDES power flow did not converge")
    ss.TDS.init()
    ss.EIG.run()


def _our_share(ss):
    """For each ANDES mode, the share of its participation (sum of |p|) in our states
    (:data:`OUR_STATES`)."""
    pf = np.abs(np.asarray(ss.EIG.pfactors))      # row = mode, column = state
    names = tuple(str(n).split(" ")[0] for n in ss.EIG.x_name)
    ours = [names.index(s) for s in OUR_STATES]
    return pf[:, ours].sum(axis=1) / pf.sum(axis=1)


def _split_modes(share):
    """Indices of the 4 modes most in our states, and of the others."""
    order = np.argsort(-share)
    kept, dropped = order[:4], order[4:]
    # A clean split: each kept mode mostly ours, each dropped one mostly not.
    if share[kept].min() < 0.5 or (len(dropped) and share[dropped].max() > 0.5):
        raise RuntimeError(f"cannot identify the 4 modes: shares {np.round(share, 3)}")
    return kept, dropped
