"""A run: the generation loop, its callbacks, the run folder and its checkpoints, signals, several
processes, the finished run read back, many runs compared."""
