"""NLP formulations of the hit state (CasADi + Ipopt), registered as bat_opt planners.

Each formulation poses the hit (contact, theta, theta_dot, tau, tau1, tau2, and in ``free_time``
the hit time) as a nonlinear program built from bat_opt.model's functions, which take CasADi
symbols as well as numpy arrays, and returns a bat_opt.plan.Plan verified by bat_opt.verify.
``hit_state`` (planner ``nlp``) and ``free_time`` (``nlp-free-time``) are named in the
``bat_opt.planners`` entry-point group of pyproject.toml, through which
bat_opt.planners.get_planner finds them.
"""
