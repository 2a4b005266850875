"""The frictionless candidates (the paper's pipeline, contact law ``frictionless``): after the
reachable contacts, (13) and (14) on the roots of the task equation (12), both arm
configurations (20), the normal batting velocity (10) with the problem's impact model, the
velocity step on each pose's line (25) and, with ``planner.brake``, the follow-through."""

from __future__ import annotations

import numpy as np

from bat_opt.candidates.states import States, count_removed, register_family
from bat_opt.candidates.steps import poses, velocity_step
from bat_opt.model.braking import braking_end
from bat_opt.model.impact import impact_gain, nWn_arm, task_roots
from bat_opt.model.swing import lambdas


@register_family("frictionless")
def frictionless(P, times, branches, velocities, removed, flight, contacts, ok_reach) -> States:
    """The rest of :func:`bat_opt.candidates.pipeline.evaluate` without friction (module docstring)."""
    arm, T = P.arm, len(times)
    x, y, vx, vy, w = flight
    px, py, nx, ny, rx, ry, s = contacts
    K = rx.shape[-1]
    col = lambda v: v[:, None]
    (dx, dy), g = P.task.target, P.model.gravity
    c, tf, disc_ok = task_roots(dx - col(x), dy - col(y), nx, ny, col(vx), col(vy), g)
    ok13 = ok_reach & disc_ok
    count_removed(removed, "(13) real root of (12)", ok_reach & ~disc_ok)
    root_ok = np.isfinite(c) & (c > 0) & (tf > 0)
    ok14 = ok13 & root_ok.any(axis=-1)
    count_removed(removed, "(14) v_bn > v_on, flight time > 0", ok13 & ~ok14)

    # compress to the surviving contacts
    ti, ki = np.nonzero(ok14)
    sel = lambda arr: arr[ti, ki]
    cpx, cpy, cnx, cny, crx, cry, cs = map(sel, (px, py, nx, ny, rx, ry, s))
    cc, ctf, croot = c[ti, ki], tf[ti, ki], root_ok[ti, ki]

    # inverse kinematics, both configurations (20), for each Theta_2 branch; each pose with each
    # usable root of (12)
    mp, bp, cp, tp1, tp2, ap = poses(P, branches, removed, ti, T, cpx, cpy, cnx, cny)
    mj, rj = np.nonzero(croot[mp.astype(int)])
    m, bidx, cj = mp[mj].astype(int), bp[mj].astype(int), cp[mj].astype(int)
    th1, th2, a = tp1[mj], tp2[mj], ap[mj]
    sti = ti[m]
    spx, spy, snx, sny, srx, sry, ss = (arr[m] for arr in (cpx, cpy, cnx, cny, crx, cry, cs))
    sc, stf = cc[m, rj], ctf[m, rj]

    # normal batting velocity from the root c = k (v_bn - v_on), (10)
    Vx, Vy, W = vx[sti], vy[sti], w[sti]
    v_on = snx * (Vx - W * sry) + sny * (Vy + W * srx)
    nWn = nWn_arm(arm, th1, th2, a, snx, sny, P.object.mass, P.object.inertia, srx, sry, P.model.impact)
    v_bn = v_on + sc / impact_gain(nWn, P.task.restitution, P.object.mass)
    lam1, lam2 = lambdas(arm, th1, th2, a, snx, sny, v_bn)

    S = len(th1)
    if velocities and S:
        xd, ea, eb, ec = velocity_step(P, th1, th2, lam1, lam2, P.swing_budget(times[sti]))
    else:
        xd = ea = eb = ec = np.full(S, np.nan)
    if velocities:
        count_removed(removed, "(26), (31), Omega: no theta1_dot", ~np.isfinite(xd), sti, T)
    if velocities and S and P.planner.brake:
        # the follow-through of each pose's minimum-energy state must stay inside Theta (a filter
        # on that state; the NLPs impose it as a constraint over the whole set)
        (e1, e2), _ = braking_end(arm, th1, th2, xd, lam1 + lam2 * xd, a, snx, sny, P.object.mass * sc)
        (lo1, hi1), (lo2, hi2) = arm.theta1_range, P.theta2_limits
        with np.errstate(invalid="ignore"):
            stops = (e1 >= lo1) & (e1 <= hi1) & (e2 >= lo2) & (e2 <= hi2)
        count_removed(removed, "follow-through leaves Theta", np.isfinite(xd) & ~stops, sti, T)
        xd = np.where(stops, xd, np.nan)
    return States(times=times, removed=removed, contacts=K, ti=sti, branch=bidx, config=cj, root=rj,
                  px=spx, py=spy, nx=snx, ny=sny, rx=srx, ry=sry, s=ss, theta1=th1, theta2=th2, a=a,
                  c=sc, flight_time=stf, v_bn=v_bn, lam1=lam1, lam2=lam2, theta1_dot=xd, eta_a=ea, eta_b=eb,
                  eta_c=ec)
