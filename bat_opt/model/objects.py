"""The flying object: its boundary and contact normals (Sec. III-B) and its free flight.

Shapes are convex, in the body frame about the centre of mass, with the boundary gamma(s)
running counter-clockwise so that (22) gives the *inward* normal: the bat pushes the object
along +n (PAPER-NOTES.md). The contact configuration space (22)-(23) is sampled by
:meth:`Shape.contacts`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bat_opt.model.backend import ops, rotate
from bat_opt.model.constants import GRAVITY


@dataclass(frozen=True)
class Ellipse:
    """Solid ellipse with semi-axes a (body x) and b (body y) [m]."""

    a: float
    b: float

    kind = "ellipse"

    @property
    def bounding_radius(self) -> float:
        return max(self.a, self.b)

    def boundary(self, s):
        """gamma(s), counter-clockwise (eccentric anomaly s)."""
        o = ops(s)
        return self.a * o.cos(s), self.b * o.sin(s)

    def normal_body(self, s):
        """Inward unit normal (22) in the body frame: (-gamma_y', gamma_x') / |gamma'|."""
        o = ops(s)
        nx, ny = -self.b * o.cos(s), -self.a * o.sin(s)
        r = o.sqrt(nx * nx + ny * ny)
        return nx / r, ny / r

    def contacts(self, angle, samples: int, vertex_normals: int = 0):
        """Contact offsets r_o = R gamma(s) and inward normals n = R n(s) in the world frame.

        ``samples`` values of s, evenly spaced (midpoints) over the open half of the boundary
        whose world normal has n_x > 0: there n_x = A cos(s - s0), s0 = atan2(a sin phi,
        -b cos phi). Returns (rx, ry, nx, ny, s), each of shape angle.shape + (samples,).
        """
        phi = np.asarray(angle, dtype=float)[..., None]
        s0 = np.arctan2(self.a * np.sin(phi), -self.b * np.cos(phi))
        s = s0 + np.pi * ((np.arange(samples) + 0.5) / samples - 0.5)
        gx, gy = self.boundary(s)
        nbx, nby = self.normal_body(s)
        rx, ry = rotate(phi, gx, gy)
        nx, ny = rotate(phi, nbx, nby)
        return rx, ry, nx, ny, s

    def support(self, angle, nx, ny):
        """World offset r_o of the boundary point whose inward normal is (nx, ny)."""
        ux, uy = rotate(-angle, -nx, -ny)  # outward normal in the body frame
        o = ops(ux, uy)
        k = o.sqrt(self.a**2 * ux**2 + self.b**2 * uy**2)
        return rotate(angle, self.a**2 * ux / k, self.b**2 * uy / k)

    def outline(self, n: int = 200):
        t = np.linspace(0, 2 * np.pi, n)
        return np.stack(self.boundary(t), axis=-1)


def Circle(radius: float) -> Ellipse:
    """A disc: an ellipse with equal semi-axes (its normals pass through the centre)."""
    e = Ellipse(radius, radius)
    object.__setattr__(e, "kind", "circle")
    return e


@dataclass(frozen=True)
class Polygon:
    """Convex polygon, vertices counter-clockwise about the centre of mass [m].

    Contacts are at the vertices, with a fan of ``vertex_normals`` normals strictly inside each
    vertex's normal cone (the paper used 11 per vertex, Sec. V); a flush edge contact is not
    a point contact and is left out.
    """

    vertices: tuple[tuple[float, float], ...]

    kind = "polygon"

    @property
    def _v(self):
        return np.asarray(self.vertices, dtype=float)

    @property
    def bounding_radius(self) -> float:
        return float(np.max(np.hypot(*self._v.T)))

    def cones(self):
        """Each vertex's normal cone in the body frame: (psi_in, turn), the angle of the inward
        normal of the edge ending at the vertex and the exterior angle (0, pi) to the next one."""
        v = self._v
        e_in = v - np.roll(v, 1, axis=0)     # edge ending at vertex i
        e_out = np.roll(v, -1, axis=0) - v   # edge starting at vertex i
        psi_in = np.arctan2(e_in[:, 0], -e_in[:, 1])    # angle of inward normal perp(e)
        psi_out = np.arctan2(e_out[:, 0], -e_out[:, 1])
        return psi_in, np.mod(psi_out - psi_in, 2 * np.pi)

    def contacts(self, angle, samples: int = 0, vertex_normals: int = 11):
        """Every vertex with its fan of normals, in the world frame (n_x > 0 not yet applied).

        Returns (rx, ry, nx, ny, s) with s = vertex index + fraction of the normal cone.
        """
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
        """World offset of the vertex extreme along -n (the one a bat with normal n touches)."""
        ux, uy = rotate(-angle, -nx, -ny)
        v = self._v
        i = np.argmax(v[:, 0] * np.asarray(ux)[..., None] + v[:, 1] * np.asarray(uy)[..., None], axis=-1)
        return rotate(angle, v[i, 0], v[i, 1])

    def outline(self, n: int = 0):
        v = self._v
        return np.vstack([v, v[:1]])


def polygon_problem(vertices) -> str | None:
    """Why ``vertices`` is not a convex counter-clockwise polygon, or None if it is."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3:
        return "must be a list of at least 3 [x, y] pairs"
    e = np.roll(v, -1, axis=0) - v
    if np.any(np.hypot(*e.T) == 0):
        return "has repeated consecutive vertices"
    turn = e[:, 0] * np.roll(e, -1, axis=0)[:, 1] - e[:, 1] * np.roll(e, -1, axis=0)[:, 0]
    area2 = np.sum(v[:, 0] * np.roll(v, -1, axis=0)[:, 1] - np.roll(v, -1, axis=0)[:, 0] * v[:, 1])
    from bat_opt.model.constants import CONVEXITY_TOL

    if area2 < 0 and np.all(turn < -CONVEXITY_TOL):
        return "is clockwise; list the vertices counter-clockwise"
    if not np.all(turn > CONVEXITY_TOL):
        return "is not convex (every turn between consecutive edges must be counter-clockwise)"
    # a convex polygon winds once: the edge directions turn by 2 pi in total
    ang = np.mod(np.arctan2(np.roll(e, -1, axis=0)[:, 1], np.roll(e, -1, axis=0)[:, 0]) - np.arctan2(e[:, 1], e[:, 0]), 2 * np.pi)
    if abs(np.sum(ang) - 2 * np.pi) > 1e-9:
        return "is self-intersecting"
    return None


# --- free flight -----------------------------------------------------------------------------

def flight_state(x0, y0, vx0, vy0, angle0, omega0, g, t):
    """(x, y, vx, vy, angle, omega) at time t of a free flight from the state at t = 0 (numpy
    or CasADi: the free-time NLP makes t a decision variable)."""
    return (x0 + vx0 * t, y0 + vy0 * t - 0.5 * g * t * t, vx0 + 0.0 * t, vy0 - g * t,
            angle0 + omega0 * t, omega0 + 0.0 * t)


@dataclass(frozen=True)
class Flight:
    """Free flight under gravity from the state at t = 0 (no drag: the paper's model)."""

    position: tuple[float, float]
    velocity: tuple[float, float]
    angle: float = 0.0
    angular_velocity: float = 0.0
    g: float = GRAVITY

    def at(self, t):
        """(x, y, vx, vy, angle, omega) at time(s) t [s]."""
        (x0, y0), (vx0, vy0) = self.position, self.velocity
        return flight_state(x0, y0, vx0, vy0, self.angle, self.angular_velocity, self.g, np.asarray(t, dtype=float))

    def reach_interval(self, radius: float, horizon: float = 10.0, dt: float = 1e-3):
        """(t_in, t_out): first and last time the centre is within ``radius`` of J1, or None.

        The flight is sampled every ``dt`` until it has fallen below -radius (after which it can
        never return), then both crossings are refined by bisection.
        """
        (_, y0), (_, vy0) = self.position, self.velocity
        # time at which y < -radius for good: the later root of y(t) = -radius. It exists
        # unless the apex is below -radius; a throw that starts below -radius and rises can
        # still come into reach
        disc = vy0**2 + 2 * self.g * (y0 + radius)
        if disc < 0:
            return None
        tf = (vy0 + np.sqrt(disc)) / self.g
        tf = min(max(tf, 0.0), horizon)
        t = np.arange(0.0, tf + dt, dt)
        x, y = self.at(t)[:2]
        inside = np.hypot(x, y) <= radius
        if not inside.any():
            return None
        idx = np.flatnonzero(inside)

        def refine(lo, hi, want_inside_at_hi):
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                xm, ym = self.at(mid)[:2]
                if (np.hypot(xm, ym) <= radius) == want_inside_at_hi:
                    hi = mid
                else:
                    lo = mid
            return hi if want_inside_at_hi else lo

        i0, i1 = idx[0], idx[-1]
        t_in = 0.0 if i0 == 0 else refine(t[i0 - 1], t[i0], True)
        t_out = t[i1] if i1 == len(t) - 1 else refine(t[i1], t[i1 + 1], False)
        return float(t_in), float(t_out)
