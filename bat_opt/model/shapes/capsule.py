"""Capsules (stadiums): a rectangle with semicircular ends (Sec. III-B, eqs. (22)-(23)).

In the body frame the capsule is every point within ``radius`` of the core segment from
(-half_length, 0) to (half_length, 0). Its boundary is two semicircular caps joined by two flat
sides. A bat touches a cap at a point; a flat side lies flush against the bat (a line, not a
point, as a polygon's edge) and is not sampled. With the inward normal at body angle psi,
n_b = (cos psi, sin psi), the contact is on the cap whose centre c = (-half_length sign(cos psi),
0) lies behind it: gamma = c - radius n_b. The contact parameter s is psi wrapped into
[-pi/2, 3 pi/2): s < pi/2 is the cap at -half_length (group 0), the rest the cap at
+half_length (group 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bat_opt.model.backend import ops, rotate
from bat_opt.model.shapes.base import ShapeError, register, size_key

#: the two caps' ranges of the contact parameter s (body angle of the inward normal) [rad]
CAP_S = ((-0.5 * math.pi, 0.5 * math.pi), (0.5 * math.pi, 1.5 * math.pi))


def _wrap_s(psi):
    """psi wrapped into [-pi/2, 3 pi/2)."""
    return np.mod(np.asarray(psi, dtype=float) + 0.5 * np.pi, 2.0 * np.pi) - 0.5 * np.pi


@register
@dataclass(frozen=True)
class Capsule:
    """A capsule with core half-length ``half_length`` along body x and ``radius`` [m]."""

    half_length: float
    radius: float

    kind = "capsule"
    keys = {"half_length": size_key("float", "half the straight part, along body x", 0.05),
            "radius": size_key("float", "the ends' radius", 0.02)}
    sampling = "samples"
    extrusion = "plate"
    orientation_observable = True

    @classmethod
    def from_keys(cls, half_length, radius) -> "Capsule":
        """The capsule of core half-length ``half_length`` [m] and cap ``radius`` [m]; both must
        be > 0 (ShapeError naming the key otherwise)."""
        if not half_length > 0:
            raise ShapeError("half_length", "must be > 0 m (a capsule with no straight part is a circle)")
        if not radius > 0:
            raise ShapeError("radius", "must be > 0 m")
        return cls(half_length, radius)

    def parameters(self) -> dict:
        """{"half_length": [m], "radius": [m]}, the problem-file keys."""
        return {"half_length": self.half_length, "radius": self.radius}

    @property
    def bounding_radius(self) -> float:
        """half_length + radius: the distance of a cap's far end from the centre [m]."""
        return self.half_length + self.radius

    @property
    def area(self) -> float:
        """The rectangle 2 half_length x 2 radius plus the two half discs [m^2]."""
        return 4.0 * self.half_length * self.radius + math.pi * self.radius**2

    @property
    def perimeter(self) -> float:
        """The two flat sides (2 half_length each) plus the two semicircles [m]."""
        return 4.0 * self.half_length + 2.0 * math.pi * self.radius

    def _cap_point(self, psi):
        """Body-frame contact point of the inward normal at body angle psi (a cap point)."""
        c = -self.half_length * np.sign(np.cos(psi))
        return c - self.radius * np.cos(psi), -self.radius * np.sin(psi)

    def contacts(self, angle, samples: int, vertex_normals: int = 0):
        """``samples`` world normal directions, evenly spaced (midpoints) over the half circle
        n_x > 0, each with the cap point that has it."""
        phi = np.asarray(angle, dtype=float)[..., None]
        psi_w = np.pi * ((np.arange(samples) + 0.5) / samples - 0.5) + 0.0 * phi
        psi = psi_w - phi
        gx, gy = self._cap_point(psi)
        rx, ry = rotate(phi, gx, gy)
        return rx, ry, np.cos(psi_w), np.sin(psi_w), _wrap_s(psi)

    def support(self, angle, nx, ny):
        """World offset (rx, ry) [m] of the cap point whose outward normal is -n, for the body
        rotation ``angle`` [rad]: in the body frame, the centre of the cap on the side of -n plus
        radius times -n (for n exactly normal to a flat side, that side's midpoint)."""
        ux, uy = rotate(-angle, -nx, -ny)   # outward normal in the body frame
        c = self.half_length * np.sign(ux)
        return rotate(angle, c + self.radius * ux, self.radius * uy)

    def outline(self, n: int = 200):
        """Closed body-frame outline [m], shape (2 max(n // 2, 2) + 1, 2): n // 2 points on each
        cap, joined by the straight sides."""
        k = max(n // 2, 2)
        right = np.linspace(-0.5 * np.pi, 0.5 * np.pi, k)
        left = right + np.pi
        h, r = self.half_length, self.radius
        xy = np.concatenate([np.stack([h + r * np.cos(right), r * np.sin(right)], axis=-1),
                             np.stack([-h + r * np.cos(left), r * np.sin(left)], axis=-1)])
        return np.vstack([xy, xy[:1]])

    def contact_group(self, s):
        """The cap of each contact parameter s [rad]: 0 for the cap at -half_length
        (s < pi/2), 1 for the one at +half_length."""
        return (np.asarray(s, dtype=float) >= 0.5 * np.pi).astype(int)

    def nlp_choice(self, s: float):
        """For a start at s [rad]: the cap of s as ((centre x [m], radius [m]), that cap's range of
        s in :data:`CAP_S` [rad], s); the NLP stays on one cap."""
        g = int(self.contact_group(s))
        centre = -self.half_length if g == 0 else self.half_length
        return (centre, self.radius), CAP_S[g], float(s)

    @staticmethod
    def nlp_contact(s, p1, p2):
        """The cap of centre (p1, 0) and radius p2 touched with the inward normal at angle s."""
        o = ops(s)
        c, sn = o.cos(s), o.sin(s)
        return p1 - p2 * c, -p2 * sn, c, sn
