"""The ``paper`` swing generator: the profile of Sec. III-D, eq. (27).

Joint k accelerates at theta_k_dot / tau_k for tau_k, then cruises until the hit, tau after the
swing starts. Its acceleration steps, so its jerk is unbounded (reported by the checks, not
held to the jerk limit).
"""

from __future__ import annotations

import math

import numpy as np

from bat_opt.plan import Plan
from bat_opt.trajectory.base import Limits, Segment, SwingResult, register_generator


class PaperSegment(Segment):
    """Sec. III-D: joint k accelerates at theta_k_dot / tau_k for tau_k, then cruises until the hit."""

    name = "paper"
    jerk_limited = False

    def __init__(self, t_hit, q0, theta_dot, tau, tau_k):
        super().__init__(t_hit - tau, tau)
        self.q0, self.v, self.tau_k = np.asarray(q0, float), np.asarray(theta_dot, float), np.asarray(tau_k, float)

    def sample(self, t):
        """(q [rad], dq [rad/s], ddq [rad/s^2]), each (len(t), 2), at planning times t [s] (clipped
        to the segment) in closed form: per joint, constant acceleration theta_k_dot / tau_k for
        tau_k from rest at q0, then constant rate theta_k_dot with zero acceleration."""
        s = np.clip(np.asarray(t, float) - self.start, 0.0, self.duration)[:, None]
        acc = self.v / self.tau_k
        ramp = s < self.tau_k
        q = np.where(ramp, self.q0 + 0.5 * acc * s * s, self.q0 + 0.5 * self.v * self.tau_k + self.v * (s - self.tau_k))
        dq = np.where(ramp, acc * s, self.v)
        ddq = np.where(ramp, acc + 0.0 * s, 0.0 * s)
        return q, dq, ddq


@register_generator("paper")
def paper_swing(problem, plan: Plan, limits: Limits) -> SwingResult:
    """The paper's profile from the plan's tau, tau1, tau2 [s] (27), started at t_hit - tau;
    a failed result if they are not all finite and positive."""
    budget = problem.swing_budget(plan.t_hit)
    if not all(math.isfinite(v) and v > 0 for v in (plan.tau, plan.tau1, plan.tau2)):
        return SwingResult(False, "paper", "the plan has no valid tau, tau1, tau2", budget=budget)
    seg = PaperSegment(plan.t_hit, problem.task.initial_pose, plan.theta_dot, plan.tau, (plan.tau1, plan.tau2))
    return SwingResult(True, "paper", "", seg, plan.tau, budget)
