"""The inverse of the frictional impact (bat_opt.model.friction): which relative contact
velocity gives a wanted impulse, in the impact modes with a slip change (docs/model.md, sec. 12).

The discretised planner with friction (bat_opt.candidates.coulomb) reaches the target through
these: a point V^+ of the target's curve fixes the impulse P = m_o (V^+ - V^-), and the mode's
closed form, inverted, gives the relative contact velocity u^- at the contact, hence the joint
rates. Every root is checked by the forward map, :func:`bat_opt.model.friction.frictional_impact`.
"""

from __future__ import annotations

import numpy as np

from bat_opt.model.backend import quadratic_roots
from bat_opt.model.friction import NLP_MODES, Mode, frictional_impact


def slip_change_inverse(mode_seq, p_n, p_t, Knn, Knt, Ktt, mu, e):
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


def slip_change_states(TF, ctx, check: bool = True) -> dict:
    """The states of the slide-stick and slide-reverse modes at flight times TF (poses x F) [s]:
    the target's curve fixes V^+, hence the impulse, hence u^- (:func:`slip_change_inverse`,
    each root checked by the forward map bat_opt.model.friction.frictional_impact to 1e-9), and
    theta_dot = G^-1 (v_o - u^-) with G = [g_n; g_t]. ``ctx`` is ((mu, e, m_o [kg], g [m/s^2],
    Omega [rad/s]), K_nn, K_nt, K_tt [1/kg], v_on, v_ot [m/s], g_n and g_t (both joints), q = d - o_o
    [m], V^- [m/s], n), per pose. Returns flat arrays with the pose and time
    index of each state and its ``excess``, max(|theta_k_dot| / Omega_k). ``check=False`` skips
    the forward check (the coarse pass, which only brackets the arc within Omega)."""
    (mu, e, m_o, g, omega), Knn, Knt, Ktt, v_on, v_ot, gn1, gn2, gt1, gt2, qx, qy, VX, VY, nx, ny = ctx
    col = lambda v: v[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        Vpx, Vpy = col(qx) / TF, col(qy) / TF + 0.5 * g * TF
    Px, Py = m_o * (Vpx - col(VX)), m_o * (Vpy - col(VY))
    p_n, p_t = col(nx) * Px + col(ny) * Py, -col(ny) * Px + col(nx) * Py
    out = {k: [] for k in ("pose", "time", "root", "mode", "c", "flight_time", "v_bn", "theta1_dot", "theta2_dot", "excess")}
    for code, seq in ((2, "slide-stick"), (3, "slide-reverse")):
        u_n, u_t, sv = slip_change_inverse(seq, p_n, p_t, *(col(k) for k in (Knn, Knt, Ktt)), mu, e)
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
                     ("excess", np.maximum(np.abs(th1d) / omega[0], np.abs(th2d) / omega[1]))):
            out[k].append(v)
    return {k: np.concatenate(v) for k, v in out.items()}
