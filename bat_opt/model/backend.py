"""Small math backend shared by every model function.

Model functions take 2-vectors as separate components (``px, py``), so the same code runs on
numpy arrays of any batch shape (the discretised planner vectorises over hit times and contact
samples) and on CasADi symbols (the NLP formulations). Only transcendental functions and
branches differ between the two; :func:`ops` picks the right set from the arguments.
"""

from __future__ import annotations

import numpy as np

from bat_opt.model.constants import DEGENERATE_LEAD


class _NumpyOps:
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    sqrt = staticmethod(np.sqrt)
    cbrt = staticmethod(np.cbrt)
    atan2 = staticmethod(np.arctan2)
    acos = staticmethod(np.arccos)
    fabs = staticmethod(np.abs)
    hypot = staticmethod(np.hypot)
    mod = staticmethod(np.mod)
    fmax = staticmethod(np.maximum)
    fmin = staticmethod(np.minimum)
    sign = staticmethod(np.sign)
    copysign = staticmethod(np.copysign)
    isfinite = staticmethod(np.isfinite)
    isnan = staticmethod(np.isnan)
    land = staticmethod(np.logical_and)
    lor = staticmethod(np.logical_or)
    lnot = staticmethod(np.logical_not)
    nan = np.nan
    inf = np.inf

    @staticmethod
    def where(cond, a, b):
        return np.where(cond, a, b)


class _CasadiOps:
    def __init__(self):
        import casadi as ca

        self.sin, self.cos, self.sqrt = ca.sin, ca.cos, ca.sqrt
        self.atan2, self.acos, self.fabs, self.hypot = ca.atan2, ca.acos, ca.fabs, ca.hypot
        self.fmax, self.fmin = ca.fmax, ca.fmin
        self.sign, self.copysign = ca.sign, ca.copysign
        self.land, self.lor, self.lnot = ca.logic_and, ca.logic_or, ca.logic_not
        self.where = ca.if_else
        self.nan, self.inf = float("nan"), float("inf")

    def mod(self, x, b):
        """numpy.mod (the sign of b; here b > 0) from C's fmod (the sign of x), as numpy computes it."""
        import casadi as ca

        m = ca.fmod(x, b)
        return ca.if_else(m < 0, m + b, m)

    def cbrt(self, x):
        """The real cube root (CasADi has no cbrt): sign(x) |x|^(1/3)."""
        import casadi as ca

        return ca.sign(x) * ca.power(ca.fabs(x), 1.0 / 3.0)

    def isfinite(self, x):
        # |x| < inf is false for inf and NaN; x != x would be simplified to 0 by CasADi
        return self.fabs(x) < self.inf

    def isnan(self, x):
        return self.lnot(self.fabs(x) <= self.inf)


_NP = _NumpyOps()
_CA = None


def ops(*args):
    """The numpy operations, or the CasADi ones if any argument is a CasADi type."""
    global _CA
    for a in args:
        if type(a).__module__.startswith("casadi"):
            if _CA is None:
                _CA = _CasadiOps()
            return _CA
    return _NP


def cross(ax, ay, bx, by):
    """Planar cross product a x b = a_perp^T b (the paper's convention, Sec. I)."""
    return ax * by - ay * bx


def dot(ax, ay, bx, by):
    """Planar dot product a^T b = a_x b_x + a_y b_y of vectors given as components."""
    return ax * bx + ay * by


def perp(vx, vy):
    """v_perp: v rotated counter-clockwise by pi/2."""
    return -vy, vx


def rotate(angle, vx, vy):
    """R(angle) v: (vx, vy) rotated counter-clockwise by ``angle`` [rad]."""
    o = ops(angle, vx, vy)
    c, s = o.cos(angle), o.sin(angle)
    return c * vx - s * vy, s * vx + c * vy


def wrap_into(angle, lo, hi):
    """The representative of ``angle`` [rad] modulo 2 pi in [lo, hi] [rad], or NaN if there is
    none (elementwise; numpy or CasADi).

    Joint ranges are shorter than 2 pi, so the representative is unique when it exists.
    """
    o = ops(angle, lo, hi)
    angle = np.asarray(angle, dtype=float) if o is _NP else angle
    a = lo + o.mod(angle - lo, 2.0 * np.pi)
    return o.where(a <= hi, a, o.nan)


# --- real roots, elementwise ---------------------------------------------------------------
# Written on components with ops(), so that the same code runs vectorised on numpy arrays and on
# CasADi symbols (bat_opt.kernels generates C from it); quadratic_roots and cubic_roots stack the
# roots on a last axis for numpy callers.

def _nz(x, o):
    """x where it is nonzero, else 1 (a safe divisor)."""
    return o.where(x != 0, x, 1.0)


def _newton(a, b, c, d, x, o):
    """x after one Newton step on a x^3 + b x^2 + c x + d (no step where it is not finite)."""
    f = ((a * x + b) * x + c) * x + d
    fp = (3.0 * a * x + 2.0 * b) * x + c
    step = o.where(o.fabs(fp) > 0, f / _nz(fp, o), 0.0)
    return x - o.where(o.isfinite(step), step, 0.0)


def quadratic_root_pair(a, b, c):
    """The real roots (r1, r2) of a x^2 + b x + c = 0, elementwise, NaN where absent (numpy or
    CasADi); see :func:`quadratic_roots`."""
    o = ops(a, b, c)
    scale = o.fmax(o.fmax(o.fabs(a), o.fabs(b)), o.fabs(c))
    scale = o.where(scale > 0, scale, 1.0)
    lin = o.fabs(a) <= DEGENERATE_LEAD * scale
    disc = b * b - 4.0 * a * c
    sq = o.sqrt(o.where(disc >= 0, disc, o.nan))
    qq = -0.5 * (b + o.copysign(sq, b))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r1 = qq / o.where(lin, o.nan, a)
        r2 = c / qq
        rl = -c / b
    return o.where(lin, rl, r1), o.where(lin, o.nan, r2)


def quadratic_roots(a, b, c):
    """Real roots of a x^2 + b x + c = 0, elementwise; shape (..., 2), NaN where absent.

    Numerically stable form (no cancellation); a degenerate leading coefficient falls back to
    the linear root.
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c)))
    return np.stack(quadratic_root_pair(a, b, c), axis=-1)


def cubic_root_triple(a, b, c, d):
    """The real roots (x1, x2, x3) of a x^3 + b x^2 + c x + d = 0, elementwise, NaN where absent
    (numpy or CasADi); see :func:`cubic_roots`."""
    o = ops(a, b, c, d)
    scale = o.fmax(o.fmax(o.fabs(a), o.fabs(b)), o.fmax(o.fabs(c), o.fabs(d)))
    scale = o.where(scale > 0, scale, 1.0)
    deg = o.fabs(a) <= DEGENERATE_LEAD * scale
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        aa = o.where(deg, 1.0, a)
        B, C, D = b / aa, c / aa, d / aa
        # depressed cubic t^3 + p t + q with x = t - B/3
        p = C - B * B / 3.0
        q = 2.0 * B**3 / 27.0 - B * C / 3.0 + D
        disc = (q / 2.0) ** 2 + (p / 3.0) ** 3
        shift = -B / 3.0
        # one real root
        sq = o.sqrt(o.fmax(disc, 0.0))
        one = o.cbrt(-q / 2.0 + sq) + o.cbrt(-q / 2.0 - sq) + shift
        # three real roots (disc < 0 implies p < 0)
        m = 2.0 * o.sqrt(o.fmax(-p / 3.0, 0.0))
        arg = o.where(m > 0, 3.0 * q / (o.where(m > 0, p, 1.0) * o.where(m > 0, m, 1.0)), 0.0)
        phi = o.acos(o.fmin(o.fmax(arg, -1.0), 1.0)) / 3.0
        # The closed form is accurate (relative to its size) only for the real root of largest
        # magnitude: with |a| small the other roots come out of a cancellation against
        # shift = -b / 3a and can be wrong by orders of magnitude, or spurious. Take one root
        # x1, polish it, and deflate: (x - x1)(a x^2 + beta x + gamma), backward
        # (gamma = -d / x1, beta = -(c + d / x1) / x1) when x1 is the largest root, i.e.
        # |a x1^3| >= |d|, else forward (beta = b + a x1, gamma = c + beta x1).
        big3 = key = None
        for k in range(3):     # the first of the three of largest magnitude (a NaN counts as largest)
            r = m * o.cos(phi - 2.0 * np.pi * k / 3.0) + shift
            rk = o.where(o.isnan(r), o.inf, o.fabs(r))
            if k == 0:
                big3, key = r, rk
            else:
                big3, key = o.where(rk > key, r, big3), o.where(rk > key, rk, key)
        x1 = o.where(disc < 0, big3, one)
        for _ in range(2):
            x1 = _newton(a, b, c, d, x1, o)
        back = o.land(x1 != 0, o.fabs(a * x1**3) >= o.fabs(d))
        x1s = o.where(back, x1, 1.0)
        beta_f = b + a * x1
        x2, x3 = quadratic_root_pair(a, o.where(back, -(c + d / x1s) / x1s, beta_f),
                                     o.where(back, -d / x1s, c + beta_f * x1))
        roots = [x1, x2, x3]
        for _ in range(2):  # Newton polish on the original polynomial
            roots = [_newton(a, b, c, d, x, o) for x in roots]
    if o is _NP and not np.any(deg):
        return tuple(roots)
    q1, q2 = quadratic_root_pair(b, c, d)
    return o.where(deg, q1, roots[0]), o.where(deg, q2, roots[1]), o.where(deg, o.nan, roots[2])


def cubic_roots(a, b, c, d):
    """Real roots of a x^3 + b x^2 + c x + d = 0, elementwise; shape (..., 3), NaN where absent.

    Closed form (trigonometric for three real roots, Cardano for one) for the root of largest
    magnitude, the others by stable deflation, all polished by two Newton steps; a degenerate
    leading coefficient falls back to :func:`quadratic_roots`.
    """
    a, b, c, d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c, d)))
    return np.stack(cubic_root_triple(a, b, c, d), axis=-1)
