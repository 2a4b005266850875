"""The paper's printed impact model (``[model] impact = "paper"``, Sec. III-C): the W after (24),
which treats the joints as decoupled and uses sigma_2-bar + sigma_b-bar (docs/model.md, secs. 3
and 5). It has no tangential terms: frictionless only."""

from __future__ import annotations

from bat_opt.model.arm import link_dirs
from bat_opt.model.backend import ops
from bat_opt.model.impact_models.base import ImpactModel, register_impact_model


def nWn(arm, theta1, theta2, a, nx, ny, object_part):
    """The printed n^T W n [1/kg] at theta1, theta2 [rad], contact at distance a [m] from J2 with
    unit normal (nx, ny): the object's own part ``object_part`` plus the decoupled joints' terms.
    numpy or CasADi."""
    o = ops(theta2)
    (c1, s1), (c12, s12) = link_dirs(theta1, theta2)
    n_l1p = -nx * s1 + ny * c1
    n_l2p = -nx * s12 + ny * c12
    sigma2_bar = arm.sigma2 + arm.m2 * arm.l1**2
    sigmab_bar = arm.sigmab + arm.mb * (arm.l1**2 + arm.db**2 + 2.0 * arm.l1 * arm.db * o.cos(theta2))
    return (object_part + arm.l1 / arm.sigma1 * n_l1p * (arm.l1 * n_l1p + a * n_l2p)
            + a * a / (sigma2_bar + sigmab_bar) * n_l2p * n_l2p)


PAPER = register_impact_model(ImpactModel(
    "paper", nWn, None,
    summary="the printed W of Sec. III-C (joints decoupled, sigma_2-bar + sigma_b-bar); frictionless only"))
