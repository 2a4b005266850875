"""The pipeline's steps every contact law shares: both arm configurations (20) of each contact
in each Theta_2 branch, and the velocity step on each pose's line (25) (the feasible set of (26),
(31) and Omega, E's minimiser eta_c and the feasible rate nearest it), compiled where the
kernels of bat_opt.kernels are available."""

from __future__ import annotations

import numpy as np

from bat_opt.candidates.states import count_removed
from bat_opt.kernels import ik_kernel, ik_parameters, parameters as kernel_parameters, velocity_kernel
from bat_opt.model import arm as arm_model
from bat_opt.model.swing import closest_feasible, velocity_set


def poses(P, branches, removed, ti, T, cpx, cpy, cnx, cny):
    """Both configurations (20) of each contact in each Theta_2 branch: (contact index, branch
    index, configuration, theta1, theta2, a) of the poses that exist, with the removals counted."""
    parts = []
    kernel = ik_kernel()
    for bi, b in enumerate(branches):
        if kernel is None:
            th1, th2, a, masks = arm_model.inverse_kinematics(P.arm, cpx, cpy, cnx, cny, *P.arm.theta2_limits(b))
        else:   # the same, compiled (bat_opt.kernels)
            out = kernel(np.column_stack([cpx, cpy, cnx, cny]), ik_parameters(P.arm, P.arm.theta2_limits(b)))
            th1, th2, a, code = (out[:, 2 * k:2 * k + 2] for k in range(4))
            masks = arm_model.ik_masks(code)
        for name, key in (("Theta_1", "theta1_range"), ("(18) bat length", "bat_length"), ("Theta_2", "theta2_range")):
            count_removed(removed, name, masks[key], ti, T)
        mi, ci = np.nonzero(np.isfinite(th1))
        parts.append((mi, np.full(len(mi), bi), ci, th1[mi, ci], th2[mi, ci], a[mi, ci]))
    return [np.concatenate([p[i] for p in parts]) for i in range(6)]


def velocity_step(P, th1, th2, lam1, lam2, budget):
    """(theta1_dot, eta_a, eta_b, eta_c) of each pose's line (25): the feasible set of (26), (31)
    and Omega (bat_opt.model.swing.velocity_set), E's minimiser eta_c on the line and the feasible
    rate nearest it. The compiled kernel of these functions (bat_opt.kernels) where there is one,
    else numpy."""
    q0 = P.task.initial_pose
    kernel = velocity_kernel(P.model.energy)
    if kernel is not None:
        rows = np.column_stack([th1 - q0[0], th2 - q0[1], lam1, lam2, budget, th2])    # kernels.INPUTS
        out = kernel(rows, kernel_parameters(P.arm, P.swing_eps))
        return out[:, 0], out[:, 1], out[:, 2], out[:, 3]
    lo, hi, ok = velocity_set(P.arm, th1 - q0[0], th2 - q0[1], lam1, lam2, budget, P.swing_eps)
    ec = arm_model.eta_c(P.arm, th2, lam1, lam2, P.model.energy)
    return (*closest_feasible(lo, hi, ok, ec), ec)
