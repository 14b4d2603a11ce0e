"""DOP853 without scipy: an explicit Runge-Kutta integrator with dense output, events and sample
times, for the ODE model's default method (piston_cli/ode.py).

Why not ``scipy.integrate.solve_ivp``: importing scipy.integrate costs 0.5-0.7 s (its package
imports scipy.optimize, special, sparse and linalg), which alone is over the start-up budget of a
small ODE run (docs/startup.md). This module needs numpy only.

The method (E. Hairer, S. P. Norsett, G. Wanner, Solving Ordinary Differential Equations I, 2nd
ed., 1993, section II.10): Dormand and Prince's explicit Runge-Kutta pair of order 8 with 12
stages, the error estimate combining the embedded 5th- and 3rd-order formulas, the 7th-order
dense output from 3 extra stages, the step-size control h_new = h min(10, 0.9 err^(-1/8)) after an
accepted step (no increase right after a rejection) and h max(0.2, 0.9 err^(-1/8)) after a
rejected one (err: the RMS of the error over its tolerance), and the initial step of Hairer et
al.'s algorithm (section II.4). Tolerances are per component: the error of component k is
measured against atol_k + rtol_k max(|y_k|, |y_k,new|).

Events: a function g(t, y) with attributes ``terminal`` (stop at its first root) and ``direction``
(< 0: only roots where g falls, > 0: rises, 0: both) is evaluated at the end of each step; a sign
change brackets a root, which :func:`find_root` locates on the dense output to ~4 eps relative.

The arithmetic is solve_ivp's for DOP853 (scipy 1.17) operation for operation -- the same
products with numpy, the same norms, factors and root finder -- so a run gives the same numbers
to the last bit (tests/test_ode_solver.py compares them). Only forward integration (t_bound >= t0)
is supported: that is all the ODE driver needs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from piston_cli import dop853_coefficients as _co

__all__ = ["Solution", "DenseOutput", "find_root", "solve"]

EPS = float(np.finfo(float).eps)
RTOL_MIN = 100 * EPS  # below this a relative tolerance means nothing in double precision
SAFETY = 0.9  # the step factor from the error estimate is multiplied by this
MIN_FACTOR = 0.2  # largest decrease of the step after a rejection
MAX_FACTOR = 10.0  # largest increase of the step after an acceptance
ERROR_EXPONENT = -1.0 / 8.0  # the controlled error is O(h^8) (7th-order estimator)
TOO_SMALL_STEP = "Required step size is less than spacing between numbers."

N_STAGES = _co.N_STAGES  # 12 stages of the method, then the derivative at the step's end
_A = _co.A
_C = _co.C
_B = _co.B
_E3 = _co.E3
_E5 = _co.E5
_D = _co.D


def _rms(v: np.ndarray) -> float:
    return np.linalg.norm(v) / v.size ** 0.5


@dataclass
class Solution:
    """What :func:`solve` returns (the fields the ODE driver reads of solve_ivp's result).

    ``t``, ``y``: the sample times of t_eval reached and the states there, shape (n, len(t));
    ``t_events``, ``y_events``: per event the times and states of its roots; ``status``: 0 reached
    t_bound, 1 a terminal event stopped the integration, -1 the step size underflowed.
    """

    t: np.ndarray
    y: np.ndarray
    t_events: list
    y_events: list
    status: int
    message: str
    nfev: int

    @property
    def success(self) -> bool:
        return self.status >= 0


class DenseOutput:
    """The 7th-order interpolant of one step [t_old, t]: y(t_old + x h) =
    y_old + x (F0 + (1-x) (F1 + x (F2 + (1-x) (F3 + x (F4 + (1-x) (F5 + x F6))))))."""

    def __init__(self, t_old: float, t: float, y_old: np.ndarray, F: np.ndarray):
        self.t_old, self.t = t_old, t
        self.h = t - t_old
        self.y_old = y_old
        self.F = F

    def __call__(self, t):
        """State at one time (shape (n,)) or at an array of times (shape (n, len(t)))."""
        t = np.asarray(t)
        x = (t - self.t_old) / self.h
        if t.ndim == 0:
            acc = np.zeros_like(self.y_old)
        else:
            x = x[:, None]
            acc = np.zeros((x.shape[0], self.y_old.shape[0]))
        odd = 1 - x
        for k in range(6, -1, -1):  # innermost bracket first; F6, F4, F2, F0 take x
            acc += self.F[k]
            acc *= x if k % 2 == 0 else odd
        acc += self.y_old
        return acc.T


class _Dop853:
    """The stepper: state (t, y, f), the next step size, the stages of the last step."""

    def __init__(self, fun, t0: float, y0: np.ndarray, t_bound: float, rtol, atol, first_step):
        self.fun = fun
        self.t, self.y = t0, y0
        self.t_bound = t_bound
        self.n = y0.size
        self.rtol, self.atol = rtol, atol
        self.nfev = 0
        self.f = self.eval(t0, y0)
        if first_step is None:
            self.h_abs = self._initial_step()
        else:
            if not first_step > 0:
                raise ValueError(f"first_step = {first_step}: must be positive")
            if first_step > abs(t_bound - t0):
                raise ValueError(f"first_step = {first_step}: longer than the interval")
            self.h_abs = first_step
        # stages 0-11, 12 = f at the step's end, 13-15 = the dense output's extra stages
        self.K = np.empty((_co.N_STAGES_EXTENDED, self.n))
        self._Kt = [self.K[:s].T for s in range(_co.N_STAGES_EXTENDED + 1)]  # views (n, s)
        self.t_old = self.y_old = self.h_last = None

    def eval(self, t, y) -> np.ndarray:
        self.nfev += 1
        return np.asarray(self.fun(t, y), dtype=float)

    def _initial_step(self) -> float:
        """Hairer et al. II.4, starting step size: h0 = 0.01 |y| / |f|, an Euler step of h0 for
        |y''|, then min(100 h0, (0.01 / max(|f|, |y''|))^(1/8)); norms scaled by the tolerance."""
        t0, y0, f0 = self.t, self.y, self.f
        if self.n == 0:
            return math.inf
        span = abs(self.t_bound - t0)
        if span == 0.0:
            return 0.0
        scale = self.atol + np.abs(y0) * self.rtol
        d0 = _rms(y0 / scale)
        d1 = _rms(f0 / scale)
        h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
        h0 = min(h0, span)
        f1 = self.eval(t0 + h0, y0 + h0 * f0)
        d2 = _rms((f1 - f0) / scale) / h0
        if d1 <= 1e-15 and d2 <= 1e-15:
            h1 = max(1e-6, h0 * 1e-3)
        else:
            h1 = (0.01 / max(d1, d2)) ** (1.0 / 8.0)
        return min(100 * h0, h1, span)

    def _error_norm(self, h: float, scale: np.ndarray) -> float:
        """Hairer et al. II.10 (dop853.f): |h| |err5|^2 / sqrt(n (|err5|^2 + 0.01 |err3|^2)), the
        two embedded estimates scaled by the tolerance; < 1 accepts the step."""
        Kt = self._Kt[N_STAGES + 1]
        e5 = np.dot(Kt, _E5) / scale
        e3 = np.dot(Kt, _E3) / scale
        s5 = np.linalg.norm(e5) ** 2
        s3 = np.linalg.norm(e3) ** 2
        if s5 == 0 and s3 == 0:
            return 0.0
        return abs(h) * s5 / np.sqrt((s5 + 0.01 * s3) * scale.size)

    def step(self) -> bool:
        """One accepted step (False: the step size fell below the spacing of the numbers at t)."""
        t, y, K, Kt = self.t, self.y, self.K, self._Kt
        min_step = 10 * abs(math.nextafter(t, math.inf) - t)
        h_abs = min_step if self.h_abs < min_step else self.h_abs
        rejected = False
        while True:
            if h_abs < min_step:
                return False
            t_new = t + h_abs
            if t_new > self.t_bound:
                t_new = self.t_bound
            h = t_new - t
            h_abs = abs(h)
            K[0] = self.f
            for s in range(1, N_STAGES):
                K[s] = self.eval(t + _C[s] * h, y + np.dot(Kt[s], _A[s, :s]) * h)
            y_new = y + h * np.dot(Kt[N_STAGES], _B)
            f_new = self.eval(t + h, y_new)
            K[N_STAGES] = f_new
            scale = self.atol + np.maximum(np.abs(y), np.abs(y_new)) * self.rtol
            err = self._error_norm(h, scale)
            if err < 1:
                factor = MAX_FACTOR if err == 0 else min(MAX_FACTOR, SAFETY * err ** ERROR_EXPONENT)
                if rejected:
                    factor = min(1, factor)
                h_abs *= factor
                break
            h_abs *= max(MIN_FACTOR, SAFETY * err ** ERROR_EXPONENT)
            rejected = True
        self.h_last = h
        self.t_old, self.y_old = t, y
        self.t, self.y, self.f = t_new, y_new, f_new
        self.h_abs = h_abs
        return True

    def dense_output(self) -> DenseOutput:
        """The interpolant of the last step (3 more evaluations of the right-hand side)."""
        K, Kt, h = self.K, self._Kt, self.h_last
        for s in range(N_STAGES + 1, _co.N_STAGES_EXTENDED):
            K[s] = self.eval(self.t_old + _C[s] * h, self.y_old + np.dot(Kt[s], _A[s, :s]) * h)
        F = np.empty((_co.INTERPOLATOR_POWER, self.n))
        f_old = K[0]
        dy = self.y - self.y_old
        F[0] = dy
        F[1] = h * f_old - dy
        F[2] = 2 * dy - h * (self.f + f_old)
        F[3:] = h * np.dot(_D, K)
        return DenseOutput(self.t_old, self.t, self.y_old, F)


def find_root(f, a: float, b: float, xtol: float = 4 * EPS, rtol: float = 4 * EPS, maxiter: int = 100) -> float:
    """A root of f in [a, b] to within xtol + rtol |root|, by Brent's method (R. P. Brent,
    Algorithms for Minimization without Derivatives, 1973, ch. 4): inverse quadratic or linear
    interpolation, bisection whenever that would not shrink the bracket fast enough.

    This is the variant of scipy.optimize.brentq (solve_ivp's event root finder), step for step.
    If f(a) and f(b) have the same sign (the sign change seen at the step's end was rounding of
    the interpolant), the root is taken at b.
    """

    def value(x):
        v = float(f(x))
        if math.isnan(v):
            raise ValueError(f"event function is NaN at t = {x!r}")
        return v

    x_prev, x_best = float(a), float(b)
    f_prev, f_best = value(x_prev), value(x_best)
    if f_prev * f_best > 0:
        return x_best
    if f_prev == 0:
        return x_prev
    if f_best == 0:
        return x_best
    x_far = f_far = 0.0  # contrapoint: the root lies between x_best and x_far
    s_prev = s_cur = 0.0
    for _ in range(maxiter):
        if f_prev != 0 and f_best != 0 and math.copysign(1.0, f_prev) != math.copysign(1.0, f_best):
            x_far, f_far = x_prev, f_prev
            s_prev = s_cur = x_best - x_prev
        if abs(f_far) < abs(f_best):  # keep the smaller |f| as the best point
            x_prev, x_best, x_far = x_best, x_far, x_best
            f_prev, f_best, f_far = f_best, f_far, f_best
        tol = (xtol + rtol * abs(x_best)) / 2
        half = (x_far - x_best) / 2
        if f_best == 0 or abs(half) < tol:
            return x_best
        bisect = True
        if abs(s_prev) > tol and abs(f_best) < abs(f_prev):
            if x_prev == x_far:  # secant through the two bracketing points
                s_try = -f_best * (x_best - x_prev) / (f_best - f_prev)
            else:  # inverse quadratic through the three points
                d_prev = (f_prev - f_best) / (x_prev - x_best)
                d_far = (f_far - f_best) / (x_far - x_best)
                s_try = -f_best * (f_far * d_far - f_prev * d_prev) / (d_far * d_prev * (f_far - f_prev))
            if 2 * abs(s_try) < min(abs(s_prev), 3 * abs(half) - tol):
                s_prev, s_cur = s_cur, s_try
                bisect = False
        if bisect:
            s_prev = s_cur = half
        x_prev, f_prev = x_best, f_best
        x_best += s_cur if abs(s_cur) > tol else (tol if half > 0 else -tol)
        f_best = value(x_best)
    raise RuntimeError(f"find_root: no convergence in {maxiter} iterations on [{a!r}, {b!r}]")


def _falls_or_rises(g_old: float, g_new: float, direction: float) -> bool:
    """A sign change of an event function over a step that counts for its direction."""
    up = g_old <= 0 and g_new >= 0
    down = g_old >= 0 and g_new <= 0
    return (up and direction > 0) or (down and direction < 0) or ((up or down) and direction == 0)


def solve(fun, t_span, y0, method: str = "DOP853", t_eval=None, events=None, rtol=1e-3, atol=1e-6,
          first_step: float | None = None) -> Solution:
    """Integrate dy/dt = fun(t, y) over t_span = (t0, t_bound) with DOP853.

    The keywords are those of scipy.integrate.solve_ivp that the ODE driver uses, with the same
    meaning: ``t_eval`` (sorted sample times in [t0, t_bound], from the dense output), ``events``
    (callables with ``terminal`` and ``direction``), ``rtol``, ``atol`` (scalars or per component),
    ``first_step`` (None: chosen by the algorithm).
    """
    if method != "DOP853":
        raise ValueError(f"method = {method!r}: this integrator is DOP853 only")
    t0, t_bound = map(float, t_span)
    if not t_bound >= t0:
        raise ValueError(f"t_span = {t_span}: only forward integration (t_bound >= t0)")
    y0 = np.asarray(y0).astype(float, copy=False)
    if y0.ndim != 1 or not np.all(np.isfinite(y0)):
        raise ValueError("y0 must be a finite 1-d state")
    if isinstance(rtol, (list, tuple)):
        rtol = np.asarray(rtol, dtype=float)
    if np.any(rtol < RTOL_MIN):
        rtol = np.maximum(rtol, RTOL_MIN)
    atol = np.asarray(atol)
    if atol.ndim > 0 and atol.shape != y0.shape:
        raise ValueError(f"atol has shape {atol.shape}, the state {y0.shape}")
    if np.any(atol < 0):
        raise ValueError("atol must be >= 0")
    if t_eval is None:
        t_eval = np.empty(0)
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval.size and (t_eval[0] < t0 or t_eval[-1] > t_bound or np.any(np.diff(t_eval) <= 0)):
        raise ValueError("t_eval must be sorted, unique and within t_span")
    events = list(events or [])
    terminal = [bool(getattr(e, "terminal", False)) for e in events]
    direction = [float(getattr(e, "direction", 0.0)) for e in events]
    t_events = [[] for _ in events]
    y_events = [[] for _ in events]

    solver = _Dop853(fun, t0, y0, t_bound, rtol, atol, first_step)
    g = [e(t0, y0) for e in events]
    ts, ys = [], []
    i_eval = 0
    status = None
    message = ""
    if t0 == t_bound:  # nothing to integrate: the samples at t0 are y0
        status = 0
        i_new = int(np.searchsorted(t_eval, t0, side="right"))
        if i_new:
            ts.append(t_eval[:i_new])
            ys.append(np.repeat(y0[:, None], i_new, axis=1))
    while status is None:
        if not solver.step():
            status, message = -1, TOO_SMALL_STEP
            break
        if solver.t >= t_bound:
            status = 0
        t, y = solver.t, solver.y
        sol = None
        if events:
            g_new = [e(t, y) for e in events]
            active = [k for k in range(len(events)) if _falls_or_rises(g[k], g_new[k], direction[k])]
            if active:
                sol = solver.dense_output()
                roots = [find_root(lambda tt, e=events[k]: e(tt, sol(tt)), solver.t_old, t) for k in active]
                if any(terminal[k] for k in active):
                    order = sorted(range(len(active)), key=roots.__getitem__)
                    active = [active[m] for m in order]
                    roots = [roots[m] for m in order]
                    first = next(m for m, k in enumerate(active) if terminal[k])
                    active, roots = active[:first + 1], roots[:first + 1]
                    status = 1
                for k, te in zip(active, roots):
                    t_events[k].append(te)
                    y_events[k].append(sol(te))
                if status == 1:
                    t = roots[-1]
                    y = sol(t)
            g = g_new
        i_new = int(np.searchsorted(t_eval, t, side="right"))
        if i_new > i_eval:
            if sol is None:
                sol = solver.dense_output()
            ts.append(t_eval[i_eval:i_new])
            ys.append(sol(t_eval[i_eval:i_new]))
            i_eval = i_new
    if status == 0:
        message = "The solver successfully reached the end of the integration interval."
    elif status == 1:
        message = "A termination event occurred."
    return Solution(
        t=np.hstack(ts) if ts else np.empty(0),
        y=np.hstack(ys) if ys else np.empty((y0.size, 0)),
        t_events=[np.asarray(te) for te in t_events],
        y_events=[np.asarray(ye) for ye in y_events],
        status=status,
        message=message,
        nfev=solver.nfev,
    )
