"""Candidate hit states on a discretisation of the contacts (Sec. III-B to III-E, Algorithm 1).

At each hit time the contacts (22)-(23) are sampled, those failing n_x > 0, (19), (13) or (14)
are removed, both arm configurations (20) are solved and kept inside Theta_1, Theta_2 and on the
bat (18), and for each feasible pose and each usable root of (12) the exact feasible set of
theta1_dot (bat_opt.model.swing.velocity_set) is intersected with the minimiser eta_c of E.
:func:`evaluate` returns every surviving candidate (:class:`States`) with the counts each
condition removed; the discretised planner picks its plan from them, the NLPs their starts.
Everything is vectorised over hit times and contacts at once (there is no Python loop over
contacts): numpy, with the velocity step and the inverse kinematics in C where the compiled
kernels of bat_opt.kernels are available (the same model functions, traced by CasADi).
"""

from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np

from bat_opt.kernels import ik_kernel, ik_parameters, parameters as kernel_parameters, velocity_kernel
from bat_opt.model import arm as arm_model
from bat_opt.model.braking import braking_end
from bat_opt.model.friction import NLP_MODES, Mode, arm_inverse_mass, body_inverse_mass, frictional_impact
from bat_opt.model.impact import contact_point_velocity, impact_gain, nWn_arm, task_roots
from bat_opt.model.backend import quadratic_roots
from bat_opt.model.swing import closest_feasible, lambdas, timing, velocity_set
from bat_opt.plan import Plan, Status
from bat_opt.problem import Problem

#: elimination counts, in the order the conditions are applied, with the unit each counts
CONDITIONS = {
    "n_x > 0": ("contacts", Status.UNREACHABLE),
    "(19) reachability": ("contacts", Status.UNREACHABLE),
    "(13) real root of (12)": ("contacts", Status.TASK_CONDITION),
    "(14) v_bn > v_on, flight time > 0": ("contacts", Status.TASK_CONDITION),
    "Theta_1": ("configurations", Status.JOINT_RANGE),
    "(18) bat length": ("configurations", Status.JOINT_RANGE),
    "Theta_2": ("configurations", Status.JOINT_RANGE),
    "friction: no impact mode reaches the target": ("configurations", Status.TASK_CONDITION),
    "(26), (31), Omega: no theta1_dot": ("states", Status.NO_FEASIBLE_VELOCITY),
    "follow-through leaves Theta": ("states", Status.FOLLOW_THROUGH),
}


def deepest_failure(removed: dict) -> Status:
    """The status of the last condition (in :data:`CONDITIONS` order) that removed anything, from
    removal counts by condition: how far the best candidate got."""
    status = Status.UNREACHABLE
    for name, (_, st) in CONDITIONS.items():
        if int(removed.get(name, 0)):
            status = st
    return status


def removed_summary(removed: dict) -> str:
    """The removal counts by condition as text, "name: count what, ..." ("" if none removed)."""
    return ", ".join(f"{name}: {int(v)} {CONDITIONS[name][0]}" for name, v in removed.items() if int(v))


@dataclass(kw_only=True)
class States:
    """Every candidate state that survived to the velocity step, flattened, at hit times t (built
    by keyword: 26 arrays of the same length are too easy to pass in the wrong order)."""

    times: np.ndarray           # (T,) the hit times evaluated
    removed: dict               # condition -> (T,) counts
    contacts: int               # contact samples per hit time
    ti: np.ndarray              # (S,) index into times
    branch: np.ndarray          # (S,) index into the branches evaluated
    config: np.ndarray          # (S,) 0: theta1 = alpha + beta, 1: alpha - beta, (20)
    root: np.ndarray            # (S,) which root of (12)
    px: np.ndarray; py: np.ndarray; nx: np.ndarray; ny: np.ndarray
    rx: np.ndarray; ry: np.ndarray; s: np.ndarray
    theta1: np.ndarray; theta2: np.ndarray; a: np.ndarray
    c: np.ndarray; flight_time: np.ndarray; v_bn: np.ndarray
    lam1: np.ndarray; lam2: np.ndarray
    theta1_dot: np.ndarray; eta_a: np.ndarray; eta_b: np.ndarray
    eta_c: np.ndarray
    #: (S,) the impact mode of each state, an index into bat_opt.model.friction.NLP_MODES (-1: frictionless)
    mode: np.ndarray | None = None

    def __post_init__(self):
        if self.mode is None:
            self.mode = np.full(len(self.theta1), -1, dtype=int)

    @property
    def feasible(self):
        """Which candidates have a feasible theta1_dot, (S,) bool."""
        return np.isfinite(self.theta1_dot)

    def per_time(self, mask=None):
        """Feasible candidates (or those of ``mask``) per hit time, (T,) int."""
        m = self.feasible if mask is None else mask
        return np.bincount(self.ti[m], minlength=len(self.times))


def _count(removed, name, mask, ti_of=None, T=None):
    """Add the per-time count of ``mask`` (True = removed) to removed[name].

    ``mask`` has shape (T, ...) or, for compressed candidates, (N, ...) with time index ti_of.
    """
    per_row = mask.sum(axis=tuple(range(1, mask.ndim))) if mask.ndim > 1 else mask.astype(int)
    if ti_of is not None:
        per_row = np.bincount(ti_of, weights=per_row, minlength=T).astype(int)
    removed[name] = removed.get(name, 0) + per_row


def evaluate(problem: Problem, times, branches=None, velocities: bool = True) -> States:
    """Run the discretised pipeline at hit times ``times`` (planning starts at t = 0)."""
    P, arm = problem, problem.arm
    times = np.atleast_1d(np.asarray(times, dtype=float))
    T = len(times)
    branches = (P.branch,) if branches is None else tuple(branches)
    x, y, vx, vy, phi, w = P.flight.at(times)
    shape = P.object.shape
    rx, ry, nx, ny, s = shape.contacts(phi, P.planner.samples, P.planner.vertex_normals)
    K = rx.shape[-1]
    col = lambda v: v[:, None]
    px, py = col(x) + rx, col(y) + ry
    removed: dict = {}

    ok_n = nx > 0
    _count(removed, "n_x > 0", ~ok_n)
    ok_reach = ok_n & (np.abs(nx * px + ny * py) <= arm.l1)
    _count(removed, "(19) reachability", ok_n & ~ok_reach)
    if P.task.friction > 0:
        return _evaluate_frictional(P, times, branches, velocities, removed, (x, y, vx, vy, w),
                                    (px, py, nx, ny, rx, ry, s), ok_reach)
    (dx, dy), g = P.task.target, P.model.gravity
    c, tf, disc_ok = task_roots(dx - col(x), dy - col(y), nx, ny, col(vx), col(vy), g)
    ok13 = ok_reach & disc_ok
    _count(removed, "(13) real root of (12)", ok_reach & ~disc_ok)
    root_ok = np.isfinite(c) & (c > 0) & (tf > 0)
    ok14 = ok13 & root_ok.any(axis=-1)
    _count(removed, "(14) v_bn > v_on, flight time > 0", ok13 & ~ok14)

    # compress to the surviving contacts
    ti, ki = np.nonzero(ok14)
    sel = lambda arr: arr[ti, ki]
    cpx, cpy, cnx, cny, crx, cry, cs = map(sel, (px, py, nx, ny, rx, ry, s))
    cc, ctf, croot = c[ti, ki], tf[ti, ki], root_ok[ti, ki]

    # inverse kinematics, both configurations (20), for each Theta_2 branch; each pose with each
    # usable root of (12)
    mp, bp, cp, tp1, tp2, ap = _poses(P, branches, removed, ti, T, cpx, cpy, cnx, cny)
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
        xd, ea, eb, ec = _velocity_step(P, th1, th2, lam1, lam2, P.swing_budget(times[sti]))
    else:
        xd = ea = eb = ec = np.full(S, np.nan)
    if velocities:
        _count(removed, "(26), (31), Omega: no theta1_dot", ~np.isfinite(xd), sti, T)
    if velocities and S and P.planner.brake:
        # the follow-through of each pose's minimum-energy state must stay inside Theta (a filter
        # on that state; the NLPs impose it as a constraint over the whole set)
        (e1, e2), _ = braking_end(arm, th1, th2, xd, lam1 + lam2 * xd, a, snx, sny, P.object.mass * sc)
        (lo1, hi1), (lo2, hi2) = arm.theta1_range, P.theta2_limits
        with np.errstate(invalid="ignore"):
            stops = (e1 >= lo1) & (e1 <= hi1) & (e2 >= lo2) & (e2 <= hi2)
        _count(removed, "follow-through leaves Theta", np.isfinite(xd) & ~stops, sti, T)
        xd = np.where(stops, xd, np.nan)
    return States(times=times, removed=removed, contacts=K, ti=sti, branch=bidx, config=cj, root=rj,
                  px=spx, py=spy, nx=snx, ny=sny, rx=srx, ry=sry, s=ss, theta1=th1, theta2=th2, a=a,
                  c=sc, flight_time=stf, v_bn=v_bn, lam1=lam1, lam2=lam2, theta1_dot=xd, eta_a=ea, eta_b=eb,
                  eta_c=ec)


def _velocity_step(P, th1, th2, lam1, lam2, budget):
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


#: flight times sampled along the target's curve for the impact modes with a slip change: a coarse
#: grid over every flight time the object could take, then a fine one where the rates fit Omega
FRICTION_COARSE_TIMES = 128
FRICTION_FLIGHT_TIMES = 64
FRICTION_NEAR = 1.5


def _poses(P, branches, removed, ti, T, cpx, cpy, cnx, cny):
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
            _count(removed, name, masks[key], ti, T)
        mi, ci = np.nonzero(np.isfinite(th1))
        parts.append((mi, np.full(len(mi), bi), ci, th1[mi, ci], th2[mi, ci], a[mi, ci]))
    return [np.concatenate([p[i] for p in parts]) for i in range(6)]


def _half_lines(B, *rhs):
    """[lo, hi] of the x with B x <= r for every r of ``rhs`` (NaN-free; lo > hi when empty)."""
    lo, hi = np.full(np.shape(B), -np.inf), np.full(np.shape(B), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        for r in rhs:
            bound = r / B
            hi = np.where(B > 0, np.minimum(hi, bound), hi)
            lo = np.where(B < 0, np.maximum(lo, bound), lo)
            lo = np.where((B == 0) & ~(r >= 0), np.inf, lo)
    return lo, hi


def _slip_change_inverse(mode_seq, p_n, p_t, Knn, Knt, Ktt, mu, e):
    """The relative contact velocities (u_n, u_t) [m/s] whose impact in a mode with a slip change
    gives the impulse (p_n, p_t) [N s]: the inverse of bat_opt.model.friction.mode_impulse, in closed
    form. The slip direction s and the slip-change impulse p* follow from p_t / p_n; u_t = -a_t1 p*,
    and u_n solves the energetic condition, a quadratic, for a slip change during compression
    (first two roots) or restitution (last two). Shape (..., 4) each, NaN where absent; every root
    is checked by the forward map afterwards."""
    admits = np.abs(Knt) <= mu * Ktt
    r_stick = -Knt / Ktt
    if mode_seq == "slide-stick":
        s = np.where(p_t < r_stick * p_n, 1.0, -1.0)
        r2 = r_stick
    else:
        s = -np.sign(Knt)
        r2 = mu * s
    r1 = -mu * s
    with np.errstate(divide="ignore", invalid="ignore"):
        ps = (p_t - r2 * p_n) / (r1 - r2)
        a1, at1, a2 = Knn + Knt * r1, Knt + Ktt * r1, Knn + Knt * r2
        D = p_n - ps
        ee = e * e
        # compression: w = -u_n(p*) solves (1-e^2) w^2 - 2 a2 (D + e^2 p*) w + a2^2 D^2 - e^2 a1 a2 p*^2 = 0
        w = quadratic_roots(1.0 - ee, -2.0 * a2 * (D + ee * ps), a2 * a2 * D * D - ee * a1 * a2 * ps * ps)
        un_c = -w - (a1 * ps)[..., None]
        # restitution: v = -u_n^- solves (e^2-1) v^2 + 2 a1 (p* + D) v - a1^2 p*^2 - 2 a1^2 p* D - a1 a2 D^2 = 0
        v = quadratic_roots(ee - 1.0, 2.0 * a1 * (ps + D), -a1 * a1 * ps * ps - 2.0 * a1 * a1 * ps * D - a1 * a2 * D * D)
        u_n = np.concatenate([un_c, -v], axis=-1)
        u_t = np.broadcast_to((-at1 * ps)[..., None], u_n.shape)
    valid = (mode_seq == "slide-stick") == admits
    u_n = np.where((valid & (ps >= 0) & (D >= 0))[..., None], u_n, np.nan)
    return u_n, u_t, s


def _slip_change_points(TF, ctx, check: bool = True) -> dict:
    """The states of the slide-stick and slide-reverse modes at flight times TF (poses x F) [s]:
    the target's curve fixes V^+, hence the impulse, hence u^- (:func:`_slip_change_inverse`,
    each root checked by the forward map bat_opt.model.friction.frictional_impact to 1e-9), and
    theta_dot = G^-1 (v_o - u^-) with G = [g_n; g_t]. Returns flat arrays with the pose and time
    index of each state and its ``excess``, max(|theta_k_dot| / Omega_k). ``check=False`` skips
    the forward check (the coarse pass, which only brackets the arc within Omega)."""
    P, Knn, Knt, Ktt, v_on, v_ot, gn1, gn2, gt1, gt2, qx, qy, VX, VY, nx, ny = ctx
    mu, e, m_o, g = P.task.friction, P.task.restitution, P.object.mass, P.model.gravity
    col = lambda v: v[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        Vpx, Vpy = col(qx) / TF, col(qy) / TF + 0.5 * g * TF
    Px, Py = m_o * (Vpx - col(VX)), m_o * (Vpy - col(VY))
    p_n, p_t = col(nx) * Px + col(ny) * Py, -col(ny) * Px + col(nx) * Py
    out = {k: [] for k in ("pose", "time", "root", "mode", "c", "flight_time", "v_bn", "theta1_dot", "theta2_dot", "excess")}
    for code, seq in ((2, "slide-stick"), (3, "slide-reverse")):
        u_n, u_t, sv = _slip_change_inverse(seq, p_n, p_t, *(col(k) for k in (Knn, Knt, Ktt)), mu, e)
        sv = np.broadcast_to(sv, p_n.shape)
        with np.errstate(invalid="ignore"):
            pi, fi, ri = np.nonzero(np.isfinite(u_n) & (u_n < 0) & (p_n > 0)[..., None])
        un, ut = u_n[pi, fi, ri], u_t[pi, fi, ri]
        if check:
            imp = frictional_impact(un, ut, Knn[pi], Knt[pi], Ktt[pi], mu, e)
            scale = np.hypot(p_n[pi, fi], p_t[pi, fi])
            same = (imp.mode == code) & (np.hypot(imp.p_n - p_n[pi, fi], imp.p_t - p_t[pi, fi]) <= 1e-9 * scale)
            pi, fi, ri, un, ut = pi[same], fi[same], ri[same], un[same], ut[same]
        v_bn, v_bt = v_on[pi] - un, v_ot[pi] - ut
        det = gn1[pi] * gt2[pi] - gn2[pi] * gt1[pi]
        th1d = (v_bn * gt2[pi] - gn2[pi] * v_bt) / det
        th2d = (gn1[pi] * v_bt - gt1[pi] * v_bn) / det
        index = {(sg, w): NLP_MODES.index(Mode(seq, sg, w)) for sg in (1, -1) for w in ("compression", "restitution")}
        lut = np.array([[index[(1, "compression")], index[(1, "restitution")]],
                        [index[(-1, "compression")], index[(-1, "restitution")]]])
        modes = lut[(sv[pi, fi] < 0).astype(int), (ri >= 2).astype(int)]
        for k, v in (("pose", pi), ("time", fi), ("root", ri), ("mode", modes), ("c", p_n[pi, fi] / m_o),
                     ("flight_time", TF[pi, fi]), ("v_bn", v_bn), ("theta1_dot", th1d), ("theta2_dot", th2d),
                     ("excess", np.maximum(np.abs(th1d) / P.arm.omega[0], np.abs(th2d) / P.arm.omega[1]))):
            out[k].append(v)
    return {k: np.concatenate(v) for k, v in out.items()}


def _evaluate_frictional(P, times, branches, velocities, removed, flight, contacts, ok):
    """:func:`evaluate` with Coulomb friction at the bat (bat_opt.model.friction; docs/model.md,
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
    m, bidx, cj, th1, th2, a = _poses(P, branches, removed, ti, T, cpx, cpy, cnx, cny)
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
            lo, hi = _half_lines(sv * beta, sv * alpha, sv * (alpha + at1[i] * p_n))
            fam.append((i, NLP_MODES.index(Mode("slide", sv)), r, cr[i], tfr[i], v_bn, lam1, lam2, lo, hi, False))

    # slide-stick or slide-reverse: a point of theta_dot per flight time, on a coarse geometric grid
    # over every flight time the object could take, then on a fine grid over the flight times
    # whose rates come within Omega (the feasible arc is short: a few percent of the range)
    speed = np.hypot(VX, VY) + np.abs(W) * np.hypot(prx, pry)
    bat = arm.omega[0] * (arm.l1 + arm.l2 + arm.lb) + arm.omega[1] * (arm.l2 + arm.lb)
    v_cap = speed + 2.0 * (1.0 + e) * (speed + bat)       # the fastest the object can leave
    t_lo, t_hi = np.hypot(qx, qy) / v_cap, 2.0 * v_cap / g
    frac = np.linspace(0.0, 1.0, FRICTION_COARSE_TIMES)
    ctx = (P, Knn, Knt, Ktt, v_on, v_ot, gn1, gn2, gt1, gt2, qx, qy, VX, VY, pnx, pny)
    coarse = t_lo[:, None] * (t_hi / t_lo)[:, None] ** frac
    pts = _slip_change_points(coarse, ctx, check=False)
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
    pts = _slip_change_points(fine, ctx)
    keep = pts["excess"] <= 1.0
    pts = {k: v[keep] for k, v in pts.items()}
    fam.append((pts["pose"], pts["mode"], pts["root"], pts["c"], pts["flight_time"], pts["v_bn"], pts["theta2_dot"],
                np.zeros(len(pts["pose"])), pts["theta1_dot"], pts["theta1_dot"], True))

    pose_has = np.zeros(len(th1), dtype=bool)
    for f in fam:
        pose_has[f[0]] = True
    _count(removed, "friction: no impact mode reaches the target", ~pose_has, pti, T)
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
        _count(removed, "(26), (31), Omega: no theta1_dot", ~np.isfinite(xd), sti, T)
    mi = m[i]
    return States(times=times, removed=removed, contacts=rx.shape[-1], ti=sti, branch=bidx[i], config=cj[i],
                  root=root, px=cpx[mi], py=cpy[mi], nx=cnx[mi], ny=cny[mi], rx=crx[mi], ry=cry[mi], s=cs[mi],
                  theta1=sth1, theta2=sth2, a=sa, c=c, flight_time=stf, v_bn=v_bn, lam1=lam1, lam2=lam2,
                  theta1_dot=xd, eta_a=ea, eta_b=eb, eta_c=ec, mode=mode)


def miss_numbers(problem: Problem, shape_params) -> list:
    """The numbers bat_opt.model.spread.miss_jacobian takes besides xi and s (its NUMBERS), for
    the contact parametrisation ``shape_params`` of the shape's nlp_choice."""
    P = problem
    return [shape_params[0], shape_params[1], P.object.mass, P.object.inertia, P.task.restitution, P.task.friction,
            P.model.gravity, *P.task.target]


def squared_miss(problem: Problem, t_hit, xi, s, shape_params, mode):
    """E[m^2] = J Sigma J^T [m^2] of hits at times t_hit [s] (N,) with uncertain states xi (N, 10)
    (object at the hit, then theta, theta_dot), NLP contact parameters s (N,), their
    shape_params (N, 2) and friction modes (N,) (-1: frictionless), under the problem's
    Uncertainty (the object's covariance carried to each hit time). Exact J
    (bat_opt.model.spread.miss_gradient); NaN where the linearisation is singular."""
    from bat_opt.model.spread import miss_gradient

    P = problem
    t_hit = np.atleast_1d(np.asarray(t_hit, dtype=float))
    if len(t_hit) == 0:
        return np.empty(0)
    numbers = np.array([miss_numbers(P, sp) for sp in shape_params], dtype=float)
    J = miss_gradient(type(P.object.shape), P.arm, P.model.impact, mode, xi, s, numbers)
    So = P.uncertainty.object_cov_at(t_hit)
    Sa = np.array(P.uncertainty.arm_cov)
    Jo, Ja = J[:, :6], J[:, 6:]
    return np.einsum("ni,nij,nj->n", Jo, So, Jo) + np.einsum("ni,ij,nj->n", Ja, Sa, Ja)


def state_squared_miss(problem: Problem, st: States, idx, theta1_dot=None) -> np.ndarray:
    """E[m^2] [m^2] of the states ``idx`` (integer indices, at their feasible theta1_dot, or at
    ``theta1_dot`` [rad/s] of the same length on each state's line (25)), see :func:`squared_miss`."""
    P = problem
    idx = np.atleast_1d(np.asarray(idx, dtype=int))
    if len(idx) == 0:
        return np.empty(0)
    t = st.times[st.ti[idx]]
    flight = np.column_stack([np.broadcast_to(np.asarray(v, dtype=float), t.shape) for v in P.flight.at(t)])
    th1d = st.theta1_dot[idx] if theta1_dot is None else np.asarray(theta1_dot, dtype=float)
    xi = np.column_stack([flight, st.theta1[idx], st.theta2[idx], th1d, st.lam1[idx] + st.lam2[idx] * th1d])
    shape = P.object.shape
    u, inv = np.unique(st.s[idx], return_inverse=True)
    choices = [shape.nlp_choice(float(v)) for v in u]
    s0 = np.array([c[2] for c in choices])[inv]
    params = [choices[k][0] for k in inv]
    return squared_miss(P, t, xi, s0, params, st.mode[idx])


#: theta1_dot samples across each state's feasible interval [eta_a, eta_b] (ends included) that
#: the robust selection scores besides the minimum-energy rate
ROBUST_RATES = 5


def robust_rates(problem: Problem, st: States, idx):
    """The robust selection over the feasible set of the states ``idx``: each state's
    minimum-energy theta1_dot and :data:`ROBUST_RATES` rates evenly across its feasible interval
    [eta_a, eta_b] (on its line (25), so every one satisfies the same constraints), scored by
    :func:`robust_score`. Returns (the best rate [rad/s], its energy [J], its score [J]) per state.

    Only states whose minimum energy is below the best score at the minimum-energy rates are
    scored at the other rates: E is least at the minimum-energy rate and w E[m^2] >= 0, so no
    other rate of the rest can win (their returned rate is the minimum-energy one)."""
    P = problem
    idx = np.atleast_1d(np.asarray(idx, dtype=int))
    rate = st.theta1_dot[idx].copy()
    E = state_energy(P, st, idx)
    score = robust_score(P, E, state_squared_miss(P, st, idx))
    if not len(idx):
        return rate, E, score
    some = np.nonzero((E < np.min(score)) & (st.eta_b[idx] > st.eta_a[idx]))[0]
    if len(some):
        frac = np.linspace(0.0, 1.0, ROBUST_RATES)
        sub = idx[some]
        rates = st.eta_a[sub, None] + (st.eta_b - st.eta_a)[sub, None] * frac
        rep_ = np.repeat(sub, ROBUST_RATES)
        flat = rates.ravel()
        Er = arm_model.energy(P.arm, st.theta1[rep_], st.theta2[rep_], flat, st.lam1[rep_] + st.lam2[rep_] * flat,
                              P.model.energy, P.model.gravity).reshape(rates.shape)
        sr = robust_score(P, Er, state_squared_miss(P, st, rep_, flat).reshape(rates.shape))
        j = np.argmin(sr, axis=1)
        k = np.arange(len(sub))
        better = sr[k, j] < score[some]   # ties keep the minimum-energy rate
        w = some[better]
        rate[w], E[w], score[w] = rates[k, j][better], Er[k, j][better], sr[k, j][better]
    return rate, E, score


def robust_score(problem: Problem, energy, squared):
    """The robust cost E + w E[m^2] [J] (docs/model.md, sec. 13) of energies [J] and expected
    squared misses [m^2]; a state whose miss cannot be linearised (NaN) scores +inf."""
    score = np.asarray(energy, dtype=float) + problem.uncertainty.weight * np.asarray(squared, dtype=float)
    return np.where(np.isnan(score), np.inf, score)


def plan_cost(problem: Problem, plan: Plan) -> float:
    """What the problem's selection minimises, for a plan: E [J] ("min-energy"), or
    E + w spread^2 [J] ("robust"); +inf for a robust plan without a spread."""
    if problem.planner.selection != "robust":
        return plan.energy
    return float(robust_score(problem, plan.energy, plan.spread ** 2))


def state_energy(problem: Problem, st: States, idx=slice(None)):
    """E of the states (at their feasible theta1_dot), optionally of a subset ``idx``."""
    th1d = st.theta1_dot[idx]
    th2d = st.lam1[idx] + st.lam2[idx] * th1d
    return arm_model.energy(problem.arm, st.theta1[idx], st.theta2[idx], th1d, th2d,
                            problem.model.energy, problem.model.gravity)


#: contact samples evaluated at once, at most (hit times x contacts per hit time): the candidate
#: arrays of one chunk then take some tens of MB, whatever the sampling and the scan length
MAX_CHUNK_CONTACTS = 100_000


def contacts_per_time(problem: Problem) -> int:
    """Contact samples the object's shape gives at one hit time (its sampling setting)."""
    shape, s = problem.object.shape, problem.planner
    return int(shape.contacts(np.zeros(1), s.samples, s.vertex_normals)[0].shape[-1])


def time_chunks(problem: Problem, times, most: int | None = None) -> list:
    """``times`` split into consecutive chunks of at most ``most`` hit times and at most
    :data:`MAX_CHUNK_CONTACTS` contact samples, so that :func:`evaluate`'s memory is bounded. The
    candidates do not depend on the chunking: each hit time is evaluated on its own."""
    times = np.atleast_1d(np.asarray(times, dtype=float))
    if len(times) <= 1:   # one hit time is one chunk (the fixed-time plans of the closed loop)
        return [times]
    step = max(1, MAX_CHUNK_CONTACTS // max(1, contacts_per_time(problem)))
    if most is not None:
        step = min(step, most)
    return [times[i:i + step] for i in range(0, len(times), step)]


def scan_times(problem: Problem):
    """Hit times of Algorithm 1: from the earliest the budget allows to the last in reach.

    Returns (times, reach interval or None).
    """
    P = problem
    window = P.reach_window()
    if window is None:
        return np.empty(0), None
    t_in, t_out = window
    dt = P.planner.time_step
    # a grid of whole time steps, so that hit times read as 0.385 rather than 0.3829...
    t0 = np.ceil(max(t_in, P.task.planning_latency + dt) / dt - 1e-9) * dt
    n = int(np.floor((t_out - t0) / dt + 1e-9)) + 1 if t_out >= t0 else 0
    return t0 + dt * np.arange(n), window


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
    fields.setdefault("selection", P.planner.selection)
    return Plan(Status.OK, planner, P.model.impact, P.model.energy, P.task.friction, t_hit=t_hit, theta=(th1, th2),
                theta_dot=(th1d, th2d), tau=float(tau), tau1=float(tau1), tau2=float(tau2), energy=float(energy),
                contact_point=(float(st.px[i]), float(st.py[i])), contact_normal=(float(st.nx[i]), float(st.ny[i])),
                v_bn=float(st.v_bn[i]), flight_time=float(st.flight_time[i]),
                eta=(float(st.eta_a[i]), float(st.eta_b[i])), **fields)
