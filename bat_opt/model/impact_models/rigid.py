"""The exact rigid impact model (``[model] impact = "rigid"``, the default): the bat's inverse
mass at the contact is J M^-1 J^T, with J the bat point's Jacobian and M the rigid two-link mass
matrix (docs/model.md, sec. 5). It has the tangential terms, so friction can use it."""

from __future__ import annotations

from bat_opt.model.arm import contact_jacobian_n, mass_matrix
from bat_opt.model.impact_models.base import ImpactModel, register_impact_model


def arm_inverse_mass(arm, theta1, theta2, a, nx, ny):
    """(K_nn, K_nt, K_tt) [1/kg] of the bat held by the arm at theta1, theta2 [rad] at distance
    a [m] from J2: J M^-1 J^T in the frame of the unit normal (nx, ny) and t = n_perp, with J the
    bat point's Jacobian and M the rigid mass matrix. numpy or CasADi."""
    gn1, gn2 = contact_jacobian_n(arm, theta1, theta2, a, nx, ny)
    gt1, gt2 = contact_jacobian_n(arm, theta1, theta2, a, -ny, nx)
    M11, M12, M22 = mass_matrix(arm, theta2, "rigid")
    det = M11 * M22 - M12 * M12
    quad = lambda x1, x2, y1, y2: (M22 * x1 * y1 - M12 * (x1 * y2 + x2 * y1) + M11 * x2 * y2) / det
    return quad(gn1, gn2, gn1, gn2), quad(gn1, gn2, gt1, gt2), quad(gt1, gt2, gt1, gt2)


def nWn(arm, theta1, theta2, a, nx, ny, object_part):
    """n^T W n [1/kg]: the object's own part ``object_part`` plus n^T J M^-1 J^T n, the K_nn of
    :func:`arm_inverse_mass` without its tangential terms."""
    g1, g2 = contact_jacobian_n(arm, theta1, theta2, a, nx, ny)
    M11, M12, M22 = mass_matrix(arm, theta2, "rigid")
    det = M11 * M22 - M12 * M12
    return object_part + (M22 * g1 * g1 - 2.0 * M12 * g1 * g2 + M11 * g2 * g2) / det


RIGID = register_impact_model(ImpactModel(
    "rigid", nWn, arm_inverse_mass,
    summary="exact: W = I/m_o + r_perp r_perp^T / sigma_o + J M^-1 J^T"))
