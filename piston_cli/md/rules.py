"""Collision rules and contact-time solvers of the event-driven MD (docs/theory.md section P3).

Pure, jitted, scalar functions: they take velocities (and geometry) and return new velocities or
times; they touch no array. The kernels (disks.py, piston.py, scans.py) inline them in the event
loop; the tests call them directly against the formulas.

Units: lengths in sigma, masses in m, k_B = 1 (but every function takes sigma and m explicitly).

This module is inlined into the cached kernels of md/; the cache directory is keyed by every
source of md/ (jit_cache.py), so an edit here recompiles them.
"""

from __future__ import annotations

import math

from numba import njit

INF = math.inf


@njit(cache=True, inline="always", error_model="numpy")
def disk_disk(vix, viy, vjx, vjy, nx, ny, alpha):
    """Disk-disk collision with normal restitution ``alpha`` (docs/theory.md P3).

    ``(nx, ny)`` is the unit normal (r_i - r_j) / sigma at contact and g = v_i - v_j. The pair must
    be approaching (g.n < 0); equal masses are assumed:
    v_i' = v_i - (1 + alpha)/2 (g.n) n,  v_j' = v_j + (1 + alpha)/2 (g.n) n.
    Returns (vix', viy', vjx', vjy', gn) with gn = g.n before the collision; the energy lost is
    (1 - alpha^2) (m/4) gn^2.
    """
    gn = (vix - vjx) * nx + (viy - vjy) * ny
    h = 0.5 * (1.0 + alpha) * gn
    return vix - h * nx, viy - h * ny, vjx + h * nx, vjy + h * ny, gn


@njit(cache=True, inline="always", error_model="numpy")
def disk_disk_loss(gn, alpha, m):
    """Kinetic energy dissipated by one disk-disk collision, (1 - alpha^2) (m/4) (g.n)^2."""
    return (1.0 - alpha * alpha) * 0.25 * m * gn * gn


@njit(cache=True, inline="always", error_model="numpy")
def disk_piston(u, V, m, M):
    """Elastic disk-piston collision along x (docs/theory.md P3). Returns (u', V').

    u' = ((m - M) u + 2 M V)/(m + M), V' = ((M - m) V + 2 m u)/(m + M); for M = inf u' = 2V - u
    and V' = V. The disk's y velocity is unchanged (not an argument).
    """
    if math.isinf(M):
        return 2.0 * V - u, V
    s = m + M
    return ((m - M) * u + 2.0 * M * V) / s, ((M - m) * V + 2.0 * m * u) / s


@njit(cache=True, inline="always", error_model="numpy")
def disk_piston_inelastic(u, V, m, M, alpha_p):
    """Disk-piston collision along x with normal restitution ``alpha_p`` (0 < alpha_p <= 1).

    The relative velocity w = u - V becomes -alpha_p w and the momentum m u + M V is conserved:
    u' = u - (1 + alpha_p) M w / (m + M), V' = V + (1 + alpha_p) m w / (m + M); for M = inf
    u' = V - alpha_p w, V' = V. Returns (u', V', loss): the kinetic energy lost,
    loss = (1 - alpha_p^2) mu w^2 / 2 with mu = m M / (m + M) (mu = m for M = inf).

    The kernels call it only for alpha_p < 1 and keep :func:`disk_piston` for an elastic face
    (its round-off, hence the paper's trajectories, unchanged). TC model: a collision within tc
    of the disk's last collision is elastic, as a disk-disk one is (disks.collide_disks). A disk
    caught between a neighbour and an inelastic piston can collapse exactly as a row of disks
    does (each return to the piston loses a fraction of the relative speed, so the collisions
    pile up in finite time); the TC model is what keeps a disk-disk collapse off, and a disk's
    last collision time already counts its piston contacts there, so a disk-piston collision
    uses the same test on the disk's own history (the piston has no tc of its own).
    """
    w = u - V
    if math.isinf(M):
        return V - alpha_p * w, V, (1.0 - alpha_p * alpha_p) * 0.5 * m * w * w
    s = m + M
    h = (1.0 + alpha_p) * w / s
    return u - h * M, V + h * m, (1.0 - alpha_p * alpha_p) * 0.5 * (m * M / s) * w * w


@njit(cache=True, inline="always", error_model="numpy")
def wall(u):
    """Specular elastic reflection on a wall normal to this velocity component."""
    return -u


@njit(cache=True, inline="always", error_model="numpy")
def pair_time(dx, dy, dvx, dvy, sigma2):
    """Time until two disks at separation (dx, dy) with relative velocity (dvx, dvy) touch.

    Only approaching pairs (b = dr.dv < 0) can collide; a separating or tangential pair never
    does (Bannerman et al. 2012), which is what keeps a just-collided pair from re-colliding.
    The root is taken in the cancellation-free form c / (-b + sqrt(b^2 - dv^2 c)) with
    c = |dr|^2 - sigma^2; a slightly overlapping approaching pair (c < 0, round-off) gets 0.
    Returns inf when the disks miss each other. Valid while b^2 and dv^2 c are normal floats,
    i.e. relative speeds above ~1e-150 (in sigma per time unit) at separations of order sigma;
    below that b^2 underflows and the time is wrong (far beyond anything a run reaches: the TC
    model keeps a cooling gas from such speeds).
    """
    return pair_time_below(dx, dy, dvx, dvy, sigma2, INF)


@njit(cache=True, inline="always", error_model="numpy")
def gap_time(g0, g1, g2):
    """First time tau >= 0 at which a gap g(tau) = g0 + g1 tau + g2 tau^2 / 2 closes.

    Used for disk-piston contacts (the piston moves on a parabola under the reservoir force),
    for the piston reaching a wall and for the piston leaving its zone. A slightly negative gap
    (round-off) counts as zero. Roots come from the stable quadratic formula: with
    q = -(g1 + sign(g1) sqrt(disc))/2 the roots are q/A and g0/q, neither suffers cancellation.
    Returns inf if the gap never closes.
    """
    if g0 < 0.0:
        g0 = 0.0
    a = 0.5 * g2
    if a == 0.0:
        if g1 < 0.0:
            return -g0 / g1
        return INF
    if a < 0.0:
        # concave: the gap closes for sure; one root >= 0, the other <= 0
        disc = g1 * g1 - 4.0 * a * g0
        sq = math.sqrt(disc)
        if g1 >= 0.0:
            return (g1 + sq) / (-2.0 * a)
        return 2.0 * g0 / (sq - g1)
    # convex: closes only if approaching fast enough
    if g1 >= 0.0:
        return INF
    disc = g1 * g1 - 4.0 * a * g0
    if disc < 0.0:
        return INF
    return 2.0 * g0 / (math.sqrt(disc) - g1)


@njit(cache=True, inline="always", error_model="numpy")
def pair_time_below(dx, dy, dvx, dvy, sigma2, best):
    """pair_time, but returns inf at once when the contact cannot come before ``best``.

    The root c / (-b + sqrt(disc)) is at least c / (-2 b), so c >= -2 b best rules the pair out
    without a square root or a division (most candidates of a neighbour scan go this way).

    ``simd.pair_times4`` is this function over four candidates at once, with the same
    operations in the same order (tests/test_md_simd.py checks them bit for bit): change both.
    """
    b = dx * dvx + dy * dvy
    c = dx * dx + dy * dy - sigma2
    # b < 0 and c < -2 b best in one test, so one branch (rarely taken) per candidate: as two
    # tests the compiler emits two branches, and the sign of b is a coin flip for the branch
    # predictor. (b = 0 gives NaN with best = inf: the comparison is false, as it must be.)
    k = c + 2.0 * b * best
    m = b if b > k else k
    if m < 0.0:
        if c <= 0.0:
            return 0.0
        v2 = dvx * dvx + dvy * dvy
        disc = b * b - v2 * c
        if disc > 0.0:
            return c / (-b + math.sqrt(disc))
    return INF
