"""The two-link arm with its bat: kinematics, inverse kinematics and energy.

Sec. III-A (eqs. (15)-(21)), III-C (the bat contact point and its velocity, (24)) and III-E
(energy). Angles are the planar joint angles (theta1 of WAM joint 2, theta2 of WAM joint 4);
the swing constraints of Sec. III-D use displacements from the start pose (bat_opt.model.swing).

theta1 is link 1's angle from the x axis, theta2 link 2's angle relative to link 1 (so l2_hat is
at theta1 + theta2), as in (15).

Every function takes components (see bat_opt.model.backend) and so runs on numpy batches and on
CasADi symbols alike.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bat_opt.registry import Registry
from bat_opt.schema import key
from bat_opt.model.backend import dot, ops, wrap_into
from bat_opt.model.constants import GRAVITY, MAX_INERTIA, MAX_JERK, MAX_JOINT_ACCELERATION, MAX_JOINT_ANGLE, \
    MAX_JOINT_RATE, MAX_MASS, MAX_SIZE, MAX_TORQUE

#: the branches of Theta_2 an arm can swing in ("auto": the one that holds the initial pose)
BRANCHES = ("auto", "standard", "mirrored")


def _positive(unit: str, limit: float):
    """The declaration of a positive [arm] quantity in ``unit``, at most ``limit``."""
    return lambda default, help_: key(default, kind="float", help=help_, unit=unit, lo=0.0, lo_open=True, limit=limit)


_length, _mass, _inertia = _positive("m", MAX_SIZE), _positive("kg", MAX_MASS), _positive("kg m^2", MAX_INERTIA)


@dataclass(frozen=True)
class Arm:
    """Physical parameters of the arm, link 2 and the bat (defaults: Table I).

    Lengths in m, masses in kg, inertias in kg m^2 *about the joint* J_k (docs/model.md, sec. 3:
    Table I's sigma_2 and sigma_b are about J2), ranges in rad, rad/s, rad/s^2. Each field is
    a key of the problem file's ``[arm]`` table (bat_opt.schema: its unit, bounds and help).
    """

    l1: float = _length(0.55, "J1 to J2 (link 1)")
    l2: float = _length(0.35, "J2 to the bat's near end")
    lb: float = _length(0.265, "bat length; the bat spans (l2, l2 + lb] along link 2, (18)")
    d1: float = _length(0.3426, "J1 to link 1's centre of mass")
    d2: float = _length(0.1446, "J2 to link 2's centre of mass")
    db: float = _length(0.4423, "J2 to the bat's centre of mass")
    m1: float = _mass(5.6772, "link 1")
    m2: float = _mass(1.0651, "link 2")
    mb: float = _mass(0.3433, "the bat")
    sigma1: float = _inertia(0.2929, "link 1 about J1")
    sigma2: float = _inertia(0.0412, "link 2 about J2")
    sigmab: float = _inertia(0.0704, "the bat about J2")
    theta1_range: tuple[float, float] = key((-0.429, 3.571), kind="range", help="Theta_1", unit="rad",
                                            limit=MAX_JOINT_ANGLE)
    theta2_range: tuple[float, float] = key((-0.9, 3.1), kind="range", help="Theta_2, standard branch", unit="rad",
                                            limit=MAX_JOINT_ANGLE)
    #: "standard" uses theta2_range; "mirrored" its negation [-3.1, 0.9] (WAM joint 3 turned
    #: by pi); "auto" the branch that contains the initial pose (standard if both do).
    theta2_branch: str = key("auto", kind="str", choices=BRANCHES,
                             help="\"standard\" | \"mirrored\" (its negation: WAM joint 3 at pi) | \"auto\": the "
                                  "initial pose's (standard first)")
    omega: tuple[float, float] = key((0.85, 5.0), kind="vec2", help="|theta_k_dot| limits Omega", unit="rad/s",
                                     lo=0.0, lo_open=True, limit=MAX_JOINT_RATE)
    phi: tuple[float, float] = key((8.0, 60.0), kind="vec2", help="|theta_k_ddot| limits Phi (delta_k)",
                                   unit="rad/s^2", lo=0.0, lo_open=True, limit=MAX_JOINT_ACCELERATION)
    #: |theta_k_dddot| limits for jerk-limited commands [rad/s^3]: Phi reached in 10 ms, five
    #: cycles of the WAM's 500 Hz loop (the paper's profile has unbounded jerk; no WAM jerk
    #: limit is published)
    jerk: tuple[float, float] = key((800.0, 6000.0), kind="vec2", help="|theta_k_dddot| limits of the commands",
                                    unit="rad/s^3", lo=0.0, lo_open=True, limit=MAX_JERK)
    #: joint torque limits of WAM joints 2 and 4 [N m]: the efforts of a public WAM URDF
    #: (60, 60, 45, 30 for J1..J4); motor-spec continuous torques are about 84 and 27
    torque: tuple[float, float] = key((60.0, 30.0), kind="vec2", help="joint torque limits of WAM joints 2 and 4",
                                      unit="N m", lo=0.0, lo_open=True, limit=MAX_TORQUE)

    def theta2_limits(self, branch: str) -> tuple[float, float]:
        """Theta_2 as (lo, hi) [rad] for ``branch``: theta2_range for "standard", its negation
        (-hi, -lo) for "mirrored"."""
        lo, hi = self.theta2_range
        return (lo, hi) if branch == "standard" else (-hi, -lo)

    def branch_for(self, theta2: float) -> str | None:
        """The Theta_2 branch ("standard" or "mirrored") for a pose with theta2 [rad].

        The branch named by theta2_branch unless that is "auto"; then the first branch whose
        range contains theta2 (standard first), or None if neither does.
        """
        if self.theta2_branch != "auto":
            return self.theta2_branch
        for b in ("standard", "mirrored"):
            lo, hi = self.theta2_limits(b)
            if lo <= theta2 <= hi:
                return b
        return None

    @property
    def reach(self) -> float:
        """Largest distance from J1 to a point on the bat [m]."""
        return self.l1 + self.l2 + self.lb

    # lumped link 2 + bat about J2 (one rigid body during the swing and the impact)
    @property
    def _m2b(self):
        return self.m2 + self.mb

    @property
    def _h2b(self):
        """First moment of link 2 + bat about J2 along l2_hat [kg m]."""
        return self.m2 * self.d2 + self.mb * self.db

    @property
    def _s2b(self):
        return self.sigma2 + self.sigmab


# --- forward kinematics, (15) ----------------------------------------------------------------

def link_dirs(theta1, theta2):
    """Unit vectors l1_hat, l2_hat of (15) for joint angles theta1, theta2 [rad], as
    ((l1x, l1y), (l2x, l2y)); l2_hat is at the absolute angle theta1 + theta2."""
    o = ops(theta1, theta2)
    t12 = theta1 + theta2
    return (o.cos(theta1), o.sin(theta1)), (o.cos(t12), o.sin(t12))


def bat_point(arm: Arm, theta1, theta2, a):
    """The point (x, y) [m] at distance a [m] from J2 along link 2, l1 l1_hat + a l2_hat, for
    joint angles theta1, theta2 [rad] (J1 at the origin)."""
    (c1, s1), (c12, s12) = link_dirs(theta1, theta2)
    return arm.l1 * c1 + a * c12, arm.l1 * s1 + a * s12


def contact_jacobian_n(arm: Arm, theta1, theta2, a, nx, ny):
    """g = J^T n, with J the Jacobian of the bat point at distance a [m] from J2 (24).

    Takes the joint angles theta1, theta2 [rad] and the unit contact normal (nx, ny); returns
    (g1, g2) [m] (per rad), so that v_bn = n^T v_b = g1 theta1_dot + g2 theta2_dot [m/s]:
    g1 = l1 n^T l1_perp + a n^T l2_perp, g2 = a n^T l2_perp.
    """
    (c1, s1), (c12, s12) = link_dirs(theta1, theta2)
    # l_perp = (-l_y, l_x)
    n_l1p = -nx * s1 + ny * c1
    n_l2p = -nx * s12 + ny * c12
    return arm.l1 * n_l1p + a * n_l2p, a * n_l2p


# --- inverse kinematics, (16)-(21) -----------------------------------------------------------

def ik_residuals(arm: Arm, theta1, theta2, px, py, nx, ny):
    """Residuals of (16) and (17) and the bat distance a of (18) for a pose and a contact.

    Takes the pose theta1, theta2 [rad], the contact point p = (px, py) [m] and the unit normal
    (nx, ny). Returns (n^T l2_hat [-], n^T (p - l1 l1_hat) [m], a [m]); a pose touches the
    contact iff the first two vanish and l2 < a <= l2 + lb.
    """
    (c1, s1), (c12, s12) = link_dirs(theta1, theta2)
    rx, ry = px - arm.l1 * c1, py - arm.l1 * s1
    return dot(nx, ny, c12, s12), dot(nx, ny, rx, ry), dot(c12, s12, rx, ry)


#: why a configuration of :func:`ik_configurations` does not exist (0: it does), in the order
#: the conditions are applied
IK_FAILURES = {1: "reach", 2: "theta1_range", 3: "bat_length", 4: "theta2_range"}


def ik_configurations(arm: Arm, px, py, nx, ny, theta2_lo, theta2_hi):
    """Both arm configurations (20) touching contact p with normal n, on components (numpy,
    elementwise, or CasADi): for the signs +1 and -1 of (20), (theta1 [rad], theta2 [rad], a [m],
    code), NaN where the configuration does not exist and ``code`` the first condition it fails
    (:data:`IK_FAILURES`; 0 where it exists). Arguments as in :func:`inverse_kinematics`."""
    o = ops(px, py, nx, ny, theta2_lo, theta2_hi, arm.l1)
    alpha = o.atan2(ny, nx)
    cosb = (nx * px + ny * py) / arm.l1
    reach_ok = o.fabs(cosb) <= 1.0
    beta = o.acos(o.fmin(o.fmax(cosb, -1.0), 1.0))
    out = []
    for sign in (1.0, -1.0):
        theta1 = wrap_into(alpha + sign * beta, *arm.theta1_range)
        theta1_ok = o.land(reach_ok, o.lnot(o.isnan(theta1)))
        t1 = o.where(theta1_ok, theta1, 0.0)
        # (18): l2_hat points from J2 to p, and a = |p - J2| (p - J2 is perpendicular to n by (17))
        rx, ry = px - arm.l1 * o.cos(t1), py - arm.l1 * o.sin(t1)
        a = o.hypot(rx, ry)
        bat_ok = o.land(theta1_ok, o.land(a > arm.l2, a <= arm.l2 + arm.lb))
        # (21), written as the polar angle of l2_hat relative to l1_hat
        theta2 = wrap_into(o.atan2(ry, rx) - t1, theta2_lo, theta2_hi)
        ok = o.land(bat_ok, o.lnot(o.isnan(theta2)))
        code = o.where(reach_ok, o.where(theta1_ok, o.where(bat_ok, o.where(ok, 0.0, 4.0), 3.0), 2.0), 1.0)
        out.append((o.where(ok, t1, o.nan), o.where(ok, theta2, o.nan), o.where(ok, a, o.nan), code))
    return tuple(out)


def inverse_kinematics(arm: Arm, px, py, nx, ny, theta2_lo, theta2_hi):
    """Both arm configurations (20) touching contact p with normal n (numpy, vectorised).

    Takes the contact point (px, py) [m] and unit normal (nx, ny), arrays of one shape (...),
    and the Theta_2 range [theta2_lo, theta2_hi] [rad] of the branch. Returns theta1, theta2
    [rad] and a [m], each of shape (..., 2) for the two signs of (20), with NaN where a
    configuration violates (19), leaves Theta_1 or [theta2_lo, theta2_hi], or misses the bat
    (18). Also returns a dict of boolean masks (..., 2) saying which condition failed first
    ("reach", "theta1_range", "bat_length", "theta2_range"); :func:`ik_configurations` on
    components.
    """
    px, py, nx, ny = (np.asarray(v, dtype=float) for v in (px, py, nx, ny))
    configs = ik_configurations(arm, px, py, nx, ny, theta2_lo, theta2_hi)
    theta1, theta2, a, code = (np.stack([c[k] for c in configs], axis=-1) for k in range(4))
    return theta1, theta2, a, ik_masks(code)


def ik_masks(code) -> dict:
    """The masks of :func:`inverse_kinematics` from the codes of :func:`ik_configurations`."""
    return {name: code == k for k, name in IK_FAILURES.items()}


# --- energy, Sec. III-E ----------------------------------------------------------------------

def _shared_terms(arm: Arm, theta2):
    """(base, K) of both mass matrices: base = sigma_1 + (m_2 + m_b) l_1^2 + 2 K with
    K = (m_2 d_2 + m_b d_b) l_1 cos theta2."""
    o = ops(theta2)
    K = arm._h2b * arm.l1 * o.cos(theta2)
    return arm.sigma1 + arm._m2b * arm.l1**2 + 2.0 * K, K


def _rigid_mass_matrix(arm: Arm, theta2):
    """The exact two-link matrix with link 2 and the bat lumped about J2."""
    base, K = _shared_terms(arm, theta2)
    return base + arm._s2b, arm._s2b + K, arm._s2b + 0.0 * K


def _paper_mass_matrix(arm: Arm, theta2):
    """The matrix of the printed T_1 + T_2 + T_b, whose link-2 and bat terms use theta2_dot^2
    where the absolute rate (theta1_dot + theta2_dot)^2 belongs (docs/model.md, sec. 4)."""
    base, K = _shared_terms(arm, theta2)
    return base, K, arm._s2b + 0.0 * K


#: the energy models (the problem's ``[model] energy``): name -> (arm, theta2) -> (M11, M12, M22)
#: [kg m^2], numpy or CasADi; a new one is a function and :func:`register_energy_model`
ENERGY_MODELS: Registry = Registry("energy model")


def register_energy_model(name: str, mass_matrix_fn) -> None:
    """Make the joint-space mass matrix ``mass_matrix_fn`` (arm, theta2) -> (M11, M12, M22)
    available as the energy model ``name`` (``[model] energy``, ``--energy``)."""
    ENERGY_MODELS.register(name, mass_matrix_fn)


register_energy_model("rigid", _rigid_mass_matrix)
register_energy_model("paper", _paper_mass_matrix)


def mass_matrix(arm: Arm, theta2, model: str = "rigid"):
    """Joint-space mass matrix (M11, M12, M22) [kg m^2] at theta2 [rad], so that
    T = 1/2 qdot^T M qdot with qdot = (theta1_dot, theta2_dot), of the registered energy model
    ``model`` (:data:`ENERGY_MODELS`).

    ``rigid``: the exact two-link matrix with link 2 and the bat lumped about J2.
    ``paper``: the matrix of the printed T_1 + T_2 + T_b, whose link-2 and bat terms use
    theta2_dot^2 where the absolute rate (theta1_dot + theta2_dot)^2 belongs (docs/model.md, sec. 4).
    An unknown model is an InvalidArgument naming the known ones.
    """
    return ENERGY_MODELS.lookup(model)(arm, theta2)


def potential_energy(arm: Arm, theta1, theta2, g: float = GRAVITY):
    """Potential energy U_1 + U_2 + U_b [J] at theta1, theta2 [rad] under gravity g [m/s^2],
    zero at the height of J1 (paper footnote 5)."""
    o = ops(theta1, theta2)
    return g * ((arm.m1 * arm.d1 + arm._m2b * arm.l1) * o.sin(theta1) + arm._h2b * o.sin(theta1 + theta2))


def kinetic_energy(arm: Arm, theta2, theta1_dot, theta2_dot, model: str = "rigid"):
    """Kinetic energy T = 1/2 qdot^T M(theta2) qdot of the arm and bat [J] (Sec. III-E).

    Parameters
    ----------
    arm : Arm
    theta2 : float or array or CasADi symbol
        Elbow angle [rad] (M depends on it only).
    theta1_dot, theta2_dot : float or array or CasADi symbol
        Joint rates [rad/s].
    model : str
        ``"rigid"`` or ``"paper"``: which :func:`mass_matrix`.

    Returns
    -------
    T : same type as the inputs
        [J].
    """
    M11, M12, M22 = mass_matrix(arm, theta2, model)
    return 0.5 * (M11 * theta1_dot**2 + 2.0 * M12 * theta1_dot * theta2_dot + M22 * theta2_dot**2)


def energy(arm: Arm, theta1, theta2, theta1_dot, theta2_dot, model: str = "rigid", g: float = GRAVITY):
    """Total mechanical energy E = T + U of the arm and bat (Sec. III-E) [J], for the joint
    angles theta1, theta2 [rad] and rates theta1_dot, theta2_dot [rad/s]; ``model`` selects the
    kinetic energy (:func:`mass_matrix`), g [m/s^2] the potential one."""
    return kinetic_energy(arm, theta2, theta1_dot, theta2_dot, model) + potential_energy(arm, theta1, theta2, g)


def eta_c(arm: Arm, theta2, lam1, lam2, model: str = "rigid"):
    """Minimiser eta_c [rad/s] of E over theta1_dot along theta2_dot = lam1 + lam2 theta1_dot
    (Sec. III-E), at elbow angle theta2 [rad], with lam1 [rad/s] and lam2 [-] of
    :func:`bat_opt.model.swing.lambdas`.

    With qdot = u theta1_dot + w, u = (1, lam2), w = (0, lam1), E is a convex quadratic in
    theta1_dot with minimiser -u^T M w / u^T M u. For ``paper`` this is the exact minimiser of the
    printed energy; the printed eta_c formula substitutes sigma_b-bar for sigma_b, which the
    printed T_b does not (docs/model.md, sec. 4).
    """
    M11, M12, M22 = mass_matrix(arm, theta2, model)
    uMw = (M12 + lam2 * M22) * lam1
    uMu = M11 + 2.0 * lam2 * M12 + lam2**2 * M22
    return -uMw / uMu


# --- dynamics (the same rigid model as the impact and the energy) ----------------------------

def inverse_dynamics(arm: Arm, theta1, theta2, theta1_dot, theta2_dot, theta1_ddot, theta2_ddot,
                     g: float = GRAVITY):
    """Joint torques (tau_1, tau_2) = M(q) qddot + C(q, qdot) qdot + G(q) of the rigid two-link
    model (link 2 and the bat one body about J2, gravity along -y in the arm's plane) [N m],
    for angles [rad], rates [rad/s] and accelerations [rad/s^2] of both joints and g [m/s^2].

    M is :func:`mass_matrix` ("rigid"); C and G follow from the same T and U by Lagrange's
    equations: with K = (m2 d2 + mb db) l1, C qdot = (-K sin theta2 (2 theta1_dot theta2_dot +
    theta2_dot^2), K sin theta2 theta1_dot^2) and G = dU/dq.
    """
    o = ops(theta1, theta2)
    M11, M12, M22 = mass_matrix(arm, theta2, "rigid")
    K = arm._h2b * arm.l1 * o.sin(theta2)
    c1, c12 = o.cos(theta1), o.cos(theta1 + theta2)
    G1 = g * ((arm.m1 * arm.d1 + arm._m2b * arm.l1) * c1 + arm._h2b * c12)
    G2 = g * arm._h2b * c12
    tau1 = M11 * theta1_ddot + M12 * theta2_ddot - K * (2.0 * theta1_dot * theta2_dot + theta2_dot**2) + G1
    tau2 = M12 * theta1_ddot + M22 * theta2_ddot + K * theta1_dot**2 + G2
    return tau1, tau2


def point_velocity(arm: Arm, theta1, theta2, theta1_dot, theta2_dot, a):
    """Velocity (vx, vy) [m/s] of the point at distance a [m] from J2 along link 2 (a = 0: the
    elbow J2; a = l2 + lb: the bat's tip), (24), for angles [rad] and rates [rad/s]."""
    (c1, s1), (c12, s12) = link_dirs(theta1, theta2)
    w12 = theta1_dot + theta2_dot
    return -arm.l1 * s1 * theta1_dot - a * s12 * w12, arm.l1 * c1 * theta1_dot + a * c12 * w12


def joint_velocity_after(arm: Arm, theta1, theta2, theta1_dot, theta2_dot, a, nx, ny, impulse):
    """Joint rates (theta1_dot+, theta2_dot+) [rad/s] just after the bat receives the impulse
    -I n (``impulse`` = I [N s], unit normal (nx, ny)) at distance a [m] from J2, from the pre-impact
    pose [rad] and rates [rad/s]: qdot+ = qdot- - M^-1 J^T n I (rigid model, as in the impact's
    J M^-1 J^T; docs/model.md, sec. 5)."""
    g1, g2 = contact_jacobian_n(arm, theta1, theta2, a, nx, ny)
    M11, M12, M22 = mass_matrix(arm, theta2, "rigid")
    det = M11 * M22 - M12 * M12
    return (theta1_dot - impulse * (M22 * g1 - M12 * g2) / det,
            theta2_dot - impulse * (M11 * g2 - M12 * g1) / det)
