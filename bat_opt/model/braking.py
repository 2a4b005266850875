"""Braking after the impact: where each joint comes to rest (the follow-through constraint).

The impact changes the joint rates (bat_opt.model.arm.joint_velocity_after); braking each
joint time-optimally under its acceleration limit Phi_k and jerk limit j_k from zero
acceleration stops it after the closed-form distance of :func:`braking_distance`
(docs/model.md, sec. 7). Both functions run on numpy and on CasADi symbols: the NLPs impose
"the arm stops inside Theta" as a constraint, the discretised planner as a filter.
"""

from __future__ import annotations

from bat_opt.model import arm as A
from bat_opt.model.backend import ops


def braking_distance(v0, a, j):
    """Distance [rad] to stop from rate v0 >= 0 [rad/s] at zero acceleration, time-optimal under
    |acceleration| <= a [rad/s^2] and |jerk| <= j [rad/s^3] (the profile of a Ruckig
    velocity-interface brake): v0^2 / 2a + v0 a / 2j when v0 >= a^2 / j, else v0^(3/2) / sqrt(j)
    (no constant-deceleration phase); continuous and C1 in v0 >= 0."""
    o = ops(v0)
    return o.where(v0 >= a * a / j, v0 * v0 / (2.0 * a) + v0 * a / (2.0 * j), v0 * o.sqrt(o.fmax(v0, 0.0) / j))


def braking_end(arm: A.Arm, theta1, theta2, theta1_dot, theta2_dot, a, nx, ny, impulse):
    """Where each joint comes to rest after the impact (numpy or CasADi).

    The bat receives the impulse -``impulse`` n [N s] at distance ``a`` [m] from J2 with the
    arm at (theta, theta_dot); each joint then brakes time-optimally under Phi and the jerk
    limits. Returns ((theta1_end, theta2_end) [rad], (theta1_dot+, theta2_dot+) [rad/s])."""
    v = A.joint_velocity_after(arm, theta1, theta2, theta1_dot, theta2_dot, a, nx, ny, impulse)
    ends = []
    for q, vk, acc, jerk in zip((theta1, theta2), v, arm.phi, arm.jerk):
        speed = ops(vk).sqrt(vk * vk + 1e-18)
        ends.append(q + vk / speed * braking_distance(speed, acc, jerk))
    return tuple(ends), v
