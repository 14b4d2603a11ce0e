"""What a run ended with, one type for every model (MD, ODE and the other macroscopic models).

Units: lengths in sigma, masses in m, k_B = 1; times in the simulation's own unit.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RunResult:
    """The final state of a run and how it stopped.

    The fields after ``wall_seconds`` belong to one kind of model and are None (or their default)
    for the others: the event counters to the MD, the right-hand-side count and the closure's
    range to the ODE.
    """

    stop_reason: str  # "t_end" | "collapse" | "wall_distance" | "temperature_ratio" | "interrupted" | ...
    t_final: float  # time of the final state (the stop time, or t_end)
    X: float  # piston position
    V: float  # piston velocity
    T1: float  # left chamber temperature
    T2: float  # right chamber temperature
    n_samples: int  # samples written (sample times <= t_final)
    wall_seconds: float  # the simulation's own wall time (no imports, no output set-up)
    collapse_time: float | None = None
    collapse_side: str | None = None  # "left" | "right" | None
    # MD only
    events: int | None = None
    collisions: int | None = None
    tc_collisions: int | None = None
    piston_collisions: int | None = None
    wall_collisions: int | None = None
    n_frames: int = 0
    stall: bool = False
    # macroscopic models only
    nfev: int | None = None
    closure_out_of_range_time: float | None = None
    closure_regularized_time: float | None = None
    n_bounces: int = 0  # elastic bounces off the wall of an empty chamber
    collapse_time_extrapolated: float | None = None
