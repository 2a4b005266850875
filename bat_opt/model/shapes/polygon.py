"""Convex polygons (Sec. III-B; the hexagon of Fig. 8b, the polygon of Fig. 7).

Contacts are at the vertices, with a fan of normals strictly inside each vertex's normal cone
(the paper used 11 per vertex, Sec. V); a flush edge contact is a line, not a point, and is left
out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bat_opt.model.backend import ops, rotate
from bat_opt.model.constants import CONVEXITY_TOL
from bat_opt.model.shapes.base import ShapeError, register, size_key


#: vertices of a polygon, at most (with up to 1000 normals each, a hit time's contacts stay
#: within the candidates' memory bound)
MAX_VERTICES = 100


def polygon_problem(vertices) -> str | None:
    """Why ``vertices`` is not a convex counter-clockwise polygon, or None if it is."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        return "must be a list of at least 3 [x, y] pairs"
    if len(v) > MAX_VERTICES:
        return f"has {len(v)} vertices; at most {MAX_VERTICES}"
    e = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(*e.T) == 0):
        return "has repeated consecutive vertices"
    turn = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    area2 = np.sum(v[:, 0] * np.roll(v, -1, axis=0)[:, 1] - np.roll(v, -1, axis=0)[:, 0] * v[:, 1])
    if area2 < 0 and np.all(turn < -CONVEXITY_TOL):
        return "is clockwise; list the vertices counter-clockwise"
    if not np.all(turn > CONVEXITY_TOL):
        return "is not convex (every turn between consecutive edges must be counter-clockwise)"
    # a convex polygon winds once: the edge directions turn by 2 pi in total
    ang = np.mod(np.arctan2(np.roll(e, -1, axis=0)[:, 1], np.roll(e, -1, axis=0)[:, 0]) - np.arctan2(e[:, 1], e[:, 0]), 2 * np.pi)
    if abs(np.sum(ang) - 2 * np.pi) > 1e-9:
        return "is self-intersecting"
    return None


@register
@dataclass(frozen=True)
class Polygon:
    """Convex polygon, ``vertices`` counter-clockwise about the centre of mass [m]."""

    vertices: tuple[tuple[float, float], ...]

    kind = "polygon"
    keys = {"vertices": size_key("vertices", "convex, counter-clockwise, about the centre of mass, which must lie "
                                          "inside", [[0.05, 0.0], [0.0, 0.05], [-0.05, 0.0], [0.0, -0.05]])}
    sampling = "vertex_normals"
    extrusion = "plate"
    orientation_observable = True

    @classmethod
    def from_keys(cls, vertices) -> "Polygon":
        """The polygon of ``vertices`` [[x, y], ...] [m], which must be convex and
        counter-clockwise (ShapeError with :func:`polygon_problem`'s reason otherwise)."""
        why = polygon_problem(vertices)
        if why:
            raise ShapeError("vertices", why)
        return cls(tuple(tuple(float(c) for c in p) for p in vertices))

    def parameters(self) -> dict:
        """{"vertices": [[x, y], ...]} [m], the problem-file key."""
        return {"vertices": [list(p) for p in self.vertices]}

    @property
    def _v(self):
        return np.asarray(self.vertices, dtype=float)

    @property
    def bounding_radius(self) -> float:
        """Distance of the farthest vertex from the centre of mass [m]."""
        return float(np.max(np.hypot(*self._v.T)))

    @property
    def area(self) -> float:
        """Signed area by the shoelace formula [m^2] (positive: the vertices are counter-clockwise)."""
        x, y = self._v.T
        return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))

    @property
    def perimeter(self) -> float:
        """Sum of the edge lengths [m]."""
        v = self._v
        return float(np.sum(np.hypot(*(np.roll(v, -1, axis=0) - v).T)))

    def cones(self):
        """Each vertex's normal cone in the body frame: (psi_in, turn) [rad], arrays with one entry
        per vertex, the angle of the inward normal of the edge ending at the vertex and the
        exterior angle (0, pi) to the next one."""
        v = self._v
        e_in = v - np.roll(v, 1, axis=0)     # edge ending at vertex i
        e_out = np.roll(v, -1, axis=0) - v   # edge starting at vertex i
        psi_in = np.arctan2(e_in[:, 0], -e_in[:, 1])    # angle of inward normal perp(e)
        psi_out = np.arctan2(e_out[:, 0], -e_out[:, 1])
        return psi_in, np.mod(psi_out - psi_in, 2 * np.pi)

    def contacts(self, angle, samples: int = 0, vertex_normals: int = 11):
        """Every vertex with its fan of ``vertex_normals`` normals, in the world frame (n_x > 0
        not yet applied); s = vertex index + fraction of the normal cone."""
        v = self._v
        psi_in, turn = self.cones()
        frac = (np.arange(vertex_normals) + 1.0) / (vertex_normals + 1.0)
        psi = (psi_in[:, None] + turn[:, None] * frac[None, :]).ravel()
        phi = np.asarray(angle, dtype=float)[..., None]
        rx, ry = rotate(phi, np.repeat(v[:, 0], vertex_normals), np.repeat(v[:, 1], vertex_normals))
        nx, ny = rotate(phi, np.cos(psi), np.sin(psi))
        s = (np.arange(len(v))[:, None] + frac[None, :]).ravel()
        return rx, ry, nx, ny, np.broadcast_to(s, rx.shape)

    def support(self, angle, nx, ny):
        """The vertex extreme along -n (the one a bat with normal n touches)."""
        ux, uy = rotate(-angle, -nx, -ny)
        v = self._v
        i = np.argmax(v[:, 0] * np.asarray(ux)[..., None] + v[:, 1] * np.asarray(uy)[..., None], axis=-1)
        return rotate(angle, v[i, 0], v[i, 1])

    def outline(self, n: int = 0):
        """The vertices, closed by repeating the first, shape (len(vertices) + 1, 2) [m]; ``n``
        is ignored."""
        v = self._v
        return np.vstack([v, v[:1]])

    def contact_group(self, s):
        """The vertex of each contact."""
        return np.floor(np.asarray(s, dtype=float)).astype(int)

    def nlp_choice(self, s: float):
        """The vertex of s as the contact point, the normal's angle bounded to its cone."""
        v = int(np.floor(s))
        frac = s - v
        psi_in, turn = self.cones()
        vertex = self.vertices[v]
        return (vertex[0], vertex[1]), (psi_in[v], psi_in[v] + turn[v]), float(psi_in[v] + turn[v] * frac)

    @staticmethod
    def nlp_contact(s, p1, p2):
        """The vertex (p1, p2) with the body-frame normal at angle s."""
        o = ops(s)
        return p1, p2, o.cos(s), o.sin(s)
