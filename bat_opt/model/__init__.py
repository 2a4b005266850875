"""The paper's physics: the math backend, named tolerances, the shapes, flights with and without
drag, the impact (Sec. II), the arm (Sec. III-A, C, E), the swing timing (Sec. III-D) and braking.
Nothing here imports any other part of bat_opt (docs/architecture.md)."""
