"""Studies over many problems: the planners side by side (``compare``), the seeded random
problems (``random_problems``) and parameter sweeps of the closed loop (``sweep``)."""
