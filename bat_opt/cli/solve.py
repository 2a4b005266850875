"""``bat-opt solve``: plan one hit and re-simulate it (Algorithm 1 or an NLP)."""

from __future__ import annotations

import json

from bat_opt import solve
from bat_opt.cli.common import (EXIT_INFEASIBLE, EXIT_OK, animate_arg, check_animation_path, check_distinct_outputs,
                                check_plot_path, fmt_vec, load_for_planner, planner_arg, planning_args, problem_arg,
                                save, save_animation, say)

NAME = "solve"
HELP = "plan one hit and re-simulate it"


def add_arguments(p) -> None:
    """The options of ``bat-opt solve``."""
    problem_arg(p)
    planner_arg(p)
    planning_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--plot", metavar="FILE", help="draw the batting configuration (Figs. 6b, 7)")
    animate_arg(p, "animate the plan: the arm from rest through the swing, the hit and the follow-through "
                   "(the ruckig commands, else the paper swing), the object's incoming and outgoing flight and "
                   "the target, from t = 0 to 0.1 s after the closest approach to the target")


# --- animations (shared with simulate) --------------------------------------------------------

def _animate(args, problem, plan, path) -> None:
    """Animate the plan: the arm follows its ruckig commands (else the paper generator's, when
    the plan's swing does not fit Ruckig); say which, and where the file went."""
    from bat_opt.plotting.animation import animate_plan
    from bat_opt.trajectory.commands import build_commands

    cmd, note = None, ""
    if plan.ok:
        cmd = build_commands(problem, plan, "ruckig")
        if not cmd.made:
            why = cmd.reason
            cmd = build_commands(problem, plan, "paper")
            if cmd.made:
                note = f"the animation follows the paper swing: ruckig cannot make the plan's swing ({why})"
            else:
                note = (f"the arm stays at rest in the animation: neither ruckig ({why}) nor paper ({cmd.reason}) "
                        f"can make the plan's swing")
                cmd = None
    line = save_animation(animate_plan(problem, plan, cmd), path)
    say(args, line + (f"; {cmd.generator} swing" if cmd is not None else "; the arm stays at rest"))
    if note:
        say(args, f"note      {note}")


def _human(problem, plan) -> str:
    friction = f", friction mu = {plan.friction:g}" if plan.friction else ""
    lines = [f"problem   {problem.name}", f"planner   {plan.planner} (impact model {plan.impact_model}, "
             f"energy model {plan.energy_model}{friction})"]
    if plan.ok:
        how = (f"{plan.solver or 'Ipopt'} {plan.solver_status}, {plan.iterations} iterations, best of {plan.starts} start(s)"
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
            f"omega+ = {plan.object_angular_velocity_after:.3f} rad/s"
            + (f", impact {plan.impact_mode}" if plan.friction else ""),
            f"check     re-simulated: closest approach {plan.target_error * 1e3:.3g} mm from the target "
            f"{fmt_vec(problem.task.target)} after {plan.flight_time:.4f} s",
            f"spread    {plan.spread * 1e3:.3g} mm RMS at the target, predicted under the problem's uncertainty "
            f"({plan.selection} selection)",
            f"time      {plan.solve_time_s * 1e3:.2f} ms",
        ]
    else:
        lines += [f"status    no feasible hit ({plan.status.value})", f"reason    {plan.reason}"]
        if plan.violations:
            lines += [f"violated  {k}: {v:.3g}" for k, v in plan.violations.items()]
    return "\n".join(lines)


def run(args) -> int:
    """Plan one hit, print it (a summary or --json), and draw it with --plot."""
    problem, options = load_for_planner(args)
    check_plot_path(args.plot)
    animation = check_animation_path(args.animate)
    check_distinct_outputs(("--plot", args.plot), ("--animate", args.animate), inputs=[args.problem])
    plan = solve(problem, args.planner, **options)
    if args.json:
        print(json.dumps({"problem": problem.name, **plan.to_dict()}, indent=2))
    else:
        print(_human(problem, plan))
    if args.plot:
        from bat_opt.plotting import plot_batting

        say(args, save(plot_batting(problem, plan), args.plot))
    if animation is not None:
        _animate(args, problem, plan, animation)
    return EXIT_OK if plan.ok else EXIT_INFEASIBLE
