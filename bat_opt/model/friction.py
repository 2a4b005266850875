"""Planar impact with Coulomb friction and energetic restitution (docs/model.md, sec. 12).

The paper's impact (Sec. II) is frictionless; its Sec. VI names friction as the next step. Here
the impact between the object and the bat is integrated in the normal impulse p_n, as Stronge
does: with the velocity u = v_o - v_b of the object's contact point relative to the bat's, in the
frame (n, t) with n the unit normal from the bat into the object and t = n_perp = (-n_y, n_x),

    u(P) = u^- + K P,      K = [[K_nn, K_nt], [K_nt, K_tt]]  (symmetric positive definite),

where P = (p_n, p_t) is the impulse on the object (the bat receives -P) and K the inverse mass at
the contact: the object's (:func:`body_inverse_mass`) plus the bat's (a free bat's, or the arm's
J M^-1 J^T, :func:`arm_inverse_mass`). Coulomb's law with coefficient mu:

- **slide**: while u_t != 0, dp_t/dp_n = -mu s with s = sign(u_t);
- when u_t reaches 0 the contact **sticks** (dp_t/dp_n = -K_nt/K_tt, u_t stays 0) if the cone
  admits it, |K_nt| <= mu K_tt, and otherwise slides the other way (**reverse**,
  dp_t/dp_n = +mu s);
- compression ends when u_n = 0; restitution ends when the normal work of restitution is e^2 times
  minus the normal work of compression (Stronge's energetic coefficient, the paper's e).

Each phase is a straight line in impulse space and the slip can change at most once (after a
stick u_t stays 0, after a reversal |u_t| only grows), so the impact is one of :data:`MODES`, and in
each the impulse is closed-form (:func:`mode_impulse`): the mode fixes which of the straight
segments occur and where the compression ends, and its guards are inequalities. The numpy
:func:`frictional_impact` picks the mode from the state; the NLPs fix it per solve and impose its
guards. At mu = 0 every mode is the paper's (8): p_n = -(1 + e) u_n / K_nn, p_t = 0.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bat_opt.model.arm import Arm, contact_jacobian_n
from bat_opt.model.backend import cross, ops
from bat_opt.model.impact import contact_point_velocity
# the impact's cases, and the bat's inverse mass with its tangential terms (the rigid model's)
from bat_opt.model.impact_models.coulomb import MODES, NLP_MODES, Mode
from bat_opt.model.impact_models.rigid import arm_inverse_mass

__all__ = ["MODES", "NLP_MODES", "Mode", "Impact", "body_inverse_mass", "free_inverse_mass", "arm_inverse_mass",
           "arm_impact", "mode_impulse", "frictional_impact", "mode_of"]

class Impact(NamedTuple):
    """A frictional impact's impulse on the object in the (n, t) frame [N s], its mode (index
    into :data:`MODES`), the impulse where the slip stops or reverses (the total when it does
    not), the normal impulse at the end of compression and the slip direction."""

    p_n: np.ndarray
    p_t: np.ndarray
    mode: np.ndarray
    switch_n: np.ndarray
    switch_t: np.ndarray
    compression_n: np.ndarray
    s: np.ndarray               #: the initial slip direction +-1 the mode was taken with


def body_inverse_mass(nx, ny, m, sigma, rx, ry):
    """(K_nn, K_nt, K_tt) [1/kg] of one free rigid body of mass m [kg] and inertia sigma [kg m^2]
    at the contact offset r = (rx, ry) [m] from its centre of mass, in the frame of the unit normal
    (nx, ny) and t = n_perp: W = I/m + r_perp r_perp^T / sigma, so n^T W t = (r x n)(r x t)/sigma."""
    tx, ty = -ny, nx
    rn, rt = cross(rx, ry, nx, ny), cross(rx, ry, tx, ty)
    return 1.0 / m + rn * rn / sigma, rn * rt / sigma, 1.0 / m + rt * rt / sigma


def free_inverse_mass(nx, ny, m_o, sigma_o, r_ox, r_oy, m_b, sigma_b, r_bx, r_by):
    """(K_nn, K_nt, K_tt) [1/kg] of an object and a free bat (Sec. II): the sum of both bodies'
    :func:`body_inverse_mass` at their contact offsets r_o, r_b [m]; K_nn is the n^T W n of (4)."""
    o = body_inverse_mass(nx, ny, m_o, sigma_o, r_ox, r_oy)
    b = body_inverse_mass(nx, ny, m_b, sigma_b, r_bx, r_by)
    return o[0] + b[0], o[1] + b[1], o[2] + b[2]


def arm_impact(mode: "Mode", arm: Arm, theta1, theta2, theta1_dot, theta2_dot, a, nx, ny, rx, ry, vx, vy, w,
               m_o, sigma_o, mu, e):
    """The bat held by the arm at (theta [rad], theta_dot [rad/s]) hitting, at distance a [m] from
    J2 with unit normal n, the object moving at (vx, vy) [m/s] and spinning at w [rad/s] with
    contact offset r [m] (m_o [kg], sigma_o [kg m^2]), in impact ``mode``: the object's velocity
    (Vx+, Vy+) [m/s] after the impulse, the impulse (p_n, p_t) [N s], the mode's guards (>= 0
    inside it) and the normal batting velocity v_bn [m/s]. numpy or CasADi: the NLPs' task and the
    robust selection's miss both take it."""
    tx, ty = -ny, nx
    vox, voy = contact_point_velocity(vx, vy, w, rx, ry)
    g1, g2 = contact_jacobian_n(arm, theta1, theta2, a, nx, ny)
    t1, t2 = contact_jacobian_n(arm, theta1, theta2, a, tx, ty)
    v_bn, v_bt = g1 * theta1_dot + g2 * theta2_dot, t1 * theta1_dot + t2 * theta2_dot
    u_n, u_t = nx * vox + ny * voy - v_bn, tx * vox + ty * voy - v_bt
    K = [o + b for o, b in zip(body_inverse_mass(nx, ny, m_o, sigma_o, rx, ry),
                               arm_inverse_mass(arm, theta1, theta2, a, nx, ny))]
    p_n, p_t, guards, _ = mode_impulse(mode, u_n, u_t, *K, mu, e)
    return vx + (p_n * nx + p_t * tx) / m_o, vy + (p_n * ny + p_t * ty) / m_o, p_n, p_t, guards, v_bn


def _slopes(mode: Mode, K_nn, K_nt, K_tt, mu):
    """dp_t/dp_n, du_n/dp_n and du_t/dp_n of the first segment, and the slope and du_n/dp_n of the
    second (stick or reverse) of ``mode``."""
    r1 = -mu * mode.s
    r2 = -K_nt / K_tt if mode.sequence in ("stick", "slide-stick") else mu * mode.s
    return r1, K_nn + K_nt * r1, K_nt + K_tt * r1, r2, K_nn + K_nt * r2


def mode_impulse(mode: Mode, u_n, u_t, K_nn, K_nt, K_tt, mu, e):
    """The impulse (p_n, p_t) [N s] on the object of an impact in ``mode``, from the relative
    contact velocity (u_n, u_t) [m/s] (u_n < 0 approaching), K [1/kg], mu [-] and e [-], with the
    guards (expressions that are >= 0 exactly where the impact takes this mode) and the breakpoints
    (switch_n, switch_t, compression_n). numpy or CasADi.

    Within a segment of slope r, u_n grows by a_n = K_nn + K_nt r per unit p_n; the normal work
    is then a sum of trapezoids, and the end of restitution the root of a quadratic.
    """
    o = ops(u_n, u_t, K_nn, K_nt, K_tt, mu, e)
    s = mode.s
    r1, a1, at1, r2, a2 = _slopes(mode, K_nn, K_nt, K_tt, mu)
    if mode.sequence == "slide":
        p_n = -(1.0 + e) * u_n / a1
        guards = [-u_n, a1, s * u_t, s * (u_t + at1 * p_n)]
        return p_n, r1 * p_n, guards, (p_n, r1 * p_n, -u_n / a1)
    if mode.sequence == "stick":
        p_n = -(1.0 + e) * u_n / a2
        return p_n, r2 * p_n, [-u_n, mu * K_tt - o.fabs(K_nt), -o.fabs(u_t)], (p_n, r2 * p_n, -u_n / a2)
    ps = -u_t / at1                  # slip stops at p_n = ps
    u1 = u_n + a1 * ps               # u_n there
    admits = [mu * K_tt - K_nt, mu * K_tt + K_nt] if mode.sequence == "slide-stick" else [-s * K_nt - mu * K_tt]
    if mode.switch == "compression":
        # compression ends on the second segment, at p_c = ps - u1 / a2
        p_c = ps - u1 / a2
        work_c = -0.5 * ps * (u_n + u1) + 0.5 * u1 * u1 / a2       # minus the work of compression
        p_n = p_c + e * o.sqrt(2.0 * o.fmax(work_c, 0.0) / a2)
        guards = [-u_n, s * u_t, -s * at1, -u1]
    else:
        # compression ends on the first segment, at p_c = -u_n / a1; the slip changes during
        # restitution, after the work a1 (ps - p_c)^2 / 2 = u1^2 / (2 a1) of it
        p_c = -u_n / a1
        rest = e * e * u_n * u_n / (2.0 * a1) - u1 * u1 / (2.0 * a1)     # restitution left at ps
        root = o.sqrt(u1 * u1 + 2.0 * a2 * o.fmax(rest, 0.0))
        # the root of u1 x + a2 x^2 / 2 = rest without cancellation (u1 > 0 inside the mode; the
        # other form keeps a solver's trial points outside it finite)
        x = o.where(u1 > 0, 2.0 * rest / o.where(u1 > 0, u1 + root, 1.0), (root - u1) / a2)
        p_n = ps + x
        guards = [-u_n, a1, s * u_t, -s * at1, u1, rest]
    guards = guards + admits
    p_t = r1 * ps + r2 * (p_n - ps)
    return p_n, p_t, guards, (ps, r1 * ps, p_c)


def frictional_impact(u_n, u_t, K_nn, K_nt, K_tt, mu, e) -> Impact:
    """The frictional impact of relative contact velocity (u_n, u_t) [m/s] (u_n < 0), inverse mass
    K [1/kg], friction mu [-] and energetic restitution e [-]; numpy, vectorised. The mode is chosen
    from the state (where the slip would stop against where the impact ends), then its impulse is
    :func:`mode_impulse`'s."""
    u_n, u_t, K_nn, K_nt, K_tt, mu, e = np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (u_n, u_t, K_nn, K_nt, K_tt, mu, e)))
    admits = np.abs(K_nt) <= mu * K_tt
    # the slip direction; from rest (u_t = 0) a contact the cone does not hold slides along K_nt
    s = np.where(u_t > 0, 1, np.where(u_t < 0, -1, np.where(K_nt >= 0, 1, -1)))
    at1 = K_nt - mu * s * K_tt
    a1 = K_nn - mu * s * K_nt
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        stops = (s * at1 < 0) & (u_t != 0)
        ps = np.where(stops, -u_t / at1, np.inf)
        p_slide = -(1.0 + e) * u_n / a1
        u1 = u_n + a1 * ps
    slides = ~stops | ((a1 > 0) & (p_slide <= ps))
    in_compression = u1 <= 0
    rest = (u_t == 0) & admits
    seq = np.where(rest, 1, np.where(slides, 0, np.where(admits, 2, 3)))
    out = [np.full(u_n.shape, np.nan) for _ in range(5)]
    for sv in (1, -1):
        for code, name in enumerate(MODES):
            for switch in ((None,) if code < 2 else ("compression", "restitution")):
                sel = (seq == code) & (s == sv)
                if code >= 2:
                    sel &= in_compression if switch == "compression" else ~in_compression
                if not sel.any():
                    continue
                args = (a[sel] for a in (u_n, u_t, K_nn, K_nt, K_tt, mu, e))
                with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
                    p_n, p_t, _, (sw_n, sw_t, p_c) = mode_impulse(Mode(name, sv, switch), *args)
                if code < 2:       # no slip change: the breakpoint is the end
                    sw_n, sw_t = p_n, p_t
                for arr, val in zip(out, (p_n, p_t, sw_n, sw_t, p_c)):
                    arr[sel] = val
    p_n, p_t, sw_n, sw_t, p_c = out
    return Impact(p_n, p_t, seq, sw_n, sw_t, p_c, s)


def mode_of(impact: Impact) -> Mode:
    """The :class:`Mode` (sequence, slip direction, switch phase) of one scalar impact."""
    code, s = int(impact.mode), int(impact.s)
    if code < 2:
        return Mode(MODES[code], s)
    switch = "compression" if float(impact.switch_n) <= float(impact.compression_n) else "restitution"
    return Mode(MODES[code], s, switch)
