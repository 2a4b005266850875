"""``bat-opt solve``: plan one hit and re-simulate it (Algorithm 1 or an NLP)."""

from __future__ import annotations

import json

from bat_opt.cli.common import (EXIT_INFEASIBLE, EXIT_OK, as_flag, check_plot_path, fmt_vec, load, model_args,
                                planner_arg, problem_arg, save)
from bat_opt.problem import POLICIES

NAME = "solve"
HELP = "plan one hit and re-simulate it"


def add_arguments(p) -> None:
    problem_arg(p)
    planner_arg(p)
    p.add_argument("--hit-time", type=float, metavar="T", help="plan for this hit time [s] (default: scan)")
    p.add_argument("--policy", choices=POLICIES, help="scan policy (default: the problem's, 'earliest')")
    model_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="draw the batting configuration (Figs. 6b, 7)")


def _human(problem, plan) -> str:
    lines = [f"problem   {problem.name}", f"planner   {plan.planner} (impact model {plan.impact_model}, "
             f"energy model {plan.energy_model})"]
    if plan.ok:
        how = (f"Ipopt {plan.solver_status}, {plan.iterations} iterations, best of {plan.starts} start(s)"
               if plan.solver_status else
               f"{plan.hit_times_scanned} hit time(s) scanned, {plan.feasible_states} feasible state(s) at t_hit")
        lines += [
            f"hit       t = {plan.t_hit:.4f} s ({how})",
            f"arm       theta = {fmt_vec(plan.theta)} rad, theta_dot = {fmt_vec(plan.theta_dot)} rad/s",
            f"swing     tau = {plan.tau:.4f} s, tau1 = {plan.tau1:.4f} s, tau2 = {plan.tau2:.4f} s "
            f"(start at t = {plan.t_hit - plan.tau:.4f} s)",
            f"energy    E = {plan.energy:.4f} J",
            f"contact   p = {fmt_vec(plan.contact_point)} m, n = {fmt_vec(plan.contact_normal)}, "
            f"v_bn = {plan.v_bn:.4f} m/s",
            f"object    V+ = {fmt_vec(plan.object_velocity_after)} m/s, "
            f"omega+ = {plan.object_angular_velocity_after:.3f} rad/s",
            f"check     re-simulated: closest approach {plan.target_error * 1e3:.3g} mm from the target "
            f"{fmt_vec(problem.task.target)} after {plan.flight_time:.4f} s",
            f"time      {plan.solve_time_s * 1e3:.2f} ms",
        ]
    else:
        lines += [f"status    no feasible hit ({plan.status.value})", f"reason    {plan.reason}"]
        if plan.violations:
            lines += [f"violated  {k}: {v:.3g}" for k, v in plan.violations.items()]
    return "\n".join(lines)


def run(args) -> int:
    problem = load(args)
    if args.hit_time is not None:
        problem = as_flag(lambda: problem.with_task(hit_time=args.hit_time), "task", {"hit_time": args.hit_time})
    check_plot_path(args.plot)
    from bat_opt import solve

    plan = solve(problem, args.planner)
    if args.json:
        d = {"problem": problem.name, **plan.to_dict()}
        print(json.dumps(d, indent=2))
    else:
        print(_human(problem, plan))
    if args.plot:
        from bat_opt.plotting import plot_batting

        save(plot_batting(problem, plan), args.plot)
        if not args.json:
            print(f"plot      {args.plot}")
    return EXIT_OK if plan.ok else EXIT_INFEASIBLE

