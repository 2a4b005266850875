"""Ellipses and discs (Sec. III-B, eqs. (22)-(23); the objects of Figs. 5-6 and 8a).

The boundary is gamma(s) = (a cos s, b sin s) with the eccentric anomaly s, counter-clockwise;
its inward normal (22) is (-b cos s, -a sin s) / |.|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bat_opt.model.backend import ops, rotate
from bat_opt.model.shapes.base import ShapeError, register, size_key


@register
@dataclass(frozen=True)
class Ellipse:
    """Solid ellipse with semi-axes ``a`` (along body x) and ``b`` (along body y) [m]."""

    a: float
    b: float

    kind = "ellipse"
    keys = {"semi_axes": size_key("vec2", "the semi-axes along body x, body y", [0.075, 0.05])}
    sampling = "samples"
    extrusion = "plate"
    orientation_observable = True

    @classmethod
    def from_keys(cls, semi_axes) -> "Ellipse":
        """The ellipse of ``semi_axes`` = (a, b) [m]; both must be > 0 (ShapeError otherwise)."""
        if not (semi_axes[0] > 0 and semi_axes[1] > 0):
            raise ShapeError("semi_axes", "both semi-axes must be > 0 m")
        return cls(*semi_axes)

    def parameters(self) -> dict:
        """{"semi_axes": [a, b]} [m], the problem-file key."""
        return {"semi_axes": [self.a, self.b]}

    @property
    def bounding_radius(self) -> float:
        """The larger semi-axis [m]."""
        return max(self.a, self.b)

    @property
    def area(self) -> float:
        """pi a b [m^2]."""
        return math.pi * self.a * self.b

    @property
    def perimeter(self) -> float:
        """Perimeter [m] by Ramanujan's second approximation (exact for a circle; 4e-5 relative
        at a/b = 3)."""
        a, b = self.a, self.b
        h = ((a - b) / (a + b)) ** 2
        return math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))

    def boundary(self, s):
        """gamma(s) = (a cos s, b sin s) [m] in the body frame, counter-clockwise in the eccentric
        anomaly s [rad] (numpy or CasADi)."""
        o = ops(s)
        return self.a * o.cos(s), self.b * o.sin(s)

    def normal_body(self, s):
        """Inward unit normal (22) in the body frame at eccentric anomaly s [rad]:
        (-gamma_y', gamma_x') / |gamma'| = (-b cos s, -a sin s) / |.| (numpy or CasADi)."""
        o = ops(s)
        nx, ny = -self.b * o.cos(s), -self.a * o.sin(s)
        r = o.sqrt(nx * nx + ny * ny)
        return nx / r, ny / r

    def contacts(self, angle, samples: int, vertex_normals: int = 0):
        """``samples`` values of s, evenly spaced (midpoints) over the open half of the boundary
        whose world normal has n_x > 0: there n_x = A cos(s - s0), s0 = atan2(a sin phi,
        -b cos phi). See :meth:`bat_opt.model.shapes.Shape.contacts`."""
        phi = np.asarray(angle, dtype=float)[..., None]
        s0 = np.arctan2(self.a * np.sin(phi), -self.b * np.cos(phi))
        s = s0 + np.pi * ((np.arange(samples) + 0.5) / samples - 0.5)
        gx, gy = self.boundary(s)
        nbx, nby = self.normal_body(s)
        rx, ry = rotate(phi, gx, gy)
        nx, ny = rotate(phi, nbx, nby)
        return rx, ry, nx, ny, s

    def support(self, angle, nx, ny):
        """World offset (rx, ry) [m] of the boundary point with outward normal -n for the body
        rotation ``angle`` [rad], in closed form: with u = -n in the body frame,
        gamma = (a^2 u_x, b^2 u_y) / sqrt(a^2 u_x^2 + b^2 u_y^2), rotated back (numpy or CasADi)."""
        ux, uy = rotate(-angle, -nx, -ny)  # outward normal in the body frame
        o = ops(ux, uy)
        k = o.sqrt(self.a**2 * ux**2 + self.b**2 * uy**2)
        return rotate(angle, self.a**2 * ux / k, self.b**2 * uy / k)

    def outline(self, n: int = 200):
        """gamma at ``n`` eccentric anomalies evenly spaced over [0, 2 pi] (closed: the first point
        repeats), shape (n, 2) [m]."""
        t = np.linspace(0, 2 * np.pi, n)
        return np.stack(self.boundary(t), axis=-1)

    def contact_group(self, s):
        """All zeros: the boundary is smooth, so every contact is in one group."""
        return np.zeros(np.shape(s), dtype=int)

    def nlp_choice(self, s: float):
        """((a, b) [m], (-inf, inf), s): the NLP's eccentric anomaly is unbounded, started at s [rad]."""
        return (self.a, self.b), (-np.inf, np.inf), float(s)

    @staticmethod
    def nlp_contact(s, p1, p2):
        """The boundary point and normal at eccentric anomaly s of the ellipse (p1, p2) = (a, b)."""
        e = Ellipse(p1, p2)
        return (*e.boundary(s), *e.normal_body(s))


@register
@dataclass(frozen=True, init=False)
class Circle(Ellipse):
    """A disc of ``radius`` [m]: an ellipse with equal semi-axes, whose normals pass through the
    centre. As a body it is a ball (the ping-pong ball of Fig. 8a), and its rotation cannot be
    seen."""

    kind = "circle"
    keys = {"radius": size_key("float", "the radius", 0.02)}
    extrusion = "sphere"
    orientation_observable = False

    def __init__(self, radius: float):
        object.__setattr__(self, "a", radius)
        object.__setattr__(self, "b", radius)

    @property
    def radius(self) -> float:
        """Radius of the disc [m]."""
        return self.a

    @classmethod
    def from_keys(cls, radius) -> "Circle":
        """The disc of ``radius`` [m] > 0 (ShapeError otherwise)."""
        if not radius > 0:
            raise ShapeError("radius", "must be > 0 m")
        return cls(radius)

    def parameters(self) -> dict:
        """{"radius": r} [m], the problem-file key."""
        return {"radius": self.a}

    def __repr__(self) -> str:
        return f"Circle(radius={self.a!r})"
