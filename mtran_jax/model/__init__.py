"""The model of the paper: the Matsuoka CPG (eqs. 1-6), the genome (§III-D), fitness (eq. 7), what one
episode is for every backend, and the gait measures (oscillation frequency, phase, speed)."""
