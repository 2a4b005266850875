"""A candidate hit state as a Plan: its hit time, pose, rates, timing, contact, energy and the
spread of its miss at the target (unverified: the planners verify what they return)."""

from __future__ import annotations

import math

import numpy as np

from bat_opt.candidates.spread import state_squared_miss
from bat_opt.candidates.states import States, state_energy
from bat_opt.model.swing import timing
from bat_opt.plan import Plan
from bat_opt.problem import Problem


def state_plan(problem: Problem, st: States, i: int, planner: str, energy: float | None = None, **fields) -> Plan:
    """Candidate ``i`` of ``st`` (a state with a feasible theta1_dot) as an unverified Plan of
    ``planner``: its hit time, pose, rates, the timing of (27) with tau1 at the midpoint of (31),
    its contact and energy [J] (computed if not given); ``fields`` set the rest."""
    P = problem
    t_hit = float(st.times[st.ti[i]])
    q0 = P.task.initial_pose
    th1, th2, th1d = float(st.theta1[i]), float(st.theta2[i]), float(st.theta1_dot[i])
    th2d = float(st.lam1[i] + st.lam2[i] * th1d)
    tau, tau1, tau2 = timing(th1 - q0[0], th2 - q0[1], th1d, th2d, *P.arm.phi, P.swing_budget(t_hit), P.swing_eps)
    if energy is None:
        energy = float(state_energy(P, st, np.array([i]))[0])
    if "spread" not in fields:
        squared = float(state_squared_miss(P, st, [i])[0])
        fields["spread"] = math.sqrt(max(squared, 0.0)) if math.isfinite(squared) else math.nan   # rounding: -1e-20
    return Plan.of(P, planner, t_hit=t_hit, theta=(th1, th2),
                theta_dot=(th1d, th2d), tau=float(tau), tau1=float(tau1), tau2=float(tau2), energy=float(energy),
                contact_point=(float(st.px[i]), float(st.py[i])), contact_normal=(float(st.nx[i]), float(st.ny[i])),
                v_bn=float(st.v_bn[i]), flight_time=float(st.flight_time[i]),
                eta=(float(st.eta_a[i]), float(st.eta_b[i])), **fields)
