"""The robot: M-TRAN II configurations (the lattice description, connection rules) and their MJCF."""
