"""02 -- Solve every example problem of the paper and set the results next to the printed ones.

Run:  MPLBACKEND=Agg python examples/02_paper_examples.py

For each file in examples/ (Figs. 5-6, 7, 8a, 8b; each file's header says what is printed and
what had to be assumed or constructed) this plans
  * at the paper's hit time (the file's task.hit_time, or the printed impact time),
  * the same with the paper's printed models (impact = energy = "paper"),
  * by the scan of Algorithm 1 (policy "earliest") and over the whole scan ("min-energy"),
and prints one table row per plan: hit time, arm state x = (theta1, theta2, theta1_dot,
theta2_dot), energy E, the swing timings tau1, tau2 and the re-simulated target error. The
paper's printed state gets a row of its own, with its energy in both models and its own
re-simulated target error on the file's throw. Energies are in J, with the model named.
"""

import dataclasses
import math
from pathlib import Path

import bat_opt
from bat_opt.planners import discretised
from bat_opt.model.arm import energy
from bat_opt.problem import Model
from bat_opt.model.swing import swing_residuals, timing

HERE = Path(__file__).resolve().parent

#: what the paper prints for each example: hit time, state x, energy (printed model), tau1, tau2
PAPER = {
    "fig5_6_ellipse": dict(where="Fig. 6 (optimal)", t=0.39, x=(-0.286, 2.182, -0.85, -2.868), E=-3.602),
    "fig7_polygon": dict(where="Fig. 7", t=0.45, x=(0.219, 1.479, 0.525, -4.884), E=None),
    "fig8a_pingpong": dict(where="Fig. 8a", t=0.45, x=(0.038, 2.262, 0.086, -3.276), E=None,
                           tau1=0.011, tau2=0.439),
    "fig8b_hexagon": dict(where="Fig. 8b", t=0.3, x=(-0.052, 2.163, -0.352, -4.769), E=None,
                          tau1=0.215, tau2=0.159),
}

HEADER = ("| example | row | t_hit | theta1 | theta2 | theta1_dot | theta2_dot | E [J] (model) | tau1 | tau2 "
          "| target error |")


def fmt(v, spec=".3f"):
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def row(example, label, t, x, E, E_model, tau1, tau2, err):
    xs = " | ".join(fmt(v) for v in x) if x else " | ".join("-" * 4)
    e = f"{fmt(E)} ({E_model})" if E is not None and math.isfinite(E) else "-"
    err_s = "-" if err is None or not math.isfinite(err) else f"{err * 1000:.2g} mm"
    return f"| {example} | {label} | {fmt(t)} | {xs} | {e} | {fmt(tau1)} | {fmt(tau2)} | {err_s} |"


def plan_row(example, label, P, plan):
    if not plan.ok:
        return (f"| {example} | {label} | {fmt(plan.t_hit)} | no plan: {plan.status.value} | | | | | | | |"), plan
    return row(example, label, plan.t_hit, (*plan.theta, *plan.theta_dot), plan.energy, P.model.energy,
               plan.tau1, plan.tau2, plan.target_error), plan


def main():
    rows, notes = [], []
    for path in sorted(HERE.glob("fig*.toml")):
        P = bat_opt.load_problem(path)
        name = path.stem
        paper = PAPER[name]
        t_paper = paper["t"]
        x = paper["x"]
        q0 = P.task.initial_pose
        # the printed state itself: energies in both models, swing timing, and what it does on
        # this file's throw
        E_rigid = energy(P.arm, *x, "rigid", P.model.gravity)
        E_paper = energy(P.arm, *x, "paper", P.model.gravity)
        tau, tau1, tau2 = timing(x[0] - q0[0], x[1] - q0[1], x[2], x[3], *P.arm.phi, t_paper - P.task.planning_latency)
        sim = bat_opt.resimulate(P, t_paper, x[:2], x[2:])
        ineq, _ = swing_residuals(P.arm, x[0] - q0[0], x[1] - q0[1], x[2], x[3], tau, tau1, tau2,
                                  t_paper - P.task.planning_latency)
        broken = {k: float(v) for k, v in ineq.items() if v > 1e-9}
        swing = ("satisfies every swing constraint" if not broken else
                 "breaks " + ", ".join(f"{k} by {v:.3g}" for k, v in broken.items()))
        printed_E = f"{paper['E']:.3f} (printed)" if paper["E"] is not None else "not printed"
        rows.append(f"| {name} | paper, {paper['where']} | {t_paper:.3f} | " + " | ".join(fmt(v) for v in x)
                    + f" | {printed_E} | {fmt(paper.get('tau1'))} | {fmt(paper.get('tau2'))} | - |")
        rows.append(row(name, "printed x, bat_opt's numbers", t_paper, x, E_rigid, "rigid", tau1, tau2, sim.target_error))
        notes.append(f"{name}: the printed state has E = {E_rigid:.3f} J (rigid) / {E_paper:.3f} J (paper "
                     f"model); re-simulated on this file's throw it touches at a = {sim.a:.3f} m (gap "
                     f"{sim.gap * 1000:+.2f} mm) and misses the target by {sim.target_error * 1000:.3g} mm; with "
                     f"tau_p = {P.task.planning_latency} s and tau1 at the midpoint of (31) it {swing}.")

        at = P.with_task(hit_time=t_paper)
        r, p_at = plan_row(name, f"bat_opt at t = {t_paper}", at, discretised.plan(at))
        rows.append(r)
        paper_models = dataclasses.replace(at, model=Model(impact="paper", energy="paper", gravity=P.model.gravity))
        rows.append(plan_row(name, f"bat_opt at t = {t_paper}, paper models", paper_models,
                             discretised.plan(paper_models))[0])
        if name == "fig7_polygon" and not p_at.ok:
            dense = at.with_settings(vertex_normals=101)
            rows.append(plan_row(name, f"bat_opt at t = {t_paper}, 101 normals/vertex", dense,
                                 discretised.plan(dense))[0])
            notes.append(f"{name}: with the paper's 11 normals per vertex nothing is feasible at t = 0.45 "
                         f"({p_at.status.value}): the printed contact normal lies between two sampled "
                         f"normals, 3 mm inside the reachability limit (19); 101 normals find a state.")
        if name == "fig5_6_ellipse":
            # the printed optimum sits on the edge of (31) only if tau_p = 0: plan with that, densely
            for m in ("rigid", "paper"):
                Q = dataclasses.replace(at.with_task(planning_latency=0.0).with_settings(samples=20000),
                                        model=Model(impact=m, energy=m, gravity=P.model.gravity))
                rows.append(plan_row(name, f"bat_opt at t = {t_paper}, tau_p = 0, 20000 samples, {m} models", Q,
                                     discretised.plan(Q))[0])
        scan = P.with_task(hit_time=None)
        for policy in ("earliest", "min-energy"):
            rows.append(plan_row(name, f"bat_opt scan, {policy}", scan, discretised.plan(scan, policy=policy))[0])

    print("Every example of the paper, solved by the discretised planner (models 'rigid' unless the row\n"
          "says 'paper models'; target errors are re-simulated). 'paper' rows are the printed numbers;\n"
          "'printed x' rows evaluate the printed state with bat_opt's models on the example's throw.\n")
    print(HEADER)
    print("|" + "---|" * HEADER.count("|")[:-1] if False else "|" + "---|" * (HEADER.count("|") - 1))
    for r in rows:
        print(r)
    print()
    for n in notes:
        print("- " + n)
    print("\nWhat the table shows:")
    print("- Fig. 6: with the file's tau_p = 0.005 and 400 samples the planner's optimum at t = 0.39 is near the\n"
          "  printed one (theta1 0.013 rad higher, theta1_dot -0.82 vs -0.85). The printed optimum breaks (31)\n"
          "  with any tau_p above 0.4 ms; with tau_p = 0 and 20000 samples the planner returns exactly the printed\n"
          "  pose (-0.286, 2.182) and theta1_dot = -0.85 (the Omega_1 limit), in either model. theta2_dot then\n"
          "  follows from v_bn, which depends on the target, and the target of Figs. 5-6 is not printed, so\n"
          "  -2.868 is not expected. The printed energy -3.602 is reproduced by neither model (docs/model.md, sec. 8).")
    print("- Fig. 7: the printed state re-simulates to a 15 mm miss (the printed V+ itself passes 2 cm\n"
          "  from the target, docs/model.md, sec. 8); the planner's own plans hit it to machine precision. Like\n"
          "  Fig. 6's, the printed state sits on the edge of (31) with tau_p = 0 (0.0656 <= 0.0657) and\n"
          "  breaks it with tau_p = 0.005: the paper's simulations seem to have used no latency. Its\n"
          "  contact was chosen by hand, so it is not the minimum-energy state.")
    print("- Fig. 8: the throws were constructed so that the printed state reaches the target (error ~0);\n"
          "  the planner at the same hit time then picks the minimum-energy state of that throw, which\n"
          "  need not be the printed one (the paper's real throw is unknown).")


if __name__ == "__main__":
    main()
