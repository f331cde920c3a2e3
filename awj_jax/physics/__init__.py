"""Physical terms of the SPH right-hand side, one concept per module."""
