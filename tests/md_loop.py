"""A helper of the MD tests (not a test module): the event loop run to t_end as the engine runs
it (syncs included), with the look-ahead loop forced on or off, without a writer."""

from __future__ import annotations

import numpy as np

from piston_cli.config import from_dict
from piston_cli.md import engine, kernel as K


def run_loop(data: dict, lookahead: int):
    """The engine of the config ``data`` after its event loop ran to t_end (the sample buffer
    dropped), with Q_LOOKAHEAD = ``lookahead``."""
    cfg = from_dict(data)
    eng = engine.Engine(cfg)
    eng.load_state(engine.prepare(cfg))
    eng.Q[K.Q_LOOKAHEAD] = lookahead
    eng.rebuild()
    times = np.array([0.0, cfg.t_end])
    while True:
        st = eng.run_block(times, np.zeros(0), 100_000)
        eng.I[K.I_NBUF] = 0
        if st == K.ST_SYNC:
            eng.advance_all()
            eng.rebuild()
        elif st not in (K.ST_BUDGET, K.ST_BUFFER):
            return eng
