"""Single collisions of each kind against the formulas of docs/theory.md P3 (md/rules.py)."""

import decimal
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from piston_cli.md import rules

finite = st.floats(-10, 10, allow_nan=False)


@given(finite, finite, finite, finite, st.floats(0, 2 * math.pi), st.floats(0.05, 1.0))
@settings(max_examples=200, deadline=None)
def test_disk_disk_inelastic_formula(vix, viy, vjx, vjy, phi, alpha):
    nx, ny = math.cos(phi), math.sin(phi)
    gn0 = (vix - vjx) * nx + (viy - vjy) * ny
    a, b, c, d, gn = rules.disk_disk(vix, viy, vjx, vjy, nx, ny, alpha)
    assert gn == pytest.approx(gn0, abs=1e-12)
    # v_i' = v_i - (1+alpha)/2 (g.n) n, v_j' = v_j + (1+alpha)/2 (g.n) n
    h = (1 + alpha) / 2 * gn0
    assert (a, b, c, d) == pytest.approx((vix - h * nx, viy - h * ny, vjx + h * nx, vjy + h * ny), abs=1e-12)
    # momentum conserved, normal relative velocity reversed and scaled by alpha, tangential kept
    assert a + c == pytest.approx(vix + vjx, abs=1e-12)
    assert b + d == pytest.approx(viy + vjy, abs=1e-12)
    assert (a - c) * nx + (b - d) * ny == pytest.approx(-alpha * gn0, abs=1e-11)
    assert (a - c) * -ny + (b - d) * nx == pytest.approx((vix - vjx) * -ny + (viy - vjy) * nx, abs=1e-11)
    # energy lost = (1 - alpha^2) m/4 (g.n)^2 (m = 1)
    e0 = 0.5 * (vix**2 + viy**2 + vjx**2 + vjy**2)
    e1 = 0.5 * (a**2 + b**2 + c**2 + d**2)
    assert e0 - e1 == pytest.approx(rules.disk_disk_loss(gn0, alpha, 1.0), abs=1e-10)
    assert rules.disk_disk_loss(gn0, alpha, 1.0) == pytest.approx((1 - alpha**2) / 4 * gn0**2)


def test_disk_disk_head_on_example():
    # i moves right at 1 into j at rest, normal from j to i is -x: alpha = 0.5
    a, b, c, d, gn = rules.disk_disk(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.5)
    assert gn == -1.0
    assert (a, b, c, d) == pytest.approx((0.25, 0.0, 0.75, 0.0))


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.01, 1e6))
@settings(max_examples=200, deadline=None)
def test_disk_piston_finite_mass(u, V, M):
    m = 1.0
    u2, V2 = rules.disk_piston(u, V, m, M)
    assert u2 == pytest.approx(((m - M) * u + 2 * M * V) / (m + M), rel=1e-12, abs=1e-12)
    assert V2 == pytest.approx(((M - m) * V + 2 * m * u) / (m + M), rel=1e-12, abs=1e-12)
    # elastic: momentum and energy conserved
    assert m * u2 + M * V2 == pytest.approx(m * u + M * V, rel=1e-9, abs=1e-9)
    assert m * u2**2 + M * V2**2 == pytest.approx(m * u**2 + M * V**2, rel=1e-9, abs=1e-9)


def test_disk_piston_equal_masses_exchange():
    assert rules.disk_piston(2.0, -1.0, 1.0, 1.0) == pytest.approx((-1.0, 2.0))


def test_disk_piston_fixed_wall():
    assert rules.disk_piston(1.5, 0.0, 1.0, math.inf) == (-1.5, 0.0)
    assert rules.disk_piston(1.5, 0.25, 1.0, math.inf) == (2 * 0.25 - 1.5, 0.25)


@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.01, 1e6), st.floats(0.01, 1.0))
@settings(max_examples=300, deadline=None)
def test_disk_piston_inelastic_formula(u, V, M, alpha_p):
    """u' - V' = -alpha_p (u - V), momentum kept, loss (1 - alpha_p^2) mu (u - V)^2 / 2."""
    m = 1.0
    u2, V2, loss = rules.disk_piston_inelastic(u, V, m, M, alpha_p)
    w = u - V
    assert u2 == pytest.approx(u - (1 + alpha_p) * M / (m + M) * w, rel=1e-12, abs=1e-12)
    assert V2 == pytest.approx(V + (1 + alpha_p) * m / (m + M) * w, rel=1e-12, abs=1e-12)
    assert u2 - V2 == pytest.approx(-alpha_p * w, rel=1e-9, abs=1e-9)
    assert m * u2 + M * V2 == pytest.approx(m * u + M * V, rel=1e-9, abs=1e-9)
    mu = m * M / (m + M)
    assert loss == pytest.approx((1 - alpha_p**2) * mu * w * w / 2, rel=1e-12, abs=1e-300)
    e0 = 0.5 * m * u * u + 0.5 * M * V * V
    e1 = 0.5 * m * u2 * u2 + 0.5 * M * V2 * V2
    assert e0 - e1 == pytest.approx(loss, rel=1e-6, abs=1e-9 * max(1.0, e0))
    # alpha_p = 1 is the elastic rule (to round-off; the kernels keep disk_piston's own formula)
    assert rules.disk_piston_inelastic(u, V, m, M, 1.0)[:2] == pytest.approx(
        rules.disk_piston(u, V, m, M), rel=1e-12, abs=1e-12)


@given(st.floats(-5, 5), st.floats(0.01, 1.0))
@settings(max_examples=100, deadline=None)
def test_disk_piston_inelastic_fixed_wall(u, alpha_p):
    """M = inf, the wall at rest: u' = -alpha_p u exactly, loss (1 - alpha_p^2) m u^2 / 2."""
    m = 1.7
    u2, V2, loss = rules.disk_piston_inelastic(u, 0.0, m, math.inf, alpha_p)
    assert u2 == -alpha_p * u and V2 == 0.0
    assert loss == pytest.approx((1 - alpha_p**2) * m * u * u / 2, rel=1e-14, abs=1e-300)
    assert 0.5 * m * (u * u - u2 * u2) == pytest.approx(loss, rel=1e-9, abs=1e-12)


def test_disk_piston_inelastic_example():
    # a disk at 2 into a piston of mass 3 at rest, alpha_p = 0.5: w' = -1, momentum 2
    u2, V2, loss = rules.disk_piston_inelastic(2.0, 0.0, 1.0, 3.0, 0.5)
    assert (u2, V2) == pytest.approx((-0.25, 0.75))
    assert loss == pytest.approx(0.75 * 0.75 * 4 / 2)  # (1 - 1/4) (3/4) 2^2 / 2
    assert 0.5 * 4 - (0.5 * 0.25**2 + 1.5 * 0.75**2) == pytest.approx(loss)


def test_wall_specular():
    assert rules.wall(0.7) == -0.7


def test_pair_time_head_on_and_rules():
    # centres 3 apart on x, closing at 2: contact (distance 1) after 1
    assert rules.pair_time(-3.0, 0.0, 2.0, 0.0, 1.0) == pytest.approx(1.0)
    # separating or tangential pairs never collide
    assert rules.pair_time(-3.0, 0.0, -2.0, 0.0, 1.0) == math.inf
    assert rules.pair_time(-3.0, 0.0, 0.0, 1.0, 1.0) == math.inf
    # miss
    assert rules.pair_time(-3.0, 2.0, 1.0, 0.0, 1.0) == math.inf
    # slightly overlapping and approaching (round-off): now; overlapping and separating: never
    assert rules.pair_time(-0.999999, 0.0, 1.0, 0.0, 1.0) == 0.0
    assert rules.pair_time(-0.999999, 0.0, -1.0, 0.0, 1.0) == math.inf


def _contact_reference(dx, dy, dvx, dvy, sigma2):
    """First time |dr + dv t| = sigma from the quadratic formula, inf if never (approaching
    pairs only), 0 for an overlapping approaching pair: independent of md/rules.py. Evaluated in
    60-digit decimal arithmetic from the exact float inputs, so that neither the textbook root's
    cancellation nor an underflow of |dv|^2 (hypothesis found dv = 4e-163) spoils it."""
    with decimal.localcontext() as ctx:
        ctx.prec = 60
        dx, dy, dvx, dvy, sigma2 = (decimal.Decimal(v) for v in (dx, dy, dvx, dvy, sigma2))
        b = dx * dvx + dy * dvy
        if b >= 0:
            return math.inf
        c = dx * dx + dy * dy - sigma2
        if c <= 0:
            return 0.0
        v2 = dvx * dvx + dvy * dvy
        disc = b * b - v2 * c
        if disc <= 0:
            return math.inf
        return float((-b - disc.sqrt()) / v2)


@given(finite, finite, finite, finite,
       st.one_of(st.just(math.inf), st.just(0.0), st.floats(1e-6, 1e3)))
@settings(max_examples=500, deadline=None)
def test_pair_time_below_is_the_contact_time_when_earlier_than_best(dx, dy, dvx, dvy, best):
    # the neighbour scan's pruned solver (one branch per candidate): it must return the contact
    # time whenever that is earlier than best, and never a time earlier than best otherwise.
    # Relative speeds whose squares underflow (below ~1e-150, rules.pair_time) are outside the
    # solver's stated range, and so are products dr * dv that underflow to 0 (hypothesis found
    # dx = 4e-262 with dvx = -3e-91: two coincident disks, b = 0 in floats, whereas the exact b
    # is negative; disks in the MD are never more than round-off inside each other).
    assume(all(v == 0.0 or abs(v) > 1e-100 for v in (dvx, dvy)))
    assume(all(a == 0.0 or v == 0.0 or abs(a * v) > 1e-300 for a, v in ((dx, dvx), (dy, dvy))))
    ref = _contact_reference(dx, dy, dvx, dvy, 1.0)
    got = rules.pair_time_below(dx, dy, dvx, dvy, 1.0, best)
    assert not math.isnan(got)
    if ref < best * (1 - 1e-9):
        assert got == pytest.approx(ref, rel=1e-7, abs=1e-12)
    elif ref > best * (1 + 1e-9):
        assert got >= best


def test_pair_time_below_self_and_resting_pairs():
    # a disk against itself (dr = dv = 0) and pairs without relative motion: b = 0, never
    for best in (math.inf, 1.0, 0.0):
        assert rules.pair_time_below(0.0, 0.0, 0.0, 0.0, 1.0, best) == math.inf
        assert rules.pair_time_below(0.0, 0.0, 1.0, -2.0, 1.0, best) == math.inf
        assert rules.pair_time_below(3.0, 0.0, 0.0, 0.0, 1.0, best) == math.inf
    # pruning: contact at t = 1 is reported below best = 1.5, not below best = 0.5
    assert rules.pair_time_below(-3.0, 0.0, 2.0, 0.0, 1.0, 1.5) == pytest.approx(1.0)
    assert rules.pair_time_below(-3.0, 0.0, 2.0, 0.0, 1.0, 0.5) >= 0.5


def _sane(lo, hi):
    # physical magnitudes: zero or above 1e-30 (squares of subnormals underflow in any formula)
    return st.floats(lo, hi).filter(lambda x: x == 0 or abs(x) > 1e-30)


@given(_sane(0.0, 100.0), _sane(-50, 50), _sane(-10, 10))
@settings(max_examples=300, deadline=None)
def test_gap_time_is_first_root(g0, g1, g2):
    t = rules.gap_time(g0, g1, g2)
    roots = [r.real for r in np.roots([g2 / 2, g1, g0]) if abs(r.imag) < 1e-9 * max(1, abs(r)) and r.real >= -1e-12] if g2 != 0 else ([-g0 / g1] if g1 < 0 else [])
    closing_now = g1 < 0 or (g1 == 0 and g2 < 0)
    roots = [r for r in roots if r > 1e-12 or closing_now]
    if not roots:
        assert t == math.inf or (g0 + g1 * t + g2 * t * t / 2) == pytest.approx(0, abs=1e-6)
    else:
        assert t == pytest.approx(min(roots), rel=1e-7, abs=1e-9)


def test_gap_time_no_cancellation():
    # tiny gap, fast approach, tiny deceleration: the naive formula loses all digits
    g0, g1, g2 = 1e-12, -1.0, -1e-9
    t = rules.gap_time(g0, g1, g2)
    assert t == pytest.approx(1e-12, rel=1e-12)
    # constant force pushing the piston into a disk from rest: g = g0 - a t^2/2
    assert rules.gap_time(2.0, 0.0, -1.0) == pytest.approx(2.0)
    # piston that first recedes then comes back under the force: g = v t - t^2/2 -> t = 2 v
    assert rules.gap_time(0.0, 3.0, -1.0) == pytest.approx(6.0)
    # negative gap (round-off) counts as contact if closing
    assert rules.gap_time(-1e-15, -1.0, 0.0) == 0.0
