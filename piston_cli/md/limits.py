"""What a run obeys whichever engine runs it (engine.py, reference.py): the stall bound and the
progress cadence.

Units: lengths in sigma, masses in m, k_B = 1.
"""

from __future__ import annotations

from piston_cli import hard_disks
from piston_cli.config import RunConfig

#: progress reports at most this often (wall seconds)
REPORT_SECONDS = 0.25
#: stall: simulated time advanced by less than this times max(1, t) over md.stall_events events
STALL_REL = 1e-9
#: stall: the event rate per disk exceeds this many times the initial collision frequency
STALL_RATE_FACTOR = 1e3


def stall_window(cfg: RunConfig) -> float:
    """Shortest time md.stall_events events may take before the run counts as stalled.

    A cooling gas only slows down: its collision frequency per disk never exceeds the initial
    Enskog value nu0 = 2 n sigma g(eta) sqrt(pi T / m) (2D hard disks, Henderson's g) of its
    densest, hottest chamber by much. A packing squeezed by the piston (a jam against the P2
    reservoir, an inelastic collapse held off by the TC model) has an event rate that grows
    without bound as it cools. So md.stall_events events in less time than
    stall_events / (N * STALL_RATE_FACTOR * nu0) are a stall: the run ends cleanly, says so.
    """
    nu0 = 0.0
    for N, T, length in ((cfg.N1, cfg.T1, cfg.x0), (cfg.N2, cfg.T2, cfg.Lx - cfg.x0)):
        if N > 0:
            n = N / (length * cfg.Ly)
            nu0 = max(nu0, hard_disks.collision_frequency(n, T, cfg.sigma, cfg.m))
    N = cfg.N1 + cfg.N2
    if N == 0 or nu0 == 0.0:
        return 0.0
    return cfg.md.stall_events / (N * STALL_RATE_FACTOR * nu0)
