"""Simulation: the cpu (MuJoCo C), mjx and warp backends, the single-episode simulation, perturbed worlds
and the memory a batch needs."""
