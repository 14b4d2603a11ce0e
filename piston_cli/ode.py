"""The macroscopic model: paper eqs. 1-3 ("ideal") and the enskog closure (docs/theory.md 1-2).

Right-hand sides are pure functions of the state; :func:`run_ode` is the one driver, built on
the DOP853 integrator of :mod:`piston_cli.ode_solver` (scipy's ``solve_ivp`` for the other
methods), that streams the recorded observables into a sink.

Physics (k_B = 1, lengths in sigma, masses in m)
-------------------------------------------------
Chamber i holds N_i disks at temperature T_i; X_1 = x, X_2 = Lx - x are the nominal lengths and
l_i the accessible ones (l_i = X_i for "ideal"; l_i = X_i - sigma for "enskog", a chamber without
disks keeps l_i = X_i). With F_i the force of gas i on the piston (positive numbers, F_1 pushes
right, F_2 pushes left), Z_i the compressibility factor and zeta_i the Haff cooling rate,

    M dv/dt = F_1 - F_2,   N_1 dT_1/dt = -F_1 v - N_1 zeta_1 T_1,   N_2 dT_2/dt = +F_2 v - N_2 zeta_2 T_2,
    dD/dt = N_1 zeta_1 T_1 + N_2 zeta_2 T_2          (D: energy dissipated)

* ideal (eqs. 1-3): F_i = N_i T_i / X_i, Z_i = 1, zeta_i = gamma_i sqrt(T_i) / X_i with
  gamma_i = A (1 - alpha^2) N_i / Ly, A = sqrt(pi) sigma sqrt(k_B/m). Equivalent to
  d(X_i T_i)/dt = -gamma_i T_i^(3/2) (the conservative form of eq. 2, integrated as such).
* enskog (docs/theory.md section 2): eta_i = pi sigma^2 N_i / (4 X_i Ly),
  F_i = N_i T_i Z(eta_i) / l_i, zeta_i = A (1 - alpha^2) n_i g(eta_i) sqrt(T_i),
  n_i = N_i / (X_i Ly), with Henderson's g = (1 - 7 eta/16)/(1 - eta)^2 and
  Z = (1 + eta^2/8)/(1 - eta)^2. With Z = g = 1 and l_i = X_i
  (i.e. an excluded diameter ``sigma_ex = 0`` at fixed A) the enskog right-hand side *is* the
  ideal one (tested to rounding).
  Range: the formulas are good to 1-2 % up to eta ~ 0.6 (``ETA_RANGE``); the first time a chamber
  exceeds it is recorded as the attribute ``closure_out_of_range_time``. Henderson's Z and g have
  a pole at eta = 1, above close packing eta_cp = 0.9069, which a chamber would reach before
  l_i = 0 when N_i pi sigma / (4 Ly) > 1 (e.g. N1 = 100, Ly = 50). To stay finite everywhere the
  closure uses a regularised area fraction: eta_eff = eta up to ``ETA_SWITCH`` = 0.8, then the C^1
  continuation eta_eff = eta_cp - (eta_cp - 0.8) exp(-(eta - 0.8)/(eta_cp - 0.8)), which
  saturates at eta_cp (Z <= 127.3, g <= 69.6); the first time it is used is recorded as
  ``closure_regularized_time``. A chamber whose nominal area fraction reaches eta_cp is jammed:
  the enskog run stops there with stop reason "collapse" and ``collapse_kind = "jammed"`` (the
  MD also ends in a close-packed layer; the ideal model collapses at l_i -> 0 instead,
  ``collapse_kind = "finite-time"``).
* Constant-pressure variant (fig. 4, ``cfg.P2``): N2 = 0 and F_2 = P2 Ly is a constant force on
  the piston's right face; the right "temperature" is not a state variable and is written as 0
  (like every chamber without disks), the right force as F_2. Energy bookkeeping then includes the
  work of the reservoir: kinetic + piston + dissipated + F_2 (x - x0) = initial energy.
* A chamber with N_i = 0 exerts no force and has temperature 0 in the output. If the piston
  reaches the wall of an empty chamber (N_i = 0, no reservoir stopping it), it bounces
  elastically (v -> -v, at l_i = ``WALL_BOUNCE`` L_acc; the time error is ~ 1e-10 Lx / |v|).
* M = inf: the piston stays at x0 (v = 0), the chambers only cool. alpha = 1: no dissipation.
* ``ode.piston_friction`` (docs/theory.md 8): the friction gamma_i of each gas (T7.5, contact
  density from F_i) brakes the piston, heats gas i by gamma_i v^2, and the piston's kinetic
  temperature Tp exchanges the heat (gamma_i/M)(T_i - Tp) with each gas; a sixth variable
  y[5] = Tp / T_h. Energy: kinetic + M v^2/2 + Tp/2 + dissipated = initial energy.
* An inelastic piston (``cfg.alpha_p`` < 1 on a face, docs/theory.md 10):
  zeta_i gains the cooling of gas i through its face, (1 - alpha_p,i) (Z_i / l_i)
  sqrt(2 T_i / (pi m)) (:func:`face_cooling`); with alpha_p = 1 the term is not evaluated at all.

Integration variables and tolerances
-------------------------------------
The state spans many decades (T ~ t^-2 falls below 1e-8 and keeps falling; l_i, T_i -> 0 at a
collapse), so the solver works in variables in which one tolerance means the same everywhere:

    y = [q, w, u_1, u_2, D],   q = ln(l_1 / l_2),  u_i = ln(l_i T_i),  w = v / c,  c = sqrt(T_h / m)

* q: x = s_1 + L_acc / (1 + e^-q) with L_acc = l_1 + l_2 (fixed). An absolute error dq is the
  relative error of l_1 and of l_2 at the same time, so the position keeps ``rtol`` relative
  digits right down to the wall (l_i = 1e-14 L_acc at a collapse).
* u_i: log of the "energy" E_i = l_i T_i (for "ideal" exactly the conservative variable of eq. 2,
  du_i/dt = -zeta_i); an absolute error du is a relative error of T_i at every temperature.
* w: the piston velocity in units of a thermal speed, T_h = 1/(1/T_1 + 1/T_2) (over chambers with
  disks; dominated by the colder one, whose temperature sets the velocity scale near its
  collapse, where v ~ sqrt(T_1)). It keeps O(1) relative size as the whole system cools.
* D: dissipated energy, in absolute terms.
Tolerances passed to the integrator (per component): q, u_i: atol = cfg.ode.rtol (relative precision
of the underlying positive quantity), rtol = 100 eps; w: rtol = cfg.ode.rtol, atol = cfg.ode.atol
times the running velocity scale max(sqrt(m/M), max |w| over the last chunk); D: rtol =
cfg.ode.rtol, atol = cfg.ode.atol times the initial total energy.

Method
------
Default DOP853: the problem is smooth, non-stiff (the only fast time scale is the piston
oscillation, which has to be resolved anyway since it is the observable) and oscillatory, and it
needs tight tolerances (1e-10) over up to 1e12 time units; an 8th-order explicit method is the
cheapest there. Measured (scipy 1.17, this machine), fig.-1 parameters with v0 = 1e-3, t_end = 1e7,
50 samples/decade, rtol = 1e-10, error = max relative error of x(t) - Lx/2 against a reference
run (DOP853, rtol = 1e-13):
    method   nfev    wall    err x        err T1     | collapse run (T2 = 0.8, alpha = 0.95): nfev, wall, err x
    DOP853   5274    0.05 s  8.8e-11      1.9e-12    |  3065  0.03 s  3.3e-11
    RK45    13509    0.14 s  2.7e-10      6.3e-12    |  4856  0.05 s  2.1e-11
    Radau   56477    1.51 s  2.2e-11      4.0e-13    | 21666  0.57 s  8.6e-12
    BDF      8807    0.43 s  1.0e-8       3.4e-10    |  5026  0.22 s  1.3e-9 (t_c off by 6e-9 rel.)
    LSODA    6798    0.09 s  5.5e-9       1.3e-10    |  2275  0.03 s  4.3e-11

DOP853 is the fastest at the requested accuracy (LSODA's Adams/BDF are 60x less accurate on the
oscillation at the same rtol; Radau is as accurate but 30x slower in wall time). Stiffness only
appears in one corner: the enskog closure with a chamber squeezed far beyond close packing
(regularised Z ~ 127 against l_i -> 0, e.g. N1 = 1000, N2 = 1), where the piston oscillation gets
fast and weakly damped and DOP853 runs at its stability limit (t_end = 1e7: DOP853 830k nfev,
7.4 s; Radau 42k, 1.9 s; LSODA 710k, 12 s). The driver detects this (a chunk call that runs out of
its wall-time budget with h * rho(J) > 1.5, rho the spectral radius of the Jacobian; 0.3-0.4 when
DOP853 is accuracy-limited) and finishes that chunk with Radau (same case: 26k nfev, 0.4 s,
agreeing with the pure-DOP853 run to 1e-12); the next chunk starts with DOP853 again. The
attribute ``stiff_switches`` counts these. Over t_end = 1e12 that corner stays expensive (the
oscillation is resolved even by Radau): it streams and can be interrupted, but does not finish in
seconds.

Integrators: DOP853 is :mod:`piston_cli.ode_solver`, a numpy-only implementation that follows
``scipy.integrate.solve_ivp``'s DOP853 operation for operation (a run gives the same numbers to the
last bit; tests/test_ode_solver.py). The reason is the import: ``scipy.integrate`` costs 0.5-0.7 s
to import (its package imports scipy.optimize, special, sparse and linalg), more than the 0.6 s
start-up budget of a whole small run (docs/startup.md); a DOP853 run imports no scipy at all.
RK45, Radau, BDF, LSODA and the stiffness fallback are scipy's ``solve_ivp``, imported when a run
first needs one of them (:func:`_solver`).

Chunking, streaming, interruption
----------------------------------
The integrator is called once per chunk of at most ``CHUNK_SAMPLES`` sample times, and each call is
also cut after ``CHUNK_SECONDS`` of wall time (a terminal "yield" event, which also fires on
``control.stop_requested``), so long runs (t_end = 1e12, or alpha = 1 oscillating forever) stream
their samples and can be interrupted a few times per second. Samples come from the solver's dense
output at the sample times (t_eval). Between calls the driver appends the new samples to the sink,
polls ``control.stop_requested`` and calls ``control.report``. The step size carries over from one
call to the next.

Stops (terminal events)
-----------------------
* "collapse": a chamber with disks reaches l_i = ``COLLAPSE_LENGTH`` * L_acc (1e-14: the finite-time
  collapse of eq. 9, x ~ (t_c - t)^2, is then within ~1e-7 t_c of its end; well before the solver's
  step size hits round-off), or its energy E_i falls below ``COLLAPSE_ENERGY`` times its initial
  value, or the solver fails with a chamber already below 1e-6 L_acc. ``collapse_time`` and
  ``collapse_side`` ("left"/"right") go to the sink's attributes and the result, with
  ``collapse_time_extrapolated``: the end of the collapse extrapolated from the local power law
  l ~ (t_c - t)^beta at the event (exact for eq. 9, where it matches t_c to 1e-13).
* "wall_distance": X_1 or X_2 (nominal lengths) below cfg.stop.wall_distance.
* "temperature_ratio": min(T_1, T_2)/max(T_1, T_2) below cfg.stop.temperature_ratio (only when
  both chambers hold disks).
* "interrupted": control.stop_requested was set.
The output ends at the last sample time before the stop: no extra sample is written at the stop
time, so every run's samples lie on the shared recording grid (the final state is in the result
and in the attributes ``final_*``). Nothing non-finite is ever written (checked before appending).
Attributes are only set when they have a value (``collapse_time`` is absent without a collapse).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from piston_cli import hard_disks, ode_solver
from piston_cli.config import RunConfig
from piston_cli.hard_disks import (_ETA_SPAN, ETA_CLOSE_PACKING, ETA_SWITCH,  # noqa: F401 (re-exported)
                                   eta_regularized, henderson_g, henderson_Z)
from piston_cli.result import RunResult
from piston_cli import kinetics
from piston_cli.kinetics import friction_from_force

__all__ = [
    "ETA_RANGE",
    "ETA_SWITCH",
    "OdeParams",
    "OdeResult",
    "params_from_config",
    "eta_regularized",
    "henderson_g",
    "henderson_Z",
    "closure_ideal",
    "closure_enskog",
    "physical_rhs",
    "rhs",
    "to_state",
    "from_state",
    "observables",
    "run_ode",
]

ETA_RANGE = 0.6  # the fluid formulas are good to 1-2 % up to here (docs/theory.md section 2)
COLLAPSE_LENGTH = 1e-14  # l_i / L_acc at which a chamber counts as collapsed
COLLAPSE_ENERGY = 1e-250  # E_i / E_i(0) at which a chamber counts as collapsed (underflow guard)
WALL_BOUNCE = 1e-10  # l_i / L_acc at which the piston bounces off the wall of an empty chamber
CHUNK_SAMPLES = 256  # sample times per integrator call
CHUNK_SECONDS = 0.2  # wall seconds per integrator call (then the driver polls and reports)
_RTOL_MIN = ode_solver.RTOL_MIN  # the integrators raise smaller relative tolerances to this

# --------------------------------------------------------------------------------------------
# Parameters


@dataclass(frozen=True)
class OdeParams:
    """Everything the right-hand side needs (derived quantities are filled in on creation).

    ``A`` (the Haff prefactor sqrt(pi) sigma sqrt(k_B/m)) and ``sigma_ex`` (the excluded diameter
    of the enskog closure: accessible lengths, area fractions) are separate on purpose: the limit
    "sigma -> 0" of the closure is sigma_ex -> 0 at fixed A (at fixed A the ideal model is still
    dissipative; with A -> 0 too it would be trivially elastic).
    """

    N1: float
    N2: float
    M: float  # math.inf: fixed piston
    m: float
    Lx: float
    Ly: float
    A: float
    dissipation: float  # 1 - alpha^2
    sigma_ex: float  # excluded diameter for "enskog" (ignored by "ideal")
    F_res: float = 0.0  # constant reservoir force on the right face (P2 * Ly), 0 without
    closure: str = "ideal"
    friction: bool = False  # the piston's friction and temperature (docs/theory.md 8)
    alpha_p: tuple[float, float] = (1.0, 1.0)  # restitution of the piston's (left, right) face
    # derived (filled in __post_init__)
    s1: float = field(default=0.0, init=False)  # X_1 - l_1
    s2: float = field(default=0.0, init=False)  # X_2 - l_2
    L_acc: float = field(default=0.0, init=False)  # l_1 + l_2
    gamma1: float = field(default=0.0, init=False)
    gamma2: float = field(default=0.0, init=False)
    k1: float = field(default=0.0, init=False)  # eta_1 = k1 / X_1
    k2: float = field(default=0.0, init=False)
    fixed: bool = field(default=False, init=False)
    invM: float = field(default=0.0, init=False)
    lossy_piston: bool = field(default=False, init=False)  # a face with alpha_p < 1

    def __post_init__(self):
        if self.closure not in ("ideal", "enskog"):
            raise ValueError(f"closure = {self.closure!r}: must be 'ideal' or 'enskog'")
        ens = self.closure == "enskog"
        s1 = self.sigma_ex if (ens and self.N1 > 0) else 0.0
        s2 = self.sigma_ex if (ens and self.N2 > 0) else 0.0
        put = lambda k, v: object.__setattr__(self, k, v)
        put("s1", s1)
        put("s2", s2)
        put("L_acc", self.Lx - s1 - s2)
        put("gamma1", self.A * self.dissipation * self.N1 / self.Ly)
        put("gamma2", self.A * self.dissipation * self.N2 / self.Ly)
        put("k1", math.pi * self.sigma_ex**2 * self.N1 / (4.0 * self.Ly))
        put("k2", math.pi * self.sigma_ex**2 * self.N2 / (4.0 * self.Ly))
        put("fixed", math.isinf(self.M))
        put("invM", 0.0 if math.isinf(self.M) else 1.0 / self.M)
        put("lossy_piston", tuple(self.alpha_p) != (1.0, 1.0))
        if not self.L_acc > 0:
            raise ValueError("no accessible length: Lx <= excluded diameters")


def params_from_config(cfg: RunConfig) -> OdeParams:
    """The model parameters of a run configuration (closure from cfg.ode.closure)."""
    return OdeParams(
        N1=float(cfg.N1),
        N2=float(cfg.N2),
        M=float(cfg.M),
        m=float(cfg.m),
        Lx=float(cfg.Lx),
        Ly=float(cfg.Ly),
        A=hard_disks.haff_constant(cfg.sigma, cfg.m),
        dissipation=1.0 - cfg.alpha * cfg.alpha,
        sigma_ex=float(cfg.sigma),
        F_res=0.0 if cfg.F2 is None else float(cfg.F2),
        closure=cfg.ode.closure,
        friction=bool(cfg.ode.piston_friction),
        alpha_p=tuple(cfg.alpha_p),
    )


# --------------------------------------------------------------------------------------------
# Closures (pure functions of the physical state)

def face_cooling(p: OdeParams, face: int, N: float, Zl: float, T: float) -> float:
    """Cooling rate (per unit of the gas's energy N T) of gas ``face`` (0: left) through its
    face of the piston: kinetics.piston_face_loss_rate / (N T), at the contact density
    n_c = P / T = N Z / (l Ly) (contact theorem; Z / l = 1 / X for the ideal closure)."""
    if not T > 0.0:
        return 0.0
    return float(kinetics.piston_face_loss_rate(p.alpha_p[face], N * Zl / p.Ly, T, p.Ly, p.m)) / (N * T)


def closure_ideal(p: OdeParams, X1, X2, l1, l2, T1, T2):
    """Eqs. 1-3: returns (F1, F2, Z1, Z2, zeta1, zeta2); F2 includes the reservoir force.
    zeta_i includes the cooling through an inelastic piston face (face_cooling)."""
    F1 = Z1 = z1 = 0.0
    F2, Z2, z2 = p.F_res, 0.0, 0.0
    if p.N1 > 0:
        F1, Z1, z1 = p.N1 * T1 / X1, 1.0, p.gamma1 * math.sqrt(T1) / X1
        if p.lossy_piston:
            z1 += face_cooling(p, 0, p.N1, 1.0 / X1, T1)
    if p.N2 > 0:
        F2, Z2, z2 = F2 + p.N2 * T2 / X2, 1.0, p.gamma2 * math.sqrt(T2) / X2
        if p.lossy_piston:
            z2 += face_cooling(p, 1, p.N2, 1.0 / X2, T2)
    return F1, F2, Z1, Z2, z1, z2


def closure_enskog(p: OdeParams, X1, X2, l1, l2, T1, T2):
    """docs/theory.md 2: returns (F1, F2, Z1, Z2, zeta1, zeta2); F2 includes the reservoir force.

    With sigma_ex = 0 every factor is exactly 1 and l_i = X_i: identical to :func:`closure_ideal`.
    zeta_i includes the cooling through an inelastic piston face (face_cooling).
    """
    F1 = Z1 = z1 = 0.0
    F2, Z2, z2 = p.F_res, 0.0, 0.0
    c = p.A * p.dissipation / p.Ly
    if p.N1 > 0:
        eta = p.k1 / X1
        Z1 = henderson_Z(eta)
        F1 = p.N1 * T1 * Z1 / l1
        z1 = c * p.N1 * henderson_g(eta) * math.sqrt(T1) / X1
        if p.lossy_piston:
            z1 += face_cooling(p, 0, p.N1, Z1 / l1, T1)
    if p.N2 > 0:
        eta = p.k2 / X2
        Z2 = henderson_Z(eta)
        F2 = F2 + p.N2 * T2 * Z2 / l2
        z2 = c * p.N2 * henderson_g(eta) * math.sqrt(T2) / X2
        if p.lossy_piston:
            z2 += face_cooling(p, 1, p.N2, Z2 / l2, T2)
    return F1, F2, Z1, Z2, z1, z2


_CLOSURES = {"ideal": closure_ideal, "enskog": closure_enskog}


def friction_terms(p: OdeParams, F1: float, F2: float, T1: float, T2: float):
    """(gamma_1, gamma_2): the piston's friction from each gas (docs/theory.md T7.5, contact
    density from the closure's force; the reservoir of fig. 4 has none); zeros without friction."""
    if not p.friction or p.fixed:
        return 0.0, 0.0
    g1 = friction_from_force(F1, T1, p.m) if p.N1 > 0 else 0.0
    g2 = friction_from_force(F2 - p.F_res, T2, p.m) if p.N2 > 0 else 0.0
    return g1, g2


def physical_rhs(p: OdeParams, x: float, v: float, T1: float, T2: float, Tp: float = 0.0):
    """Time derivatives (dx, dv, dT1, dT2, dD) in physical variables (reference form); with
    ``p.friction`` also dTp, the piston temperature's (docs/theory.md 8)."""
    X1, X2 = x, p.Lx - x
    l1, l2 = X1 - p.s1, X2 - p.s2
    F1, F2, Z1, Z2, z1, z2 = _CLOSURES[p.closure](p, X1, X2, l1, l2, T1, T2)
    g1, g2 = friction_terms(p, F1, F2, T1, T2)
    dv = 0.0 if p.fixed else (F1 - F2 - (g1 + g2) * v) * p.invM
    # friction work heats each gas by gamma_i v^2, heat (gamma_i/M)(T_i - Tp) flows to the piston
    h1 = g1 * v * v - g1 * p.invM * (T1 - Tp)
    h2 = g2 * v * v - g2 * p.invM * (T2 - Tp)
    dT1 = ((-F1 * v + h1) / p.N1 - z1 * T1) if p.N1 > 0 else 0.0
    dT2 = (((F2 - p.F_res) * v + h2) / p.N2 - z2 * T2) if p.N2 > 0 else 0.0
    dD = p.N1 * z1 * T1 + p.N2 * z2 * T2
    out = (0.0 if p.fixed else v), dv, dT1, dT2, dD
    if p.friction:
        out += (2.0 * p.invM * (g1 * (T1 - Tp) + g2 * (T2 - Tp)),)
    return out


# --------------------------------------------------------------------------------------------
# Integration variables


def _split(p: OdeParams, q: float):
    """(l1, l2, ln l1, ln l2) from q = ln(l1/l2), accurate near both walls."""
    L = p.L_acc
    if q >= 0.0:
        e = math.exp(-q)
        lp = math.log1p(e)
        return L / (1.0 + e), L * e / (1.0 + e), math.log(L) - lp, math.log(L) - q - lp
    e = math.exp(q)
    lp = math.log1p(e)
    return L * e / (1.0 + e), L / (1.0 + e), math.log(L) + q - lp, math.log(L) - lp


def _thermal(p: OdeParams, lnT1: float, lnT2: float):
    """(c, p1, p2): velocity scale c = sqrt(T_h/m), T_h = 1/(1/T1 + 1/T2) over chambers with
    disks, and the weights of d ln T_h = p1 d ln T1 + p2 d ln T2."""
    if p.N1 > 0 and p.N2 > 0:
        a, b = -lnT1, -lnT2
        mx = a if a > b else b
        lse = mx + math.log(math.exp(a - mx) + math.exp(b - mx))
        return math.exp(0.5 * (-lse - math.log(p.m))), math.exp(a - lse), math.exp(b - lse)
    if p.N1 > 0:
        return math.exp(0.5 * (lnT1 - math.log(p.m))), 1.0, 0.0
    if p.N2 > 0:
        return math.exp(0.5 * (lnT2 - math.log(p.m))), 0.0, 1.0
    return math.sqrt(1.0 / p.m), 0.0, 0.0


def rhs(t: float, y, p: OdeParams):
    """dy/dt for y = [q, w, u1, u2, D] (module docstring). Pure; never divides by zero for a
    state with 0 < l_i and finite u_i."""
    q, w, u1, u2 = y[0], y[1], y[2], y[3]
    l1, l2, ll1, ll2 = _split(p, q)
    X1, X2 = l1 + p.s1, l2 + p.s2
    lnT1 = u1 - ll1
    lnT2 = u2 - ll2
    T1 = math.exp(lnT1) if p.N1 > 0 else 0.0
    T2 = math.exp(lnT2) if p.N2 > 0 else 0.0
    if p.closure == "ideal":
        F1, F2, Z1, Z2, z1, z2 = closure_ideal(p, X1, X2, l1, l2, T1, T2)
    else:
        F1, F2, Z1, Z2, z1, z2 = closure_enskog(p, X1, X2, l1, l2, T1, T2)
    c, p1, p2 = _thermal(p, lnT1, lnT2)
    if p.fixed:
        v = dq = dw = 0.0
    else:
        v = w * c
        dq = v * p.L_acc / (l1 * l2)
    du1 = ((1.0 - Z1) * v / l1 - z1) if p.N1 > 0 else 0.0
    du2 = ((Z2 - 1.0) * v / l2 - z2) if p.N2 > 0 else 0.0
    g1 = g2 = Tp = 0.0
    if p.friction and not p.fixed:
        # y[5] = Tp / T_h with T_h = m c^2 (docs/theory.md 8)
        g1, g2 = friction_terms(p, F1, F2, T1, T2)
        Tp = y[5] * p.m * c * c
        if p.N1 > 0:
            du1 += (g1 * v * v - g1 * p.invM * (T1 - Tp)) / (p.N1 * T1)
        if p.N2 > 0:
            du2 += (g2 * v * v - g2 * p.invM * (T2 - Tp)) / (p.N2 * T2)
    dlnTh = 0.0
    if not p.fixed:
        dlnTh = p1 * (du1 - v / l1) + p2 * (du2 + v / l2)
        dw = (F1 - F2 - (g1 + g2) * v) * p.invM / c - 0.5 * w * dlnTh
    dD = p.N1 * z1 * T1 + p.N2 * z2 * T2
    if not p.friction:
        return [dq, dw, du1, du2, dD]
    dTp = 2.0 * p.invM * (g1 * (T1 - Tp) + g2 * (T2 - Tp))
    dth = 0.0 if p.fixed else dTp / (p.m * c * c) - y[5] * dlnTh
    return [dq, dw, du1, du2, dD, dth]


def to_state(p: OdeParams, x: float, v: float, T1: float, T2: float, D: float = 0.0) -> np.ndarray:
    """Integration variables from the physical state (temperatures of empty chambers ignored)."""
    l1, l2 = x - p.s1, p.Lx - x - p.s2
    if not (l1 > 0 and l2 > 0):
        raise ValueError(f"x = {x}: no accessible length left (l1 = {l1}, l2 = {l2})")
    u1 = math.log(l1 * T1) if p.N1 > 0 else 0.0
    u2 = math.log(l2 * T2) if p.N2 > 0 else 0.0
    lnT1 = math.log(T1) if p.N1 > 0 else 0.0
    lnT2 = math.log(T2) if p.N2 > 0 else 0.0
    c = _thermal(p, lnT1, lnT2)[0]
    y = [math.log(l1) - math.log(l2), 0.0 if p.fixed else v / c, u1, u2, D]
    if p.friction:
        y.append(0.0)  # the piston starts at v exactly, as in the MD: Tp(0) = 0
    return np.array(y)


def state_size(p: OdeParams) -> int:
    """Number of integration variables: 5, or 6 with the piston temperature."""
    return 6 if p.friction else 5


def _split_vec(p: OdeParams, q: np.ndarray):
    L = p.L_acc
    e = np.exp(-np.abs(q))
    big, small = L / (1.0 + e), L * e / (1.0 + e)
    pos = q >= 0
    l1 = np.where(pos, big, small)
    l2 = np.where(pos, small, big)
    lp = np.log1p(e)
    ll1 = np.where(pos, math.log(L) - lp, math.log(L) + q - lp)
    ll2 = np.where(pos, math.log(L) - q - lp, math.log(L) - lp)
    return l1, l2, ll1, ll2


def _eta_reg_vec(eta: np.ndarray) -> np.ndarray:
    hi = ETA_CLOSE_PACKING - _ETA_SPAN * np.exp(-(np.maximum(eta, ETA_SWITCH) - ETA_SWITCH) / _ETA_SPAN)
    return np.where(eta <= ETA_SWITCH, eta, hi)


def _forces_vec(p: OdeParams, X1, X2, l1, l2, T1, T2):
    """Vectorised (F1, F2) of the closure (same formulas as closure_ideal / closure_enskog)."""
    F1 = np.zeros_like(X1)
    F2 = np.full_like(X1, p.F_res)
    for N, k, X, l, T, out in ((p.N1, p.k1, X1, l1, T1, F1), (p.N2, p.k2, X2, l2, T2, F2)):
        if N <= 0:
            continue
        if p.closure == "ideal":
            out += N * T / X
        else:
            e = _eta_reg_vec(k / X)
            out += N * T * ((1.0 + e * e / 8.0) / ((1.0 - e) * (1.0 - e))) / l
    return F1, F2


def _thermal_vec(p: OdeParams, lnT1, lnT2):
    lm = math.log(p.m)
    if p.N1 > 0 and p.N2 > 0:
        return np.exp(0.5 * (-np.logaddexp(-lnT1, -lnT2) - lm))
    if p.N1 > 0:
        return np.exp(0.5 * (lnT1 - lm))
    if p.N2 > 0:
        return np.exp(0.5 * (lnT2 - lm))
    return np.full_like(lnT1, math.sqrt(1.0 / p.m))


def observables(p: OdeParams, Y: np.ndarray) -> dict[str, np.ndarray]:
    """The recorded observables (float64 arrays) from integration states Y of shape (5, n)."""
    Y = np.asarray(Y, dtype=np.float64).reshape(state_size(p), -1)
    q, w, u1, u2, D = Y[:5]
    l1, l2, ll1, ll2 = _split_vec(p, q)
    X1, X2 = l1 + p.s1, l2 + p.s2
    x = np.where(q < 0, p.s1 + l1, p.Lx - p.s2 - l2)
    lnT1, lnT2 = u1 - ll1, u2 - ll2
    T1 = np.exp(lnT1) if p.N1 > 0 else np.zeros_like(q)
    T2 = np.exp(lnT2) if p.N2 > 0 else np.zeros_like(q)
    F1, F2 = _forces_vec(p, X1, X2, l1, l2, T1, T2)
    c = _thermal_vec(p, lnT1, lnT2)
    v = np.zeros_like(q) if p.fixed else w * c
    Tp = Y[5] * p.m * c * c if p.friction else None
    out = {
        "piston/position": x,
        "piston/velocity": v,
        "left/temperature": T1,
        "right/temperature": T2,
        "left/force": F1,
        "right/force": F2,
        "energy/kinetic": p.N1 * T1 + p.N2 * T2,
        "energy/piston": np.zeros_like(q) if p.fixed else 0.5 * p.M * v * v + (0.0 if Tp is None else 0.5 * Tp),
        "energy/dissipated": D.copy(),
    }
    if Tp is not None:
        out["piston/temperature"] = Tp
    return out


def from_state(p: OdeParams, y) -> dict[str, float]:
    """Physical state (x, v, T1, T2, D and the observables) of one integration state."""
    obs = observables(p, np.asarray(y, dtype=np.float64).reshape(state_size(p), 1))
    return {
        "x": float(obs["piston/position"][0]),
        "v": float(obs["piston/velocity"][0]),
        "T1": float(obs["left/temperature"][0]),
        "T2": float(obs["right/temperature"][0]),
        "F1": float(obs["left/force"][0]),
        "F2": float(obs["right/force"][0]),
        "D": float(y[4]),
    }


def _logit(r: float) -> float:
    return math.log(r) - math.log1p(-r)


# --------------------------------------------------------------------------------------------
# Driver


#: The ODE result is the run result of every model (piston_cli/result.py).
OdeResult = RunResult


def _event(fun, terminal: bool, direction: float):
    fun.terminal = terminal
    fun.direction = direction
    return fun


class _Yield:
    """Terminal event that ends an integrator call after a wall-time budget or on a stop request.

    It returns +1 until it fires; at that call (time t*) it returns 0 and afterwards t* - t, so
    the event root finder (Brent's) puts the event at t* exactly (the end of the current step).
    It also remembers the last step size, to restart the next call without a new initial-step
    search.
    """

    terminal = True
    direction = -1.0

    def __init__(self, control):
        self.control = control
        self.h = None
        self._t_last = None
        self.t_last, self.y_last = None, None

    def reset(self, seconds: float, t0: float):
        self.deadline = time.monotonic() + seconds
        self.t_mark = None
        self._t_last = t0
        self.t_last, self.y_last = t0, None
        self.h_max = 0.0

    def __call__(self, t, y):
        if self._t_last is not None and t > self._t_last:
            self.h = t - self._t_last
            self.h_max = max(self.h_max, self.h)
            self._t_last = t
            self.t_last, self.y_last = t, np.array(y, dtype=np.float64)
        if self.t_mark is not None:
            return self.t_mark - t
        if time.monotonic() > self.deadline or (self.control is not None and self.control.stop_requested):
            self.t_mark = t
            return 0.0
        return 1.0


class _FirstTimes:
    """Keeps first times of the non-terminal closure-range events."""

    def __init__(self):
        self.first = {}

    def note(self, key, t):
        if key not in self.first or t < self.first[key]:
            self.first[key] = float(t)


def _build_events(p: OdeParams, cfg: RunConfig, y0: np.ndarray):
    """Terminal physical events [(name, side, fun)] and non-terminal range events [(key, fun)]."""
    terminal = []
    L = p.L_acc
    q_lo = _logit(COLLAPSE_LENGTH)  # l1 / L_acc = COLLAPSE_LENGTH
    for side, N, sign in (("left", p.N1, 1.0), ("right", p.N2, -1.0)):
        if N > 0:
            terminal.append(("collapse", side, _event(lambda t, y, s=sign: s * y[0] - q_lo, True, -1.0)))
            k = 2 if side == "left" else 3
            u_lo = y0[k] + math.log(COLLAPSE_ENERGY)
            terminal.append(("collapse", side, _event(lambda t, y, k=k, u=u_lo: y[k] - u, True, -1.0)))
        elif not p.fixed:
            qb = _logit(WALL_BOUNCE)
            terminal.append(("bounce", side, _event(lambda t, y, s=sign: s * y[0] - qb, True, -1.0)))
    if p.closure == "enskog" and not p.fixed:
        # A chamber squeezed to close packing is jammed: that is the enskog model's collapse
        # (the MD ends in a close-packed layer too; the fluid formulas mean nothing beyond it).
        terminal += [("jammed", side, ev) for side, ev in _area_fraction_events(p, ETA_CLOSE_PACKING, True)]
    d = cfg.stop.wall_distance
    if d is not None and not p.fixed:
        for side, s_off, sign in (("left", p.s1, 1.0), ("right", p.s2, -1.0)):
            r = (d - s_off) / L
            if 0.0 < r < 1.0:
                qd = _logit(r)
                terminal.append(("wall_distance", side, _event(lambda t, y, s=sign, qd=qd: s * y[0] - qd, True, -1.0)))
    ratio = cfg.stop.temperature_ratio
    if ratio is not None and p.N1 > 0 and p.N2 > 0:
        lim = -math.log(ratio)

        def tr(t, y):
            _, _, ll1, ll2 = _split(p, y[0])
            return lim - abs((y[2] - ll1) - (y[3] - ll2))

        terminal.append(("temperature_ratio", None, _event(tr, True, -1.0)))
    ranges = []
    for key, eta_lim in (("closure_out_of_range_time", ETA_RANGE), ("closure_regularized_time", ETA_SWITCH)):
        if key == "closure_regularized_time" and p.closure != "enskog":
            continue
        ranges += [(key, ev) for _, ev in _area_fraction_events(p, eta_lim, False)]
    return terminal, ranges


def _area_fraction_events(p: OdeParams, eta_lim: float, terminal: bool):
    """[(side, event)]: a chamber's nominal area fraction reaching eta_lim (compression)."""
    out = []
    for side, kk, s_off, sign in (("left", p.k1, p.s1, 1.0), ("right", p.k2, p.s2, -1.0)):
        if kk <= 0:
            continue
        r = (kk / eta_lim - s_off) / p.L_acc  # X_i = kk / eta_lim  <=>  l_i / L_acc = r
        if 0.0 < r < 1.0:
            q = _logit(r)
            out.append((side, _event(lambda t, y, s=sign, q=q: s * y[0] - q, terminal, -1.0)))
    return out


def _max_eta(p: OdeParams, x: np.ndarray) -> float:
    out = 0.0
    if p.k1 > 0:
        out = max(out, float(np.max(p.k1 / x)))
    if p.k2 > 0:
        out = max(out, float(np.max(p.k2 / (p.Lx - x))))
    return out


def _initial_stop(p: OdeParams, cfg: RunConfig, y0, st0) -> tuple[str, str | None] | None:
    d = cfg.stop.wall_distance
    if d is not None and not p.fixed:
        if st0["x"] < d:
            return "wall_distance", "left"
        if p.Lx - st0["x"] < d:
            return "wall_distance", "right"
    r = cfg.stop.temperature_ratio
    if r is not None and p.N1 > 0 and p.N2 > 0:
        if min(st0["T1"], st0["T2"]) < r * max(st0["T1"], st0["T2"]):
            return "temperature_ratio", None
    return None


def run_ode(cfg: RunConfig, times: np.ndarray, sink, control=None, params: OdeParams | None = None) -> OdeResult:
    """Integrate the macroscopic model of ``cfg`` and stream the observables at ``times``.

    ``times``: the recording grid (sorted, starting at 0, e.g. :func:`sample_times`); ``sink``:
    object with ``append(times, values)`` and ``set_attrs(**attrs)``; ``control``: optional
    :class:`~piston_cli.runtime.RunControl` (stop requests, progress reports); ``params``:
    overrides the model parameters derived from ``cfg`` (tests).
    """
    wall0 = time.monotonic()
    p = params if params is not None else params_from_config(cfg)
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1 or times.size == 0 or times[0] != cfg.t_start or np.any(np.diff(times) <= 0):
        raise ValueError("times must be a sorted grid of unique sample times starting at cfg.t_start")
    t_first = float(times[0])  # the model is autonomous: a later start only shifts the clock
    method = cfg.ode.method
    base_rtol = max(cfg.ode.rtol, _RTOL_MIN)
    x0 = float(cfg.x0)
    v0 = 0.0 if p.fixed else float(cfg.v0)
    y = to_state(p, x0, v0, float(cfg.T1), float(cfg.T2))
    st0 = from_state(p, y)
    E0 = p.N1 * st0["T1"] + p.N2 * st0["T2"] + (0.0 if p.fixed else 0.5 * p.M * v0 * v0)
    extra = [base_rtol] if p.friction else []  # Tp / T_h, an O(1) ratio starting at 0
    w_floor = 0.0 if p.fixed else math.sqrt(p.m / p.M)
    w_scale = max(w_floor, abs(y[1]))
    explicit = method in ("DOP853", "RK45")
    # per-component for the explicit methods: the log variables are controlled by their absolute
    # tolerance only; Radau, BDF and LSODA take a scalar rtol only
    rtol_explicit = np.array([_RTOL_MIN, base_rtol, _RTOL_MIN, _RTOL_MIN, base_rtol] + extra)
    stiff = False  # explicit method temporarily replaced by Radau (see _STIFF_HRHO)
    n_stiff = 0
    atol_D = cfg.ode.atol * max(E0, 1e-300)

    fun = lambda t_, y_: rhs(t_, y_, p)
    terminal, ranges = _build_events(p, cfg, y)
    yielder = _Yield(control)
    events = [f for (_, _, f) in terminal] + [f for (_, f) in ranges] + [yielder]
    log = _FirstTimes()
    eta0 = _max_eta(p, np.array([x0]))
    if eta0 > ETA_RANGE:
        log.note("closure_out_of_range_time", t_first)
    if p.closure == "enskog" and eta0 > ETA_SWITCH:
        log.note("closure_regularized_time", t_first)
    max_eta = eta0

    def emit(ts, Y):
        nonlocal max_eta
        obs = observables(p, Y)
        for key, arr in obs.items():
            if not np.all(np.isfinite(arr)):
                raise FloatingPointError(f"ode: non-finite {key} at t = {ts[~np.isfinite(arr)][0]:.6g}")
        sink.append(np.asarray(ts, dtype=np.float64), obs)
        max_eta = max(max_eta, _max_eta(p, obs["piston/position"]))
        return obs

    # the t = 0 sample
    emit(times[:1], y.reshape(-1, 1))
    n_written = 1
    t = t_first
    nfev = 0
    n_bounces = 0
    stop_reason, stop_side = "t_end", None
    collapse_time = None
    collapse_extrap = None
    collapse_kind = None
    n = times.size

    init = _initial_stop(p, cfg, y, st0)
    if init is not None:
        stop_reason, stop_side = init
    i = 1
    while init is None and i < n:
        if control is not None and control.stop_requested:
            stop_reason = "interrupted"
            break
        j = min(i + CHUNK_SAMPLES, n)
        t_bound = float(times[j - 1])
        atol = np.array([base_rtol, cfg.ode.atol * w_scale if w_scale > 0 else cfg.ode.atol, base_rtol, base_rtol, atol_D] + extra)
        yielder.reset(CHUNK_SECONDS, t)
        use = "Radau" if stiff else method
        rtol = rtol_explicit if use in ("DOP853", "RK45") else base_rtol
        opts = {}
        if yielder.h is not None:
            opts["first_step"] = min(yielder.h, t_bound - t)
        with np.errstate(over="ignore", under="ignore"):
            res = _solver(use)(
                fun, (t, t_bound), y, method=use, t_eval=times[i:j], events=events,
                rtol=rtol, atol=atol, **opts,
            )
        nfev += int(res.nfev)
        res_t = np.asarray(res.t, dtype=np.float64)
        if res_t.size:
            emit(res_t, res.y)
            n_written += res_t.size
            i += res_t.size
            w_scale = max(w_floor, float(np.max(np.abs(res.y[1]))))
        # non-terminal range events
        k0 = len(terminal)
        for kk, (key, _) in enumerate(ranges):
            te = res.t_events[k0 + kk]
            if te.size:
                log.note(key, te[0])
        if res.status == -1:
            if yielder.y_last is not None:
                t, y = yielder.t_last, yielder.y_last
            st = from_state(p, y)
            l_rel = None
            if p.N1 > 0 or p.N2 > 0:
                l1, l2, *_ = _split(p, float(y[0]))
                cand = [(l1 / p.L_acc, "left")] if p.N1 > 0 else []
                cand += [(l2 / p.L_acc, "right")] if p.N2 > 0 else []
                l_rel = min(cand)
            if l_rel is not None and l_rel[0] < 1e-6:
                # solver gave up in the last approach to the wall: that is the collapse
                stop_reason, stop_side = "collapse", l_rel[1]
                collapse_time = t
                break
            raise RuntimeError(f"ode: solver failed at t = {t:.6g}: {res.message} (state {st})")
        if res.status == 0:
            # t_eval ends at t_bound, so the last sample is the state there
            t, y = t_bound, np.array(res.y[:, -1], dtype=np.float64)
            stiff = False  # each chunk starts again with the configured method
            _report(control, t, n_written, nfev, p, y)
            continue
        # status 1: a terminal event; the earliest one ended the call
        best = None
        for k, (name, side, _) in enumerate(terminal):
            te = res.t_events[k]
            if te.size and (best is None or te[0] < best[0]):
                best = (float(te[0]), name, side, res.y_events[k][0])
        ty = res.t_events[-1]
        if ty.size and (best is None or ty[0] < best[0]):
            best = (float(ty[0]), "yield", None, res.y_events[-1][0])
        t_ev, name, side, y_ev = best
        t, y = t_ev, np.array(y_ev, dtype=np.float64)
        _report(control, t, n_written, nfev, p, y)
        if name == "yield":
            if explicit and not (control is not None and control.stop_requested):
                # a slow call: is the explicit method stuck at its stability limit?
                hr = (yielder.h or 0.0) * _spectral_radius(p, y)  # last (full) step at y
                if not stiff and hr > _STIFF_HRHO:
                    stiff, n_stiff = True, n_stiff + 1  # Radau until the end of this chunk
            continue
        if name == "bounce":
            y[1] = -y[1]
            n_bounces += 1
            continue
        stop_reason, stop_side = name, side
        if name == "jammed":
            stop_reason, collapse_kind = "collapse", "jammed"
            collapse_time = t
        elif name == "collapse":
            collapse_kind = "finite-time"
            collapse_time = t
            collapse_extrap = _extrapolate_collapse(p, t, y, side)
        break

    final = from_state(p, y)
    if control is not None and control.stop_requested and stop_reason == "t_end" and i < n:
        stop_reason = "interrupted"
    attrs = dict(
        engine="ode",
        closure=p.closure,
        ode_method=method,
        stop_reason=stop_reason,
        t_final=float(t),
        nfev=int(nfev),
        initial_energy=float(E0),
        final_x=final["x"],
        final_v=final["v"],
        final_T1=final["T1"],
        final_T2=final["T2"],
        final_dissipated=final["D"],
        closure_max_eta=float(max(max_eta, _max_eta(p, np.array([final["x"]])))),
    )
    if n_bounces:
        attrs["wall_bounces"] = n_bounces
    if n_stiff:
        attrs["stiff_switches"] = n_stiff
    if stop_reason == "collapse":
        attrs["collapse_time"] = float(collapse_time)
        attrs["collapse_side"] = stop_side
        attrs["collapse_kind"] = collapse_kind
        if collapse_extrap is not None:
            attrs["collapse_time_extrapolated"] = float(collapse_extrap)
    if stop_reason == "wall_distance":
        attrs["stop_side"] = stop_side
    for key, val in log.first.items():
        attrs[key] = val
    sink.set_attrs(**attrs)
    return OdeResult(
        stop_reason=stop_reason,
        t_final=float(t),
        collapse_time=None if collapse_time is None else float(collapse_time),
        collapse_side=stop_side if stop_reason == "collapse" else None,
        n_samples=int(n_written),
        X=final["x"],
        V=final["v"],
        T1=final["T1"],
        T2=final["T2"],
        nfev=int(nfev),
        wall_seconds=time.monotonic() - wall0,
        closure_out_of_range_time=log.first.get("closure_out_of_range_time"),
        closure_regularized_time=log.first.get("closure_regularized_time"),
        n_bounces=n_bounces,
        collapse_time_extrapolated=None if collapse_extrap is None else float(collapse_extrap),
    )


#: Integrators that need no scipy (ode_solver.py): importing scipy.integrate alone costs 0.5-0.7 s,
#: over the start-up budget of a small run. The other methods are scipy's (:func:`_solver`).
SOLVERS = {"DOP853": ode_solver.solve}


def _solver(method: str):
    """The solve_ivp-like function for ``method``: ode_solver's DOP853, else scipy's solve_ivp
    (imported here, only by the runs that use Radau, BDF, LSODA or RK45, or switch to Radau)."""
    solve = SOLVERS.get(method)
    if solve is None:
        from scipy.integrate import solve_ivp as solve
    return solve


def _extrapolate_collapse(p: OdeParams, t: float, y, side: str) -> float | None:
    """End time of the collapse extrapolated from the event state (``collapse_time`` is when
    l_i = COLLAPSE_LENGTH L_acc, slightly before the end). Locally l = C (t_c - t)^beta, so
    l l'' / l'^2 = (beta - 1)/beta gives beta and t_c - t = beta l / |l'|. Exact for eq. 9
    (beta = 2) and for the inertial collapse; None if the chamber is not closing."""
    q, w = float(y[0]), float(y[1])
    l1, l2, ll1, ll2 = _split(p, q)
    lnT1, lnT2 = float(y[2]) - ll1, float(y[3]) - ll2
    T1 = math.exp(lnT1) if p.N1 > 0 else 0.0
    T2 = math.exp(lnT2) if p.N2 > 0 else 0.0
    F1, F2, *_ = _CLOSURES[p.closure](p, l1 + p.s1, l2 + p.s2, l1, l2, T1, T2)
    if p.fixed:
        return None
    v = w * _thermal(p, lnT1, lnT2)[0]
    a = (F1 - F2) * p.invM
    l, dl, d2l = (l1, v, a) if side == "left" else (l2, -v, -a)
    if not dl < 0:
        return None
    r = l * d2l / (dl * dl)
    if not r < 1.0:
        return None
    tau = l / (-dl) / (1.0 - r)
    return t + tau if math.isfinite(tau) else None


# h * rho(J) of the last explicit step beyond this: the step is limited by stability, not accuracy
# (measured: DOP853 at rtol 1e-10 resolving the piston oscillation, M = 1: 0.32-0.37; the enskog
# closure squeezed beyond close packing, N1 = 1000, N2 = 1: 1.7-4, DOP853's stability limit).
_STIFF_HRHO = 1.5


def _spectral_radius(p: OdeParams, y) -> float:
    """Largest |eigenvalue| of the Jacobian of :func:`rhs` (forward differences, 5 evaluations)."""
    y = np.asarray(y, dtype=np.float64)
    f0 = np.array(rhs(0.0, y, p))
    n = y.size
    J = np.zeros((n, n))
    for k in [k for k in range(n) if k != 4]:  # D (index 4) feeds back into nothing
        d = 1e-7 * max(1.0, abs(y[k]))
        yy = y.copy()
        yy[k] += d
        J[:, k] = (np.array(rhs(0.0, yy, p)) - f0) / d
    ev = np.linalg.eigvals(J)
    r = float(np.max(np.abs(ev)))
    return r if math.isfinite(r) else 0.0


def _report(control, t, n_written, nfev, p, y):
    if control is None:
        return
    st = from_state(p, y)
    control.report(float(t), samples=int(n_written), nfev=int(nfev), x=st["x"], T1=st["T1"], T2=st["T2"])
