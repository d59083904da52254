"""Right-hand sides: the full lattice and the amplitude equations of order 1 and 2."""
