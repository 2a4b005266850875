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
    atan2 = staticmethod(np.arctan2)
    acos = staticmethod(np.arccos)
    fabs = staticmethod(np.abs)
    fmax = staticmethod(np.maximum)
    fmin = staticmethod(np.minimum)

    @staticmethod
    def where(cond, a, b):
        return np.where(cond, a, b)


class _CasadiOps:
    def __init__(self):
        import casadi as ca

        self.sin, self.cos, self.sqrt = ca.sin, ca.cos, ca.sqrt
        self.atan2, self.acos, self.fabs = ca.atan2, ca.acos, ca.fabs
        self.fmax, self.fmin = ca.fmax, ca.fmin
        self.where = ca.if_else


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
    none (numpy, elementwise).

    Joint ranges are shorter than 2 pi, so the representative is unique when it exists.
    """
    a = lo + np.mod(np.asarray(angle, dtype=float) - lo, 2.0 * np.pi)
    return np.where(a <= hi, a, np.nan)


# --- real roots, vectorised (numpy only) -----------------------------------------------------

def quadratic_roots(a, b, c):
    """Real roots of a x^2 + b x + c = 0, elementwise; shape (..., 2), NaN where absent.

    Numerically stable form (no cancellation); a degenerate leading coefficient falls back to
    the linear root.
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c)))
    scale = np.maximum.reduce([np.abs(a), np.abs(b), np.abs(c)])
    scale = np.where(scale > 0, scale, 1.0)
    lin = np.abs(a) <= DEGENERATE_LEAD * scale
    disc = b * b - 4.0 * a * c
    sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
    qq = -0.5 * (b + np.copysign(sq, b))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        r1 = qq / np.where(lin, np.nan, a)
        r2 = c / qq
        rl = -c / b
    r1 = np.where(lin, rl, r1)
    r2 = np.where(lin, np.nan, r2)
    return np.stack([r1, r2], axis=-1)


def cubic_roots(a, b, c, d):
    """Real roots of a x^3 + b x^2 + c x + d = 0, elementwise; shape (..., 3), NaN where absent.

    Closed form (trigonometric for three real roots, Cardano for one) for the root of largest
    magnitude, the others by stable deflation, all polished by two Newton steps; a degenerate
    leading coefficient falls back to :func:`quadratic_roots`.
    """
    a, b, c, d = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in (a, b, c, d)))
    scale = np.maximum.reduce([np.abs(a), np.abs(b), np.abs(c), np.abs(d)])
    scale = np.where(scale > 0, scale, 1.0)
    deg = np.abs(a) <= DEGENERATE_LEAD * scale
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        aa = np.where(deg, 1.0, a)
        B, C, D = b / aa, c / aa, d / aa
        # depressed cubic t^3 + p t + q with x = t - B/3
        p = C - B * B / 3.0
        q = 2.0 * B**3 / 27.0 - B * C / 3.0 + D
        disc = (q / 2.0) ** 2 + (p / 3.0) ** 3
        shift = -B / 3.0
        # one real root
        sq = np.sqrt(np.maximum(disc, 0.0))
        u = np.cbrt(-q / 2.0 + sq)
        v = np.cbrt(-q / 2.0 - sq)
        one = u + v + shift
        # three real roots (disc < 0 implies p < 0)
        m = 2.0 * np.sqrt(np.maximum(-p / 3.0, 0.0))
        arg = np.where(m > 0, 3.0 * q / (np.where(m > 0, p, 1.0) * np.where(m > 0, m, 1.0)), 0.0)
        phi = np.arccos(np.clip(arg, -1.0, 1.0)) / 3.0
        three = np.stack([m * np.cos(phi - 2.0 * np.pi * k / 3.0) for k in range(3)], axis=-1) + shift[..., None]
        # The closed form is accurate (relative to its size) only for the real root of largest
        # magnitude: with |a| small the other roots come out of a cancellation against
        # shift = -b / 3a and can be wrong by orders of magnitude, or spurious. Take one root
        # x1, polish it, and deflate: (x - x1)(a x^2 + beta x + gamma), backward
        # (gamma = -d / x1, beta = -(c + d / x1) / x1) when x1 is the largest root, i.e.
        # |a x1^3| >= |d|, else forward (beta = b + a x1, gamma = c + beta x1).
        big3 = np.take_along_axis(three, np.argmax(np.abs(three), axis=-1)[..., None], axis=-1)[..., 0]
        x1 = np.where(disc < 0, big3, one)
        for _ in range(2):
            f = ((a * x1 + b) * x1 + c) * x1 + d
            fp = (3.0 * a * x1 + 2.0 * b) * x1 + c
            step = np.where(fp != 0, f / np.where(fp != 0, fp, 1.0), 0.0)
            x1 = x1 - np.where(np.isfinite(step), step, 0.0)
        back = (x1 != 0) & (np.abs(a * x1**3) >= np.abs(d))
        x1s = np.where(back, x1, 1.0)
        beta_f = b + a * x1
        rest = quadratic_roots(a, np.where(back, -(c + d / x1s) / x1s, beta_f),
                               np.where(back, -d / x1s, c + beta_f * x1))
        roots = np.concatenate([x1[..., None], rest], axis=-1)
        for _ in range(2):  # Newton polish on the original polynomial
            f = ((a[..., None] * roots + b[..., None]) * roots + c[..., None]) * roots + d[..., None]
            fp = (3.0 * a[..., None] * roots + 2.0 * b[..., None]) * roots + c[..., None]
            step = np.where(np.abs(fp) > 0, f / np.where(fp != 0, fp, 1.0), 0.0)
            roots = roots - np.where(np.isfinite(step), step, 0.0)
    if not deg.any():
        return roots
    quad = quadratic_roots(b, c, d)
    quad = np.concatenate([quad, np.full(quad.shape[:-1] + (1,), np.nan)], axis=-1)
    return np.where(deg[..., None], quad, roots)
