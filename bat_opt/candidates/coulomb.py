"""The candidates with Coulomb friction at the bat (contact law ``coulomb``; bat_opt.model.friction,
docs/model.md, sec. 12): per pose, the slide modes' lines of joint rates and the slip-change
modes' points (through the impact's inverse, bat_opt.model.friction_inverse)."""

from __future__ import annotations

import numpy as np

from bat_opt.candidates.states import States, count_removed, register_family
from bat_opt.candidates.steps import poses
from bat_opt.model import arm as arm_model
from bat_opt.model.friction import NLP_MODES, Mode, arm_inverse_mass, body_inverse_mass
from bat_opt.model.friction_inverse import slip_change_states
from bat_opt.model.impact import contact_point_velocity, task_roots
from bat_opt.model.swing import closest_feasible, velocity_set

#: flight times sampled along the target's curve for the impact modes with a slip change: a coarse
#: grid over every flight time the object could take, then a fine one where the rates fit Omega
FRICTION_COARSE_TIMES = 128
FRICTION_FLIGHT_TIMES = 64
FRICTION_NEAR = 1.5


def half_lines(B, *rhs):
    """[lo, hi] of the x with B x <= r for every r of ``rhs`` (NaN-free; lo > hi when empty)."""
    lo, hi = np.full(np.shape(B), -np.inf), np.full(np.shape(B), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for r in rhs:
            bound = r / B
            hi = np.where(B > 0, np.minimum(hi, bound), hi)
            lo = np.where(B < 0, np.maximum(lo, bound), lo)
            lo = np.where((B == 0) & ~(r >= 0), np.inf, lo)
    return lo, hi


@register_family("coulomb")
def coulomb(P, times, branches, velocities, removed, flight, contacts, ok):
    """The rest of :func:`bat_opt.candidates.pipeline.evaluate` with Coulomb friction at the bat (bat_opt.model.friction; docs/model.md,
    sec. 12). At each pose the target is reached by a one-parameter family of joint rates per
    impact mode, as in the paper, but not through (12)-(14):

    - **slide** (s = +-1): the impulse is along n - mu s t, so V^+ = V^- + c (n - mu s t) and (12)
      with that direction gives c; the normal batting velocity is fixed and theta_dot lies on a
      line, as frictionless, with the slide's guards (the slip keeps its sign) as half-lines of
      theta1_dot;
    - **slide-stick**, **slide-reverse**: the impulse is any vector of a cone; each point of the
      target's curve V^+(T) = (q_x / T, q_y / T + g T / 2), sampled at
      :data:`FRICTION_FLIGHT_TIMES` flight times T, fixes the impulse, hence u^- (the closed-form
      inverse, checked by the forward map) and theta_dot = G^-1 (v_o - u^-) at the contact.

    The states then pass (26), (31) and Omega exactly as frictionless ones.
    """
    arm, T = P.arm, len(times)
    x, y, vx, vy, w = flight
    px, py, nx, ny, rx, ry, s = contacts
    ti, ki = np.nonzero(ok)
    cpx, cpy, cnx, cny, crx, cry, cs = (arr[ti, ki] for arr in (px, py, nx, ny, rx, ry, s))
    m, bidx, cj, th1, th2, a = poses(P, branches, removed, ti, T, cpx, cpy, cnx, cny)
    m, bidx, cj = m.astype(int), bidx.astype(int), cj.astype(int)
    pti = ti[m]
    pnx, pny, prx, pry = cnx[m], cny[m], crx[m], cry[m]
    X, Y, VX, VY, W = x[pti], y[pti], vx[pti], vy[pti], w[pti]
    mu, e, m_o, g = P.task.friction, P.task.restitution, P.object.mass, P.model.gravity
    ob = body_inverse_mass(pnx, pny, m_o, P.object.inertia, prx, pry)
    ab = arm_inverse_mass(arm, th1, th2, a, pnx, pny)
    Knn, Knt, Ktt = (u + v for u, v in zip(ob, ab))
    tx, ty = -pny, pnx
    vox, voy = contact_point_velocity(VX, VY, W, prx, pry)
    v_on, v_ot = pnx * vox + pny * voy, tx * vox + ty * voy
    gn1, gn2 = arm_model.contact_jacobian_n(arm, th1, th2, a, pnx, pny)
    gt1, gt2 = arm_model.contact_jacobian_n(arm, th1, th2, a, tx, ty)
    qx, qy = P.task.target[0] - X, P.task.target[1] - Y
    fam = []    # (pose, mode, root, c, flight time, v_bn, lam1, lam2, lo, hi, point)

    # slide: a line of theta_dot per root of (12) along n - mu s t
    for sv in (1, -1):
        c, tf, _ = task_roots(qx, qy, pnx - mu * sv * tx, pny - mu * sv * ty, VX, VY, g)
        a1, at1 = Knn - mu * sv * Knt, Knt - mu * sv * Ktt
        for r in (0, 1):
            cr, tfr = c[:, r], tf[:, r]
            with np.errstate(invalid="ignore"):
                good = np.isfinite(cr) & (cr > 0) & (tfr > 0) & (a1 > 0)
            i = np.nonzero(good)[0]
            p_n = m_o * cr[i]
            u_n = -p_n * a1[i] / (1.0 + e)
            v_bn = v_on[i] - u_n
            lam1, lam2 = v_bn / gn2[i], -gn1[i] / gn2[i]
            # u_t = v_ot - g_t . theta_dot = alpha - beta theta1_dot on the line; keep s u_t >= 0 at the
            # start and at the end of the impact (the slip never stops)
            alpha, beta = v_ot[i] - gt2[i] * lam1, gt1[i] + gt2[i] * lam2
            lo, hi = half_lines(sv * beta, sv * alpha, sv * (alpha + at1[i] * p_n))
            fam.append((i, NLP_MODES.index(Mode("slide", sv)), r, cr[i], tfr[i], v_bn, lam1, lam2, lo, hi, False))

    # slide-stick or slide-reverse: a point of theta_dot per flight time, on a coarse geometric grid
    # over every flight time the object could take, then on a fine grid over the flight times
    # whose rates come within Omega (the feasible arc is short: a few percent of the range)
    speed = np.hypot(VX, VY) + np.abs(W) * np.hypot(prx, pry)
    bat = arm.omega[0] * (arm.l1 + arm.l2 + arm.lb) + arm.omega[1] * (arm.l2 + arm.lb)
    v_cap = speed + 2.0 * (1.0 + e) * (speed + bat)       # the fastest the object can leave
    t_lo, t_hi = np.hypot(qx, qy) / v_cap, 2.0 * v_cap / g
    frac = np.linspace(0.0, 1.0, FRICTION_COARSE_TIMES)
    ctx = ((mu, e, m_o, g, arm.omega), Knn, Knt, Ktt, v_on, v_ot, gn1, gn2, gt1, gt2, qx, qy, VX, VY, pnx, pny)
    coarse = t_lo[:, None] * (t_hi / t_lo)[:, None] ** frac
    pts = slip_change_states(coarse, ctx, check=False)
    near = pts["excess"] <= FRICTION_NEAR
    lo_i = np.full(len(th1), FRICTION_COARSE_TIMES, dtype=int)
    hi_i = np.full(len(th1), -1, dtype=int)
    np.minimum.at(lo_i, pts["pose"][near], pts["time"][near])
    np.maximum.at(hi_i, pts["pose"][near], pts["time"][near])
    has = hi_i >= 0
    a_i, b_i = np.maximum(lo_i - 1, 0), np.minimum(hi_i + 1, FRICTION_COARSE_TIMES - 1)
    rows = np.nonzero(has)[0]
    fine = np.full((len(th1), FRICTION_FLIGHT_TIMES), np.nan)
    fine[rows] = (coarse[rows, a_i[rows], None]
                  + (coarse[rows, b_i[rows], None] - coarse[rows, a_i[rows], None]) * np.linspace(0.0, 1.0, FRICTION_FLIGHT_TIMES))
    pts = slip_change_states(fine, ctx)
    keep = pts["excess"] <= 1.0
    pts = {k: v[keep] for k, v in pts.items()}
    fam.append((pts["pose"], pts["mode"], pts["root"], pts["c"], pts["flight_time"], pts["v_bn"], pts["theta2_dot"],
                np.zeros(len(pts["pose"])), pts["theta1_dot"], pts["theta1_dot"], True))

    pose_has = np.zeros(len(th1), dtype=bool)
    for f in fam:
        pose_has[f[0]] = True
    count_removed(removed, "friction: no impact mode reaches the target", ~pose_has, pti, T)
    cat = lambda k, dtype=float: (np.concatenate([np.broadcast_to(np.asarray(f[k], dtype=dtype), (len(f[0]),)) for f in fam])
                                  if fam else np.empty(0, dtype=dtype))
    i = cat(0, int)
    mode, root = cat(1, int), cat(2, int)
    c, stf, v_bn, lam1, lam2, glo, ghi = (cat(k) for k in range(3, 10))
    point = cat(10, bool)
    root = mode * 4 + root      # groups of the starts: one per mode and root
    sti = pti[i]
    sth1, sth2, sa = th1[i], th2[i], a[i]
    S = len(i)
    if velocities and S:
        q0 = P.task.initial_pose
        lo, hi, okv = velocity_set(arm, sth1 - q0[0], sth2 - q0[1], lam1, lam2, P.swing_budget(times[sti]), P.swing_eps)
        lo, hi = np.maximum(lo, glo[:, None]), np.minimum(hi, ghi[:, None])
        okv = okv & (lo <= hi)
        ec = np.where(point, glo, arm_model.eta_c(arm, sth2, lam1, lam2, P.model.energy))
        xd, ea, eb = closest_feasible(lo, hi, okv, ec)
    else:
        xd = ea = eb = ec = np.full(S, np.nan)
    if velocities:
        count_removed(removed, "(26), (31), Omega: no theta1_dot", ~np.isfinite(xd), sti, T)
    mi = m[i]
    return States(times=times, removed=removed, contacts=rx.shape[-1], ti=sti, branch=bidx[i], config=cj[i],
                  root=root, px=cpx[mi], py=cpy[mi], nx=cnx[mi], ny=cny[mi], rx=crx[mi], ry=cry[mi], s=cs[mi],
                  theta1=sth1, theta2=sth2, a=sa, c=c, flight_time=stf, v_bn=v_bn, lam1=lam1, lam2=lam2,
                  theta1_dot=xd, eta_a=ea, eta_b=eb, eta_c=ec, mode=mode)
