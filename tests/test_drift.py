"""The asymmetric piston's ensemble drift (piston_cli.analysis.drift)."""

from pathlib import Path

import numpy as np

from piston_cli.analysis.drift import ensemble_positions, ode_path
from piston_cli.config import load_config


def test_ensemble_positions_interpolates_and_holds_a_stopped_run():
    runs = [(np.array([0.0, 10.0, 20.0]), np.array([50.0, 60.0, 80.0])),
            (np.array([0.0, 10.0]), np.array([50.0, 70.0]))]  # stopped at t = 10
    X = ensemble_positions(runs, np.array([5.0, 15.0]))
    assert np.array_equal(X, [[55.0, 70.0], [60.0, 70.0]])


def test_asymmetric_scene_drifts_towards_the_lossy_face():
    """configs/asymmetric_piston.toml in the ODE: the piston moves right (the right face is the
    inelastic one) and stops at the wall distance."""
    cfg = load_config(Path(__file__).resolve().parents[1] / "configs" / "asymmetric_piston.toml")
    assert cfg.alpha_p == (1.0, 0.8) and cfg.alpha == 1.0
    t, X = ode_path(cfg, "enskog")
    assert X[-1] > 94.9 and t[-1] < cfg.t_end and np.all(np.diff(X) > -1e-9)
