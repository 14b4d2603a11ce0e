"""The vector contact times (md/simd.py) against the scalar rule (rules.pair_time_below), and the
stack buffer the scans collect candidates in (intrinsics.stack_i64)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings, strategies as st
from numba import njit

from piston_cli.md import kernel as K
from piston_cli.md.intrinsics import stack_i64
from piston_cli.md.rules import pair_time_below
from piston_cli.md.simd import pair_times4


@njit(cache=False, _nrt=False)
def _vector(D, idx, x, y, u, w, t, s2, best):
    buf = stack_i64(8)
    for k in range(4):
        buf[k] = idx[k]
    return pair_times4(D, buf, 0, x, y, u, w, t, s2, best)


@njit(cache=False)
def _scalar(D, idx, x, y, u, w, t, s2, best):
    """kernel.scan_cell over the four candidates, lane by lane: every lane's time and the first
    lane with the earliest one."""
    out = np.empty(4)
    for q in range(4):
        j = idx[q]
        dtj = t - D[j * K.ND + K.TL]
        dx = x - (D[j * K.ND + K.RX] + D[j * K.ND + K.VX] * dtj)
        dy = y - (D[j * K.ND + K.RY] + D[j * K.ND + K.VY] * dtj)
        out[q] = pair_time_below(dx, dy, u - D[j * K.ND + K.VX], w - D[j * K.ND + K.VY], s2, best)
    return out


def _rows(rng, n, spread):
    D = np.zeros(n * K.ND)
    D[K.RX::K.ND] = rng.uniform(-spread, spread, n)
    D[K.RY::K.ND] = rng.uniform(-spread, spread, n)
    D[K.VX::K.ND] = rng.normal(size=n)
    D[K.VY::K.ND] = rng.normal(size=n)
    D[K.TL::K.ND] = rng.uniform(0.0, 0.2, n)
    D[K.LNK::K.ND] = np.nan  # columns the vector scan must not read
    D[K.TLAST::K.ND] = np.nan
    D[K.CNT::K.ND] = np.nan
    return D


def _check(D, idx, x, y, u, w, t, s2, best):
    tmin, lane = _vector(D, idx, x, y, u, w, t, s2, best)
    times = _scalar(D, idx, x, y, u, w, t, s2, best)
    # the bound prunes lane by lane against the same best in both, so every lane's time agrees
    # bit for bit, and the vector result is the first lane with the earliest time
    assert tmin == times.min()
    assert lane == int(np.argmin(times))
    return times


def test_vector_times_equal_the_scalar_rule_bit_for_bit():
    rng = np.random.default_rng(7)
    hits = 0
    for trial in range(3000):
        D = _rows(rng, 12, 2.0)
        idx = rng.integers(0, 12, 4)  # repeated rows: ties between lanes
        best = np.inf if trial % 2 else float(rng.exponential(0.5))
        x, y = rng.uniform(-0.5, 0.5, 2)
        u, w = rng.normal(size=2)
        times = _check(D, idx, x, y, u, w, 0.1, 1.0, best)
        hits += np.isfinite(times).sum()
    assert hits > 2000  # the scenes do collide


def test_self_touching_and_overlapping_lanes():
    """The padding lane (the disk itself: dr = dv = 0) never collides; a touching approaching pair
    (c = 0) collides now; a slightly overlapping approaching one (c < 0) too; a separating one
    never; a miss (negative discriminant) never."""
    D = np.zeros(5 * K.ND)
    # 0: the disk itself at (0, 0) moving (1, 0); 1: touching at (1, 0) at rest (approached)
    D[0 * K.ND + K.VX] = 1.0
    D[1 * K.ND + K.RX] = 1.0
    # 2: overlapping by 1e-12 at (-(1 - 1e-12), 0) moving (2, 0): approaching from behind
    D[2 * K.ND + K.RX] = -(1.0 - 1e-12)
    D[2 * K.ND + K.VX] = 2.0
    # 3: at (0, 3) moving up: separating; 4: at (3, 5) at rest: missed
    D[3 * K.ND + K.RY] = 3.0
    D[3 * K.ND + K.VY] = 1.0
    D[4 * K.ND + K.RX] = 3.0
    D[4 * K.ND + K.RY] = 5.0
    for idx, want in (([0, 0, 0, 0], (np.inf, 0)), ([0, 3, 4, 1], (0.0, 3)),
                      ([3, 2, 1, 0], (0.0, 1)), ([0, 3, 4, 0], (np.inf, 0))):
        idx = np.array(idx)
        assert _vector(D, idx, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, np.inf) == want
        _check(D, idx, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, np.inf)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-2, 2), st.floats(-2, 2)),
                min_size=4, max_size=4),
       st.floats(0.0, 5.0) | st.just(np.inf))
def test_vector_times_equal_the_scalar_rule_for_any_rows(rows, best):
    D = np.zeros(4 * K.ND)
    for q, (rx, ry, vx, vy) in enumerate(rows):
        D[q * K.ND:q * K.ND + 4] = rx, ry, vx, vy
    _check(D, np.arange(4), 0.0, 0.0, 0.5, -0.25, 0.0, 1.0, best)


def test_stack_buffer_holds_what_is_written():
    @njit(cache=False, _nrt=False)
    def roundtrip(vals):
        buf = stack_i64(36)
        for k in range(36):
            buf[k] = vals[k] * 3
        s = 0
        for k in range(36):
            s += buf[k] - vals[k] * 3
        return s, buf.shape[0]

    assert roundtrip(np.arange(36, dtype=np.int64) - 5) == (0, 36)
