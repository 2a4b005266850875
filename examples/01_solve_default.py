"""01 -- Solve the default problem, re-simulate the plan, and print how close it gets.

Run:  MPLBACKEND=Agg python examples/01_solve_default.py

The default problem is the paper's elliptic object of Figs. 5-6 (bat_opt/data/default.toml,
the same as examples/fig5_6_ellipse.toml) with the assumed target d = (1.5, 0.1). The
discretised planner (Sec. III-E, Algorithm 1) scans hit times from the earliest the swing
allows and returns the minimum-energy state at the first hit time with a feasible state.
bat_opt.resimulate then starts from the planned arm state alone: it finds where the bat touches
the ellipse, applies the impact and flies the ellipse to its closest approach to the target.
"""

import bat_opt

problem = bat_opt.default_problem()
print(f"Problem: {problem.name}. The ellipse is thrown from {problem.flight.position} with velocity "
      f"{problem.flight.velocity}, spinning at {problem.flight.angular_velocity} rad/s; the target is "
      f"{problem.task.target}; the arm starts at rest at {problem.task.initial_pose}.")
print(f"Models: impact '{problem.model.impact}', energy '{problem.model.energy}'; "
      f"{problem.planner.samples} contact samples per hit time, policy '{problem.planner.policy}'.\n")

plan = bat_opt.solve(problem, "discretised")     # the public entry point; any of bat_opt.planner_names()
if not plan.ok:
    print(f"No plan: {plan.status.value}: {plan.reason}")
    raise SystemExit(1)

th1, th2 = plan.theta
th1d, th2d = plan.theta_dot
print(f"The planner scanned {plan.hit_times_scanned} hit times in {plan.solve_time_s * 1000:.1f} ms and hits at "
      f"t = {plan.t_hit:.3f} s, where {plan.feasible_states} sampled state(s) were feasible.")
print(f"Arm state at the hit: x = (theta1, theta2, theta1_dot, theta2_dot) = "
      f"({th1:.3f}, {th2:.3f}, {th1d:.3f}, {th2d:.3f}); energy E = {plan.energy:.3f} J.")
print(f"The swing lasts tau = {plan.tau:.3f} s: joint 1 accelerates for tau1 = {plan.tau1:.3f} s and "
      f"joint 2 for tau2 = {plan.tau2:.3f} s, then both cruise to the hit.")
print(f"The bat touches the ellipse at ({plan.contact_point[0]:.3f}, {plan.contact_point[1]:.3f}) with "
      f"normal ({plan.contact_normal[0]:.3f}, {plan.contact_normal[1]:.3f}) at normal speed "
      f"v_bn = {plan.v_bn:.3f} m/s.")

sim = bat_opt.resimulate(problem, plan.t_hit, plan.theta, plan.theta_dot)
print(f"\nRe-simulated from the arm state alone: contact {sim.a:.3f} m from J2 along the bat "
      f"(gap {sim.gap:.1e} m), impulse {sim.impulse:.4f} N s.")
print(f"The ellipse leaves at ({sim.velocity_after[0]:.3f}, {sim.velocity_after[1]:.3f}) m/s spinning at "
      f"{sim.angular_velocity_after:.2f} rad/s and passes the target {sim.flight_time:.3f} s later.")
print(f"Target error (closest approach of the centre to d): {sim.target_error:.2e} m.")
