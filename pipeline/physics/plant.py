"""A single machine on an infinite bus with a UPFC: the nonlinear plant, its operating
point and its linearization (the Heffron–Phillips model the thesis uses).

The plant (H. F. Wang's SMIB + UPFC model, DC link held at ``Vdc``)::

    machine ── x_tE ── bus E ── x_B (series converter v_Bt) ── x_BV ── infinite bus V_b
                          │
                         x_E (shunt converter v_Et)

* one-axis machine: ``dδ/dt = ω0 Δω``, ``M dΔω/dt = Pm − Pe − D Δω``,
  ``T'do dE'q/dt = Efd − E'q − (x_d − x'_d) i_d``; ``v_d = x_q i_q``, ``v_q = E'q − x'_d i_d``;
* static exciter: ``TA dEfd/dt = KA (Vref − Vt + u_PSS) − Efd`` (limits applied in
  simulation);
* converters: ``v_Et = mE Vdc/2 (cos δE, sin δE)``, ``v_Bt = mB Vdc/2 (cos δB, sin δB)`` in
  the machine's d–q frame; infinite bus ``v_b = V_b (sin δ, cos δ)``;
* network (d–q vectors, ``J`` the rotation by 90°): ``v_t = J x_tE i_t + v_E``,
  ``v_E = J x_E i_E + v_Et``, ``v_E = J (x_B + x_BV) i_B + v_Bt + v_b``,
  ``i_t = i_E + i_B`` (+ ``i_f`` with ``v_E = J x_f i_f`` during a fault at bus E).

The network is linear in its unknowns with a constant matrix, so the currents are
``z = N⁻¹ r(δ, E'q, u)`` and their derivatives are ``N⁻¹ ∂r`` exactly: the Heffron–Phillips
constants below are analytic, and :func:`numerical_jacobian` checks them.

Without a UPFC (``upfc=None``) the shunt branch is absent and the series converter injects
nothing: a machine behind ``x_tE + x_B + x_BV``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import fsolve

from pipeline.errors import DataError, PipelineError
from pipeline.control.model import Model

__all__ = ["Machine", "Exciter", "Network", "Upfc", "Plant", "OperatingPoint",
           "Linearization", "operating_point", "linearize", "numerical_jacobian",
           "UPFC_INPUTS", "STATES", "rhs", "load_plant", "idle_upfc",
           "network_inverse", "electrical", "PhysicsError"]

STATES = ("d_delta", "d_omega", "d_Eq", "d_Efd")
UPFC_INPUTS = ("mE", "deltaE", "mB", "deltaB")
_J = np.array([[0.0, -1.0], [1.0, 0.0]])         # j·(a_d + j a_q) in d–q components


class PhysicsError(PipelineError):
    """No operating point, or a linearization that cannot be formed."""


@dataclass(frozen=True)
class Machine:
    """One-axis (flux-decay) synchronous machine, per unit on its own base."""

    xd: float
    xd1: float              # x'_d
    xq: float
    Td0: float              # T'do (s)
    M: float                # 2H (s)
    D: float = 0.0
    omega0: float = 377.0   # rad/s: dδ/dt = ω0 Δω


@dataclass(frozen=True)
class Exciter:
    """Static exciter ``KA / (1 + s TA)`` with field-voltage limits."""

    KA: float
    TA: float
    Efd_min: float = -math.inf
    Efd_max: float = math.inf


@dataclass(frozen=True)
class Network:
    """Reactances (pu) of Wang's SMIB + UPFC network, and the infinite-bus voltage."""

    xtE: float
    xE: float
    xB: float
    xBV: float
    Vb: float = 1.0


@dataclass(frozen=True)
class Upfc:
    """Converter settings at the operating point (angles in rad) and the DC voltage."""

    mE: float
    deltaE: float
    mB: float
    deltaB: float
    Vdc: float = 2.0
    limits: dict = field(default_factory=dict)    # input -> (min, max) deviation

    def inputs(self):
        return np.array([self.mE, self.deltaE, self.mB, self.deltaB])


@dataclass(frozen=True)
class Plant:
    """Machine, exciter, network and (optionally) a UPFC."""

    machine: Machine
    exciter: Exciter
    network: Network
    upfc: Upfc | None = None
    name: str = ""
    source: str = ""
    location: str = ""
    nominal: dict = field(default_factory=dict)     # its operating point: P and Vt or Q


@dataclass(frozen=True)
class OperatingPoint:
    """An equilibrium: the state, the converter settings and the references it needs."""

    x: np.ndarray           # [δ (rad), Δω = 0, E'q, Efd]
    u: np.ndarray           # [mE, δE, mB, δB]
    Pm: float
    Vref: float
    P: float
    Q: float
    Vt: float


# -- the network -------------------------------------------------------------------------
def _network_matrix(plant, fault_x=None):
    """Constant matrix N of the network unknowns z = [v_E, i_E, i_B, i_f] (d, q each)."""
    m, n = plant.machine, plant.network
    G = np.array([[0.0, m.xq], [-m.xd1, 0.0]])      # machine: v_t = G i_t + (0, E'q)
    I2, Z2 = np.eye(2), np.zeros((2, 2))
    T = G - n.xtE * _J                               # acting on i_t = i_E + i_B + i_f
    rows = [np.hstack([-I2, T, T, T])]               # v_t(machine) = J x_tE i_t + v_E
    if plant.upfc is not None:
        rows.append(np.hstack([I2, -n.xE * _J, Z2, Z2]))        # shunt branch
    else:
        rows.append(np.hstack([Z2, I2, Z2, Z2]))                # no shunt: i_E = 0
    rows.append(np.hstack([I2, Z2, -(n.xB + n.xBV) * _J, Z2]))  # series branch + line
    if fault_x is None:
        rows.append(np.hstack([Z2, Z2, Z2, I2]))                # no fault: i_f = 0
    else:
        rows.append(np.hstack([I2, Z2, Z2, -fault_x * _J]))     # fault at bus E
    return np.vstack(rows)


def _sources(plant, delta, Eq, u, xp=np):
    """Right-hand side r of N z = r (works for complex arguments too)."""
    n = plant.network
    r = xp.zeros(8, dtype=np.result_type(delta, Eq, u, float))
    r[1] = -Eq
    if plant.upfc is not None:
        half = plant.upfc.Vdc / 2.0
        r[2], r[3] = u[0] * half * xp.cos(u[1]), u[0] * half * xp.sin(u[1])
        r[4], r[5] = u[2] * half * xp.cos(u[3]), u[2] * half * xp.sin(u[3])
    r[4] = r[4] + n.Vb * xp.sin(delta)
    r[5] = r[5] + n.Vb * xp.cos(delta)
    return r


def _terminal(plant, z, Eq):
    """Terminal current and voltage from the network solution."""
    i_t = z[2:4] + z[4:6] + z[6:8]
    m = plant.machine
    v_t = np.array([m.xq * i_t[1], Eq - m.xd1 * i_t[0]], dtype=z.dtype)
    return i_t, v_t


def electrical(plant, x, u, N_inv=None):
    """``(Pe, Vt, i_d, Q)`` of state ``x`` and converter settings ``u`` (``N_inv``: the
    network's :func:`network_inverse`, healthy or faulted)."""
    N_inv = network_inverse(plant) if N_inv is None else N_inv
    z = N_inv @ _sources(plant, x[0], x[2], u)
    i_t, v_t = _terminal(plant, z, x[2])
    Pe = v_t[0] * i_t[0] + v_t[1] * i_t[1]
    Q = v_t[1] * i_t[0] - v_t[0] * i_t[1]
    return Pe, np.sqrt(v_t[0] * v_t[0] + v_t[1] * v_t[1]), i_t[0], Q


def network_inverse(plant, fault_x=None):
    """``N⁻¹`` for the healthy network (``fault_x=None``) or with a fault at bus E."""
    try:
        inv = np.linalg.inv(_network_matrix(plant, fault_x))
    except np.linalg.LinAlgError:
        raise PhysicsError(f"{plant.source or plant.name}: the network equations are "
                           "singular (check the reactances)") from None
    return inv


def rhs(plant, x, u, Pm, Vref, u_pss=0.0, N_inv=None):
    """dx/dt of the nonlinear plant (no limits; see :func:`pipeline.physics.nonlinear.simulate`)."""
    m, e = plant.machine, plant.exciter
    Pe, Vt, i_d, _ = electrical(plant, x, u, N_inv)
    return np.array([m.omega0 * x[1],
                     (Pm - Pe - m.D * x[1]) / m.M,
                     (x[3] - x[2] - (m.xd - m.xd1) * i_d) / m.Td0,
                     (e.KA * (Vref - Vt + u_pss) - x[3]) / e.TA])


# -- operating point ---------------------------------------------------------------------
POSITIVE = {"machine": ("xd", "xd1", "xq", "Td0", "M", "omega0"), "exciter": ("KA", "TA"),
            "network": ("Vb",)}


def check_plant(plant):
    """Raise :class:`PhysicsError` unless the constants that divide are positive: a zero
    inertia or time constant has no model."""
    where = plant.source or plant.name or "plant"
    for part, names in POSITIVE.items():
        for name in names:
            value = getattr(getattr(plant, part), name)
            if not value > 0:
                raise PhysicsError(f"{where}: {part}.{name} = {value:g} must be positive")

def operating_point(plant, P=None, Vt=None, Q=None, guess=(0.6, 1.0)):
    """The equilibrium delivering electrical power ``P`` at terminal voltage ``Vt`` (or
    terminal reactive power ``Q``), with the UPFC at its settings; without arguments, the
    plant's nominal point (``plant.nominal``).

    Returns
    -------
    OperatingPoint

    Raises
    ------
    PhysicsError
        When the equations have no solution near a stable angle (0 < δ < π).
    """
    check_plant(plant)
    if P is None:
        P, Vt, Q = (plant.nominal.get(k) for k in ("P", "Vt", "Q"))
        if P is None:
            raise PhysicsError(f"{plant.source or plant.name}: no nominal operating point")
    if (Vt is None) == (Q is None):
        raise PhysicsError("give exactly one of Vt and Q for the operating point")
    u = plant.upfc.inputs() if plant.upfc is not None else np.zeros(4)
    N_inv = network_inverse(plant)
    target = Vt if Vt is not None else Q

    def residual(v):
        Pe, Vt_, _, Q_ = electrical(plant, np.array([v[0], 0.0, v[1], 0.0]), u, N_inv)
        return [Pe - P, (Vt_ if Vt is not None else Q_) - target]

    where = plant.source or plant.name or "plant"
    best = None
    for start in [guess] + [(d, e) for d in (0.3, 0.8, 1.3) for e in (1.0, 2.0, 3.5)]:
        sol, _, ok, _ = fsolve(residual, start, full_output=True, xtol=1e-13)
        if ok == 1 and max(abs(r) for r in residual(sol)) < 1e-9 and 0 < sol[0] < math.pi:
            if best is None or sol[0] < best[0]:          # the stable (smaller-angle) branch
                best = sol
        if best is not None and start == guess:
            break
    if best is None:
        raise PhysicsError(f"{where}: no operating point with P = {P:g} and "
                           f"{'Vt' if Vt is not None else 'Q'} = {target:g} "
                           "(no solution with 0 < δ < π)")
    delta, Eq = best
    x = np.array([delta, 0.0, Eq, 0.0])
    Pe, Vt_, i_d, Q_ = electrical(plant, x, u, N_inv)
    m = plant.machine
    x[3] = Eq + (m.xd - m.xd1) * i_d
    return OperatingPoint(x, u, Pe, Vt_ + x[3] / plant.exciter.KA, Pe, Q_, Vt_)


def idle_upfc(plant, P=None, Vt=None, Q=None):
    """The UPFC settings that exchange no power at the operating point, and that point.

    The shunt converter floats on bus E (``v_Et = v_E``: no current), and the series
    voltage, of the plant's magnitude ``mB``, is in quadrature with the line current (no
    real power through the DC link), lagging it. Solves δ, E'q, mE, δE, δB together.

    Returns
    -------
    (Plant, OperatingPoint)
        The plant with these settings, and its operating point.
    """
    if plant.upfc is None:
        raise PhysicsError("idle_upfc needs a plant with a UPFC")
    if P is None:
        P, Vt, Q = (plant.nominal.get(k) for k in ("P", "Vt", "Q"))
    if (Vt is None) == (Q is None) or P is None:
        raise PhysicsError("give P and exactly one of Vt and Q")
    where = plant.source or plant.name or "plant"
    best = _idle_search(_IdleEquations(plant, P, Vt, Q))
    if best is None:
        raise PhysicsError(f"{where}: no idle UPFC settings for P = {P:g}")
    delta, Eq, mE, dE, dB = best
    dE = math.atan2(math.sin(dE), math.cos(dE))
    dB = math.atan2(math.sin(dB), math.cos(dB))
    idle = replace(plant, upfc=replace(plant.upfc, mE=mE, deltaE=dE, deltaB=dB))
    return idle, operating_point(idle, P, Vt, Q, guess=(delta, Eq))


class _IdleEquations:
    """The equations of :func:`idle_upfc` in ``v = (δ, E'q, mE, δE, δB)``: the operating
    point (P, and Vt or Q), no shunt current, no real power through the series voltage."""

    def __init__(self, plant, P, Vt, Q):
        self.plant, self.P, self.Vt, self.Q = plant, P, Vt, Q
        self.N_inv = network_inverse(plant)
        self.mB, self.half = plant.upfc.mB, plant.upfc.Vdc / 2.0

    def state(self, v):
        delta, Eq, mE, dE, dB = v
        u = np.array([mE, dE, self.mB, dB])
        z = self.N_inv @ _sources(self.plant, delta, Eq, u)
        return u, z

    def series_voltage(self, dB):
        return self.mB * self.half * np.array([math.cos(dB), math.sin(dB)])

    def residual(self, v):
        u, z = self.state(v)
        i_t, v_t = _terminal(self.plant, z, v[1])
        Pe = v_t @ i_t
        target = math.hypot(*v_t) - self.Vt if self.Vt is not None \
            else (v_t[1] * i_t[0] - v_t[0] * i_t[1]) - self.Q
        i_B = z[4:6]
        return [Pe - self.P, target, z[2], z[3], self.series_voltage(v[4]) @ i_B]

    def lagging(self, v):
        """The series voltage lags the line current: ``v_B = −j·k·i_B`` with k > 0."""
        u, z = self.state(v)
        return (_J @ z[4:6]) @ self.series_voltage(v[4]) < 0


def _idle_search(equations):
    """The solution of ``equations`` with the smallest δ among the starts of the first δ
    that gives one (None if none does)."""
    best = None
    for d0 in (0.4, 0.8, 1.2):
        for dB0 in (-1.5, -0.5, 0.5, 1.5):
            sol, _, ok, _ = fsolve(equations.residual, [d0, 1.0, 0.9, d0, dB0],
                                   full_output=True, xtol=1e-13)
            if ok == 1 and max(map(abs, equations.residual(sol))) < 1e-9 \
                    and 0 < sol[0] < math.pi and sol[2] > 0:
                if equations.lagging(sol) and (best is None or sol[0] < best[0]):
                    best = sol
        if best is not None:          # starts go up in δ: the first found is the stable one
            break
    return best


# -- linearization -----------------------------------------------------------------------
@dataclass(frozen=True)
class Linearization:
    """The Heffron–Phillips constants and the state-space model at one operating point.

    ``K``: K1…K6 and, with a UPFC, kpe, kpde, kpb, kpdb (∂Pe/∂u), kqe… ((x_d − x'_d)∂i_d/∂u)
    and kve… (∂Vt/∂u) in the order ``mE, deltaE, mB, deltaB``. ``A`` (4 × 4) and ``B``
    (4 × 5: the four UPFC inputs, then ``PSS``, which adds to the exciter's reference).
    """

    K: dict
    A: np.ndarray
    B: np.ndarray
    op: OperatingPoint

    def to_model(self, name, inputs=UPFC_INPUTS + ("PSS",), location=""):
        """The model in the ``data/models`` schema, with the named input columns."""
        cols = [(UPFC_INPUTS + ("PSS",)).index(i) for i in inputs]
        return Model(name, self.A.copy(), self.B[:, cols].copy(), STATES, tuple(inputs),
                     location)


def _partials(plant, op, N_inv):
    """∂(Pe, Vt, i_d) / ∂(δ, E'q, u1…u4), exactly (N⁻¹ times ∂r)."""
    delta, Eq, u = op.x[0], op.x[2], op.u
    z = N_inv @ _sources(plant, delta, Eq, u)
    i_t, v_t = _terminal(plant, z, Eq)
    n, m = plant.network, plant.machine
    dr = np.zeros((8, 6))                             # columns: δ, E'q, mE, δE, mB, δB
    dr[4, 0], dr[5, 0] = n.Vb * math.cos(delta), -n.Vb * math.sin(delta)
    dr[1, 1] = -1.0
    if plant.upfc is not None:
        h = plant.upfc.Vdc / 2.0
        dr[2:4, 2] = h * math.cos(u[1]), h * math.sin(u[1])
        dr[2:4, 3] = -u[0] * h * math.sin(u[1]), u[0] * h * math.cos(u[1])
        dr[4:6, 4] = h * math.cos(u[3]), h * math.sin(u[3])
        dr[4:6, 5] = -u[2] * h * math.sin(u[3]), u[2] * h * math.cos(u[3])
    dz = N_inv @ dr
    di = dz[2:4] + dz[4:6] + dz[6:8]                  # ∂i_t (2 × 6)
    dv = np.array([m.xq * di[1], -m.xd1 * di[0]])
    dv[1, 1] += 1.0                                    # v_q = E'q − x'_d i_d
    dPe = dv.T @ i_t + di.T @ v_t
    Vt = math.hypot(*v_t)
    dVt = dv.T @ v_t / Vt
    return dPe, dVt, di[0]


def linearize(plant, op):
    """The Heffron–Phillips model of ``plant`` at ``op`` (analytic constants).

    Examples
    --------
    >>> from pipeline.physics.plant import Machine, Exciter, Network, Upfc, Plant, operating_point
    >>> plant = Plant(Machine(xd=1.0, xd1=0.3, xq=0.6, Td0=5.044, M=8.0),
    ...               Exciter(KA=50.0, TA=0.05), Network(0.1, 0.1, 0.1, 0.3, 1.0),
    ...               Upfc(0.4, -1.5, 0.08, -1.4))
    >>> lin = linearize(plant, operating_point(plant, P=0.8, Vt=1.0))
    >>> lin.A.shape, lin.B.shape
    ((4, 4), (4, 5))
    >>> bool(abs(lin.A[0, 1] - 377.0) < 1e-12)
    True
    """
    N_inv = network_inverse(plant)
    dPe, dVt, did = _partials(plant, op, N_inv)
    m, e = plant.machine, plant.exciter
    xdd = m.xd - m.xd1
    K = {"K1": dPe[0], "K2": dPe[1], "K3": 1.0 / (1.0 + xdd * did[1]), "K4": xdd * did[0],
         "K5": dVt[0], "K6": dVt[1]}
    for j, tag in enumerate(("e", "de", "b", "db")):
        K[f"kp{tag}"], K[f"kq{tag}"], K[f"kv{tag}"] = dPe[2 + j], xdd * did[2 + j], dVt[2 + j]
    A = np.array([[0.0, m.omega0, 0.0, 0.0],
                  [-K["K1"] / m.M, -m.D / m.M, -K["K2"] / m.M, 0.0],
                  [-K["K4"] / m.Td0, 0.0, -1.0 / (K["K3"] * m.Td0), 1.0 / m.Td0],
                  [-e.KA * K["K5"] / e.TA, 0.0, -e.KA * K["K6"] / e.TA, -1.0 / e.TA]])
    B = np.zeros((4, 5))
    for j, tag in enumerate(("e", "de", "b", "db")):
        B[:, j] = [0.0, -K[f"kp{tag}"] / m.M, -K[f"kq{tag}"] / m.Td0,
                   -e.KA * K[f"kv{tag}"] / e.TA]
    B[3, 4] = e.KA / e.TA
    return Linearization(K, A, B, op)


def numerical_jacobian(plant, op, step=1e-20):
    """``(A, B)`` of :func:`rhs` at ``op`` by the complex-step derivative (exact to
    rounding; independent of the analytic constants of :func:`linearize`)."""
    N_inv = network_inverse(plant)
    x0, u0 = op.x.astype(complex), op.u.astype(complex)
    A, B = np.zeros((4, 4)), np.zeros((4, 5))
    for k in range(4):
        x = x0.copy()
        x[k] += 1j * step
        A[:, k] = rhs(plant, x, u0, op.Pm, op.Vref, 0.0, N_inv).imag / step
    for k in range(4):
        u = u0.copy()
        u[k] += 1j * step
        B[:, k] = rhs(plant, x0, u, op.Pm, op.Vref, 0.0, N_inv).imag / step
    B[:, 4] = rhs(plant, x0, u0, op.Pm, op.Vref, 1j * step, N_inv).imag / step
    return A, B


# -- data files --------------------------------------------------------------------------
def load_plant(path, name):
    """A plant from ``[plants.NAME]`` of a physics data file (``data/physics/*.toml``)."""
    from pipeline.io.values import read_toml
    doc = read_toml(path)
    spec = doc.get("plants", {}).get(name)
    key = f"plants.{name}"
    if not isinstance(spec, dict):
        raise DataError(path, key, "missing")

    def part(cls, section, optional=False):
        values = spec.get(section)
        if values is None and optional:
            return None
        if not isinstance(values, dict):
            raise DataError(path, f"{key}.{section}", "missing (a table)")
        names = set(cls.__dataclass_fields__) - {"limits"}
        unknown = sorted(set(values) - names)
        if unknown:
            raise DataError(path, f"{key}.{section}.{unknown[0]}",
                            f"unknown key (known: {', '.join(sorted(names))})")
        for k, v in values.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise DataError(path, f"{key}.{section}.{k}", f"must be a finite number")
        try:
            return cls(**values)
        except TypeError as exc:
            raise DataError(path, f"{key}.{section}", str(exc)) from None

    upfc = part(Upfc, "upfc", optional=True)
    if upfc is not None and spec.get("angles_in_degrees", True):
        upfc = replace(upfc, deltaE=math.radians(upfc.deltaE), deltaB=math.radians(upfc.deltaB))
    location = spec.get("location", "")
    if not isinstance(location, str):
        raise DataError(path, f"{key}.location", "must be a string")
    nominal = spec.get("operating_point", {})
    if not isinstance(nominal, dict) or set(nominal) - {"P", "Vt", "Q"} or \
            any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in nominal.values()):
        raise DataError(path, f"{key}.operating_point", "must be a table of numbers P and "
                                                        "Vt or Q")
    unknown = sorted(set(spec) - {"location", "machine", "exciter", "network", "upfc",
                                  "operating_point", "angles_in_degrees"})
    if unknown:
        raise DataError(path, f"{key}.{unknown[0]}", "unknown key")
    return Plant(part(Machine, "machine"), part(Exciter, "exciter"), part(Network, "network"),
                 upfc, name, str(path), location, dict(nominal))
