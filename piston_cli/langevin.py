"""The stochastic (Langevin) model of the piston: one realization per seed (docs/theory.md §9).

State X, V (piston), E1, E2 (kinetic energies of the gases, E_i = N_i T_i) and D (energy
dissipated by disk-disk collisions). Units: k_B = 1, lengths in sigma, masses in m.

Physics. Each gas pushes with the closure's force F_i (ode.closure_ideal / closure_enskog:
eqs. 1-3 or the enskog closure), brakes the piston with the friction gamma_i = 2 (F_i/T_i)
sqrt(2 m T_i / pi) (T7.5) and kicks it with a Gaussian impulse of variance 2 gamma_i T_i dt (T7.6).
The impulse dP_i of gas i over a step changes the piston's kinetic energy by Vbar dP_i, with
Vbar = (V + V')/2 the mean of the velocities before and after the step; that energy is taken
from gas i (dE_i = -Vbar dP_i). So at alpha = 1 the total E1 + E2 + M V^2/2 is conserved exactly,
step by step and along every path, and on average gas i heats the piston at (gamma_i/M)(T_i - Tp)
and is heated by the friction work gamma_i V^2 (T7.8). Haff cooling removes dE_i/dt = -zeta_i E_i.
An inelastic piston face (alpha_p < 1, docs/theory.md §10) adds its loss to zeta_i as the ODE does
(kinetics.piston_face_loss_rate, also ~ E_i^(3/2)); that energy goes to D too. With alpha_p = 1
the term is not evaluated.

Integrator: a symmetric splitting per step of length dt:
drift X by V dt/2; Haff cooling over dt/2 (exact: dE/dt = -kappa E^(3/2) at fixed X); the kick
(forces at the current state, friction taken at Vbar, i.e. implicit midpoint, and the noise),
with its energy taken from the gases; cooling dt/2; drift V' dt/2. The deterministic part is
second order. The step follows the fastest current rate,

    dt = h / (omega + gamma/M + |V|/min(l_1, l_2) + zeta_1 + zeta_2),   omega^2 = 2 (F_1/l_1 + F_2/l_2)/M

(h = ``langevin.step``): every rate scales as n sqrt(T), so in the cooling state dt grows like t
and a run over decades costs a few hundred steps per decade. Steps are shortened to land on the
sample times. The loop is one numba kernel; the normals come from numpy's
``default_rng(seed)`` in blocks, so a seed fixes the path.

Stops, as the ODE (and, as the MD, a stop other than t_end and interrupted appends one last
sample at the stop time): "collapse" (l_i below ``ode.COLLAPSE_LENGTH`` L_acc, a gas energy exhausted, or,
for the enskog closure, a chamber at close packing: ``collapse_kind = "jammed"``),
"wall_distance", "temperature_ratio", "t_end", "interrupted". A chamber without disks exerts no
force; the piston bounces elastically off its wall (at ``ode.WALL_BOUNCE`` L_acc).
"""

from __future__ import annotations

import math
import time

import numba
import numpy as np

from piston_cli import hard_disks, kinetics, ode
from piston_cli.config import RunConfig
from piston_cli.hard_disks import ETA_CLOSE_PACKING
from piston_cli.result import RunResult

__all__ = ["LangevinResult", "params_from_config", "kernel_params", "run_langevin", "henderson_Z_jit", "henderson_g_jit"]

_KICK_PASSES = 3  # passes of the implicit kick: an explicit one and two corrections (second order needs one)
NORMAL_BLOCK = 1 << 15  # normals drawn per block (2 per step)
SAMPLES_PER_CALL = 512  # samples per kernel call, between polls of the run control
FLUSH_SAMPLES = 4096  # samples buffered before they go to the sink (one HDF5 append each) ...
FLUSH_SECONDS = 1.0  # ... or after this many wall seconds, so long runs still stream
# ode's constants, bound here as plain floats for the kernel
_COLLAPSE_LENGTH = ode.COLLAPSE_LENGTH
_WALL_BOUNCE = ode.WALL_BOUNCE

# kernel status codes
_TARGET, _NEED_NORMALS, _COLLAPSE_L, _COLLAPSE_R, _WALL_L, _WALL_R, _TRATIO, _JAM_L, _JAM_R = range(9)
# parameter vector layout
(_N1, _N2, _M, _m, _Lx, _s1, _s2, _k1, _k2, _C1, _C2, _FRES, _ENSKOG, _H, _WD, _TR, _LACC, _LY, _FSCALE,
 _AP1, _AP2) = range(21)


# the closures' formulas compiled for the kernel from their one definition (hard_disks.py)
_eta_reg = numba.njit(cache=True)(hard_disks.eta_regularized)
_compressibility = numba.njit(cache=True)(hard_disks.compressibility)
_contact_value = numba.njit(cache=True)(hard_disks.contact_value)
_face_loss = numba.njit(cache=True)(kinetics.piston_face_loss_rate)


@numba.njit(cache=True)
def henderson_Z_jit(eta):
    """hard_disks.henderson_Z, compiled."""
    return _compressibility(_eta_reg(eta))


@numba.njit(cache=True)
def henderson_g_jit(eta):
    """hard_disks.henderson_g, compiled."""
    return _contact_value(_eta_reg(eta))


@numba.njit(cache=True)
def _gas(P, side, X, E):
    """(force on the piston, friction gamma_i, kappa_i with dE/dt = -kappa E^(3/2)) of gas
    ``side`` (0 left, 1 right) at nominal length X and energy E; zeros without disks. kappa is
    Haff's term plus, for a face with alpha_p < 1 (and only then), the cooling through the face
    (kinetics.piston_face_loss_rate at the contact density n_c = F / (T Ly), as ode.face_cooling)."""
    N = P[_N1 + side]
    if N <= 0.0 or E <= 0.0:
        return 0.0, 0.0, 0.0
    l = X - P[_s1 + side]
    T = E / N
    if P[_ENSKOG] > 0.0:
        eta = P[_k1 + side] / X
        F = N * T * henderson_Z_jit(eta) / l
        g = henderson_g_jit(eta)
    else:
        F = N * T / X
        g = 1.0
    gam = P[_FSCALE] * 2.0 * F * math.sqrt(2.0 * P[_m] / (math.pi * T))  # T7.5 (kinetics.friction_from_force)
    kappa = P[_C1 + side] * g * (N / (X * P[_LY])) / math.sqrt(N)  # zeta_i E_i = kappa E_i^(3/2)
    ap = P[_AP1 + side]
    if ap < 1.0:  # the face's loss scales as T^(3/2) too: one more term of kappa
        kappa += _face_loss(ap, F / (T * P[_LY]), T, P[_LY], P[_m]) / (E * math.sqrt(E))
    return F, gam, kappa


@numba.njit(cache=True)
def _cool(E, kappa, dt):
    """Exact solution of dE/dt = -kappa E^(3/2) over dt."""
    if E <= 0.0 or kappa == 0.0:
        return E
    d = 1.0 + 0.5 * kappa * math.sqrt(E) * dt
    return E / (d * d)


@numba.njit(cache=True)
def _cool_both(P, X, X2, E1, E2, h):
    """Both gases cooled over h at their current lengths X, X2 (the splitting's cooling half-step)."""
    q1 = _gas(P, 0, X, E1)[2]
    q2 = _gas(P, 1, X2, E2)[2]
    return _cool(E1, q1, h), _cool(E2, q2, h)


@numba.njit(cache=True)
def _advance(S, P, times, i, out, Z, kz, i_stop):
    """Advance the state S = [t, X, V, E1, E2, D] and record it at times[i:i_stop] into out[:, k].

    Returns (status, next sample index, next normal index)."""
    t, X, V, E1, E2, D = S[0], S[1], S[2], S[3], S[4], S[5]
    M, Lx, h = P[_M], P[_Lx], P[_H]
    N1, N2 = P[_N1], P[_N2]
    bounce = P[_LACC] * _WALL_BOUNCE
    status = _TARGET
    nz = Z.size
    while i < i_stop:
        t_next = times[i]
        while t < t_next:
            if kz + 2 > nz:
                status = _NEED_NORMALS
                break
            X2 = Lx - X
            l1, l2 = X - P[_s1], X2 - P[_s2]
            F1, g1, q1 = _gas(P, 0, X, E1)
            F2, g2, q2 = _gas(P, 1, X2, E2)
            T1 = E1 / N1 if N1 > 0 else 0.0
            T2 = E2 / N2 if N2 > 0 else 0.0
            rate = math.sqrt(2.0 * (F1 / l1 + F2 / l2) / M) + (g1 + g2) / M
            rate += abs(V) / min(l1, l2) + q1 * math.sqrt(max(E1, 0.0)) + q2 * math.sqrt(max(E2, 0.0))
            dt = h / rate if rate > 0.0 else t_next - t
            if t + dt >= t_next:
                dt = t_next - t
            # drift, cool
            X += 0.5 * V * dt
            X2 = Lx - X
            if X - P[_s1] <= 0.0 or X2 - P[_s2] <= 0.0:
                status = _COLLAPSE_L if X - P[_s1] <= 0.0 else _COLLAPSE_R
                break
            e1, e2 = _cool_both(P, X, X2, E1, E2, 0.5 * dt)
            D += (E1 - e1) + (E2 - e2)
            E1, E2 = e1, e2
            # kick: forces, friction and noise at the mean energies of the step, friction at Vbar
            # (implicit midpoint, solved by fixed-point iteration: second order, symmetric), and
            # the energy each impulse gives the piston taken from its gas (exact at every pass)
            z1, z2 = Z[kz], Z[kz + 1]
            kz += 2
            Eb1, Eb2 = E1, E2
            Vn, n1, n2 = V, E1, E2
            for _ in range(_KICK_PASSES):
                F1, g1, q1 = _gas(P, 0, X, Eb1)
                F2, g2, q2 = _gas(P, 1, X2, Eb2)
                T1 = Eb1 / N1 if N1 > 0 else 0.0
                T2 = Eb2 / N2 if N2 > 0 else 0.0
                w1 = math.sqrt(2.0 * g1 * T1 * dt) * z1
                w2 = math.sqrt(2.0 * g2 * T2 * dt) * z2
                a = 0.5 * (g1 + g2) * dt / M
                Vn = (V * (1.0 - a) + ((F1 - F2 - P[_FRES]) * dt + w1 + w2) / M) / (1.0 + a)
                Vb = 0.5 * (V + Vn)
                dP1 = F1 * dt - g1 * Vb * dt + w1
                dP2 = -F2 * dt - g2 * Vb * dt + w2
                n1 = E1 - Vb * dP1 if N1 > 0 else E1
                n2 = E2 - Vb * dP2 if N2 > 0 else E2
                Eb1, Eb2 = 0.5 * (E1 + max(n1, 0.0)), 0.5 * (E2 + max(n2, 0.0))
            E1, E2 = n1, n2
            V = Vn
            if (N1 > 0 and E1 <= 0.0) or (N2 > 0 and E2 <= 0.0):
                status = _COLLAPSE_L if (N1 > 0 and E1 <= 0.0) else _COLLAPSE_R
                break
            # cool, drift
            e1, e2 = _cool_both(P, X, X2, E1, E2, 0.5 * dt)
            D += (E1 - e1) + (E2 - e2)
            E1, E2 = e1, e2
            X += 0.5 * V * dt
            t = t_next if dt == t_next - t else t + dt
            # stops
            l1, l2 = X - P[_s1], Lx - X - P[_s2]
            lim = P[_LACC] * _COLLAPSE_LENGTH
            if N1 <= 0.0 and l1 < bounce and V < 0.0:
                V = -V
            if N2 <= 0.0 and l2 < bounce and V > 0.0:
                V = -V
            if (N1 > 0 and l1 <= lim) or (N2 > 0 and l2 <= lim):
                status = _COLLAPSE_L if (N1 > 0 and l1 <= lim) else _COLLAPSE_R
                break
            if P[_ENSKOG] > 0.0:
                if N1 > 0 and P[_k1] / X >= ETA_CLOSE_PACKING:
                    status = _JAM_L
                    break
                if N2 > 0 and P[_k2] / (Lx - X) >= ETA_CLOSE_PACKING:
                    status = _JAM_R
                    break
            if P[_WD] > 0.0 and (X < P[_WD] or Lx - X < P[_WD]):
                status = _WALL_L if X < P[_WD] else _WALL_R
                break
            if P[_TR] > 0.0 and N1 > 0 and N2 > 0:
                T1, T2 = E1 / N1, E2 / N2
                if min(T1, T2) < P[_TR] * max(T1, T2):
                    status = _TRATIO
                    break
        if status != _TARGET:
            break
        out[0, i] = X
        out[1, i] = V
        out[2, i] = E1
        out[3, i] = E2
        out[4, i] = D
        i += 1
    S[0], S[1], S[2], S[3], S[4], S[5] = t, X, V, E1, E2, D
    return status, i, kz


def params_from_config(cfg: RunConfig) -> ode.OdeParams:
    """The closure parameters (ode.OdeParams with the langevin closure)."""
    return ode.OdeParams(
        N1=float(cfg.N1), N2=float(cfg.N2), M=float(cfg.M), m=float(cfg.m), Lx=float(cfg.Lx),
        Ly=float(cfg.Ly), A=math.sqrt(math.pi) * cfg.sigma * math.sqrt(1.0 / cfg.m),
        dissipation=1.0 - cfg.alpha * cfg.alpha, sigma_ex=float(cfg.sigma),
        F_res=0.0 if cfg.F2 is None else float(cfg.F2), closure=cfg.langevin.closure,
        alpha_p=tuple(cfg.alpha_p),
    )


def kernel_params(p: ode.OdeParams, step: float, wall_distance: float | None = None,
                  temperature_ratio: float | None = None, friction_scale: float = 1.0) -> np.ndarray:
    """The kernel's parameter vector (layout _N1 ... _FSCALE)."""
    P = np.zeros(21)
    P[_N1], P[_N2], P[_M], P[_m], P[_Lx] = p.N1, p.N2, p.M, p.m, p.Lx
    P[_s1], P[_s2], P[_k1], P[_k2] = p.s1, p.s2, p.k1, p.k2
    P[_C1] = P[_C2] = p.A * p.dissipation  # zeta_i = A (1 - alpha^2) n_i g sqrt(T_i)
    P[_FRES], P[_ENSKOG], P[_H] = p.F_res, 1.0 if p.closure == "enskog" else 0.0, step
    P[_WD] = -1.0 if wall_distance is None else wall_distance
    P[_TR] = -1.0 if temperature_ratio is None else temperature_ratio
    P[_LACC], P[_LY] = p.L_acc, p.Ly
    P[_FSCALE] = friction_scale
    P[_AP1], P[_AP2] = p.alpha_p
    return P


def observables(p: ode.OdeParams, rec: np.ndarray) -> dict[str, np.ndarray]:
    """The recorded observables from kernel records rec = [X, V, E1, E2, D] (shape (5, n))."""
    X, V, E1, E2, D = rec
    T1 = E1 / p.N1 if p.N1 > 0 else np.zeros_like(X)
    T2 = E2 / p.N2 if p.N2 > 0 else np.zeros_like(X)
    X1, X2 = X, p.Lx - X
    F1, F2 = ode._forces_vec(p, X1, X2, X1 - p.s1, X2 - p.s2, T1, T2)
    return {
        "piston/position": X.copy(),
        "piston/velocity": V.copy(),
        "left/temperature": T1,
        "right/temperature": T2,
        "left/force": F1,
        "right/force": F2,
        "energy/kinetic": p.N1 * T1 + p.N2 * T2,
        "energy/piston": 0.5 * p.M * V * V,
        "energy/dissipated": D.copy(),
    }


#: The langevin result is the run result of every model (piston_cli/result.py).
LangevinResult = RunResult


_STOPS = {
    _COLLAPSE_L: ("collapse", "left", "finite-time"), _COLLAPSE_R: ("collapse", "right", "finite-time"),
    _JAM_L: ("collapse", "left", "jammed"), _JAM_R: ("collapse", "right", "jammed"),
    _WALL_L: ("wall_distance", "left", None), _WALL_R: ("wall_distance", "right", None),
    _TRATIO: ("temperature_ratio", None, None),
}


def run_langevin(cfg: RunConfig, times: np.ndarray, sink, control=None) -> LangevinResult:
    """Integrate one realization of ``cfg`` (seed cfg.seed) and stream the observables at ``times``
    (sorted, starting at 0) into ``sink`` (``append(times, values)``, ``set_attrs(**attrs)``)."""
    wall0 = time.monotonic()
    if math.isinf(cfg.M):
        raise ValueError("the langevin model needs a finite piston mass")
    p = params_from_config(cfg)
    times = np.asarray(times, dtype=np.float64)
    if times.ndim != 1 or times.size == 0 or times[0] != 0.0 or np.any(np.diff(times) <= 0):
        raise ValueError("times must be a sorted grid of unique sample times starting at 0")
    P = kernel_params(p, cfg.langevin.step, cfg.stop.wall_distance, cfg.stop.temperature_ratio,
                      cfg.langevin.friction_scale)
    S = np.array([0.0, cfg.x0, cfg.v0, cfg.N1 * cfg.T1, cfg.N2 * cfg.T2, 0.0])
    E0 = S[3] + S[4] + 0.5 * cfg.M * cfg.v0 ** 2
    rng = np.random.default_rng(cfg.seed)
    Z = rng.standard_normal(NORMAL_BLOCK)
    kz = 0
    out = np.empty((5, times.size + 1))  # the last column takes a stop sample off the grid
    out[:, 0] = S[1:]
    i, n = 1, times.size
    written = 0  # samples handed to the sink; they go in blocks (one HDF5 append per block)
    last_flush = time.monotonic()
    status = _TARGET
    stop_reason, side, kind = "t_end", None, None
    integration = 0.0

    def flush(k, extra_t=None):
        nonlocal written, last_flush
        ts = times[written:k] if extra_t is None else np.append(times[written:k], extra_t)
        cols = out[:, written:k] if extra_t is None else np.concatenate([out[:, written:k], S[1:].reshape(5, 1)], axis=1)
        if ts.size:
            sink.append(ts, observables(p, cols))
        written, last_flush = k, time.monotonic()

    while i < n:
        if control is not None and control.stop_requested:
            stop_reason = "interrupted"
            break
        w = time.monotonic()
        status, i, kz = _advance(S, P, times, i, out, Z, kz, min(n, i + SAMPLES_PER_CALL))
        integration += time.monotonic() - w
        if i - written >= FLUSH_SAMPLES or time.monotonic() - last_flush > FLUSH_SECONDS:
            flush(i)
        if status == _NEED_NORMALS:
            Z = rng.standard_normal(NORMAL_BLOCK)
            kz = 0
        elif status != _TARGET:
            stop_reason, side, kind = _STOPS[status]
            break
        if control is not None:
            control.report(float(S[0]), samples=int(i), x=float(S[1]))
    t, X, V, E1, E2, D = (float(v) for v in S)
    # as the MD: a stop other than t_end appends one last sample at the stop time, off the grid
    stop_sample = stop_reason not in ("t_end", "interrupted") and t > times[i - 1]
    flush(i, t if stop_sample else None)
    T1 = E1 / cfg.N1 if cfg.N1 > 0 else 0.0
    T2 = E2 / cfg.N2 if cfg.N2 > 0 else 0.0
    attrs = dict(engine="langevin", closure=p.closure, stop_reason=stop_reason, t_final=t,
                 initial_energy=float(E0), final_x=X, final_v=V, final_T1=T1, final_T2=T2,
                 final_dissipated=D, integration_seconds=integration)
    collapse_time = None
    if stop_reason == "collapse":
        collapse_time = t
        attrs.update(collapse_time=t, collapse_side=side, collapse_kind=kind)
    elif stop_reason == "wall_distance":
        attrs["stop_side"] = side
    sink.set_attrs(**attrs)
    return LangevinResult(stop_reason=stop_reason, t_final=t, collapse_time=collapse_time,
                          collapse_side=side if stop_reason == "collapse" else None, n_samples=int(i),
                          X=X, V=V, T1=T1, T2=T2, wall_seconds=time.monotonic() - wall0)
