"""granpiston: granular gases separated by a freely moving piston.

Event-driven molecular dynamics of inelastic hard disks with a massive elastic piston, and the
macroscopic model of Brito, Renne & Van den Broeck, Europhys. Lett. 70, 29 (2005).

Units throughout: k_B = 1, lengths in units of sigma, masses in units of m (unless a run
configuration sets other values), time in sigma * sqrt(m / (k_B T0)).
"""

__version__ = "0.1.0"
