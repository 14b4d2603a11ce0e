"""Suite-wide test settings.

Hypothesis runs derandomized by default (profile "gate"): each property test tries the same
examples on every run, so `make test` on a clean clone passes or fails the same way every time.
A random search belongs in an exploratory run: `HYPOTHESIS_PROFILE=explore make test` draws
fresh examples (a find there is fixed, then kept as a named test or a narrower assumption, as in
test_md_rules.py, whose pair-time test such a search once broke with an underflowing product).
"""

from __future__ import annotations

import os

from hypothesis import settings

settings.register_profile("gate", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "gate"))
