"""Frictionless impact with energetic restitution (Sec. II, eqs. (1)-(14)) and its arm form
(Sec. III-C, the W after (24)).

The impulse is I n with magnitude (8), I_r = -(1 + e) v_n^- / (n^T W n), where v_n^- is the
normal component of the contact velocity v = v_o - v_b. The object's post-impact velocity (10)
is linear in the normal batting velocity v_bn^-, and the task equation (12) that sends the
object's centre through the target d is then a quadratic in it, solved by :func:`task_roots`.
"""

from __future__ import annotations

import numpy as np

from bat_opt.model.backend import cross, perp, quadratic_roots
from bat_opt.model.arm import Arm
from bat_opt.model.constants import GRAVITY
from bat_opt.model.impact_models import IMPACT_MODELS, impact_model

__all__ = ["IMPACT_MODELS", "nWn_free", "nWn_arm", "impulse", "object_after", "contact_point_velocity",
           "impact_gain", "task_coefficients", "task_roots"]


def nWn_free(nx, ny, m_o, sigma_o, r_ox, r_oy, m_b, sigma_b, r_bx, r_by):
    """n^T W n [1/kg] for a free bat, W of (4): unit normal (nx, ny), object mass m_o [kg] and
    inertia sigma_o [kg m^2] with contact offset r_o [m], the bat's m_b, sigma_b and r_b alike."""
    return (m_o + m_b) / (m_o * m_b) + cross(r_ox, r_oy, nx, ny) ** 2 / sigma_o + cross(r_bx, r_by, nx, ny) ** 2 / sigma_b


def nWn_arm(arm: Arm, theta1, theta2, a, nx, ny, m_o, sigma_o, r_ox, r_oy, model: str = "rigid"):
    """n^T W n [1/kg] with the bat held by the arm at theta1, theta2 [rad], touching at distance
    a [m] from J2 with unit normal (nx, ny), for the object's m_o [kg], sigma_o [kg m^2] and
    contact offset r_o = (r_ox, r_oy) [m] (Sec. III-C), in the registered impact model ``model``
    (bat_opt.model.impact_models: ``rigid``, W = I/m_o + r_o_perp r_o_perp^T / sigma_o + J M^-1 J^T
    exactly; ``paper``, the printed W, which treats the joints as decoupled and uses sigma_2-bar +
    sigma_b-bar, docs/model.md, secs. 3 and 5). An unknown model is an InvalidArgument.
    """
    obj = 1.0 / m_o + cross(r_ox, r_oy, nx, ny) ** 2 / sigma_o
    return impact_model(model).nWn(arm, theta1, theta2, a, nx, ny, obj)


def impulse(v_n, nWn, e):
    """Total impulse magnitude (8) [N s]: I_r = -(1 + e) v_n^- / n^T W n, from the normal contact
    velocity v_n^- [m/s] (< 0 when approaching), n^T W n [1/kg] and the restitution e [-]."""
    return -(1.0 + e) * v_n / nWn


def object_after(Vx, Vy, omega, r_ox, r_oy, nx, ny, I, m_o, sigma_o):
    """(Vx+, Vy+ [m/s], omega+ [rad/s]) after an impulse I n (I [N s], unit normal (nx, ny)) at
    offset r_o [m] from the centre of mass, from (Vx, Vy) [m/s], omega [rad/s], m_o [kg] and
    sigma_o [kg m^2], (1)."""
    return Vx + I * nx / m_o, Vy + I * ny / m_o, omega + cross(r_ox, r_oy, nx, ny) * I / sigma_o


def contact_point_velocity(Vx, Vy, omega, r_x, r_y):
    """Velocity v = V + omega r_perp [m/s] of the body point at offset r [m] from the centre of a
    body moving at V [m/s] and spinning at omega [rad/s], (2)."""
    px, py = perp(r_x, r_y)
    return Vx + omega * px, Vy + omega * py


def impact_gain(nWn, e, m_o):
    """k [-] in V_o^+ = V_o^- + k (v_bn^- - v_on^-) n, from (10): k = (1 + e) / (m_o n^T W n),
    for n^T W n [1/kg], e [-] and m_o [kg]."""
    return (1.0 + e) / (m_o * nWn)


def task_coefficients(qx, qy, nx, ny, Vx, Vy, g: float = GRAVITY):
    """(A, B, C) of (12) as a quadratic in c = k (v_bn^- - v_on^-) [m/s], with V^+ = V^- + c n,
    for q = d - o_o [m], the unit normal n, the pre-impact velocity V [m/s] and g [m/s^2].

    q_y V_x^2 - V_x V_y q_x + g q_x^2 / 2 = 0 expands to A c^2 + B c + C = 0 with
    A = n_x (n x q), B = n_x (V x q) + V_x (n x q), C = V_x (V x q) + g q_x^2 / 2.
    Its discriminant B^2 - 4 A C is condition (13). (The printed (13) has (q x n) in the second
    term, which flips its sign; the expansion above is checked by re-simulation.)
    """
    nq = cross(nx, ny, qx, qy)
    Vq = cross(Vx, Vy, qx, qy)
    return nx * nq, nx * Vq + Vx * nq, Vx * Vq + 0.5 * g * qx * qx


def task_roots(qx, qy, nx, ny, Vx, Vy, g: float = GRAVITY):
    """Roots c of (12) with their flight times, numpy, vectorised; shape (..., 2).

    Returns (c [m/s], flight_time [s], disc_ok): c is NaN where (13) fails; a root is usable when c > 0
    (condition (14), since k > 0) and its flight time q_x / V_x^+ is positive.
    """
    A, B, C = task_coefficients(qx, qy, nx, ny, Vx, Vy, g)
    c = quadratic_roots(A, B, C)
    disc_ok = ~np.all(np.isnan(c), axis=-1)
    Vx_after = np.asarray(Vx)[..., None] + c * np.asarray(nx)[..., None]
    with np.errstate(divide="ignore", invalid="ignore"):
        tf = np.asarray(qx)[..., None] / Vx_after
    return c, tf, disc_ok
