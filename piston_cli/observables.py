"""The recorded observables, shared by both models: H5MD paths below /observables and dtypes.

Units: positions in sigma, temperatures in k_B T (k_B = 1), forces and energies in the same
units; the counters are cumulative event counts. docs/output.md describes each one.
"""

import numpy as np

COMMON = {
    "piston/position": np.float64,
    "piston/velocity": np.float64,
    "left/temperature": np.float64,
    "right/temperature": np.float64,
    "left/force": np.float64,
    "right/force": np.float64,
    "energy/kinetic": np.float64,
    "energy/piston": np.float64,
    "energy/dissipated": np.float64,
}

# Event counters, MD only.
COUNTERS = {
    "collisions": np.int64,
    "events": np.int64,
    "tc_collisions": np.int64,
}

ODE = dict(COMMON)
# The macroscopic model with ode.piston_friction also records the piston's kinetic temperature
# Tp = M <V^2> of its fluctuations (docs/theory.md 8); energy/piston then holds M v^2/2 + Tp/2.
ODE_FRICTION = {**COMMON, "piston/temperature": np.float64}
LANGEVIN = dict(COMMON)
MD = {**COMMON, **COUNTERS}
