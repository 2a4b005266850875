"""A documented, seeded generator of batting problems whose throws pass through the arm's reach.

Each throw is built backwards from a hit: the object's centre is at (hx, hy) at t_hit, within
0.8 m of J1 (inside the bat's reach of l1 + l2 + lb = 1.165 m), with x in [0.1, 0.7] m and
hy = f sqrt(0.8^2 - hx^2), f in [-1, 1]; t_hit in [0.25, 0.6] s; the incoming velocity there has
vx in [-5, -2] m/s (towards the arm) and vy in [-2, 3] m/s; the flight is integrated back to
t = 0. The rest: the shape, equally likely among the version's :data:`VERSIONS` (version 2, the
default: ellipse / circle / the convex hexagon below / capsule; version 1, the generator before
the capsule was drawn, which the measurements dated up to 2026-12-15 used: the first three), with
two sizes s1, s2 in [0.03, 0.08] m (an ellipse of semi-axes s1, s2; a circle of radius 0.75 s1; a
capsule of half-length s1 and radius s2 / 2), mass 0.0175 kg with the inertia of a uniform plate, angle in [0, 2 pi), spin in [-15, 15] rad/s, target x in [1, 3] m and y in
[-0.5, 1.5] m (a target within the bat's reach is moved out radially to 1.175 m from J1),
restitution in [0.3, 1]. The arm, its start pose (0, 3) and tau_p = 0.005 s are
the defaults; both models are "rigid" unless asked otherwise. A throw passing through reach does
not guarantee a feasible hit: roughly a third are plannable.
"""

from __future__ import annotations

import numpy as np

from bat_opt.errors import InvalidArgument
from bat_opt.model.flight import FreeFlight
from bat_opt.problem import Problem, problem_from_dict

#: a convex hexagon about its centre of mass (Fig. 7's outline made convex)
HEXAGON = [[-0.06362, -0.0142], [-0.01362, -0.0592], [0.03638, -0.0542], [0.06638, 0.0058],
           [0.00638, 0.0658], [-0.04362, 0.0458]]
MASS = 0.0175
GRAVITY = 9.81


def _ellipse(s1, s2):
    return {"semi_axes": [s1, s2], "inertia": MASS * (s1**2 + s2**2) / 4}


def _circle(s1, s2):
    r = 0.75 * s1
    return {"radius": r, "inertia": MASS * r**2 / 2}


def _polygon(s1, s2):
    return {"vertices": HEXAGON, "inertia": 3.01e-5}


def _capsule(s1, s2):
    """Half-length h = s1, radius r = s2 / 2; the inertia of a uniform stadium plate about its
    centre: the rectangle 2h x 2r, m_rect ((2h)^2 + (2r)^2) / 12, and the two half discs, whose
    second moment about the centre is m_discs (h^2 + 8 h r / (3 pi) + r^2 / 2)."""
    h, r = s1, s2 / 2
    a_rect, a_discs = 4 * h * r, np.pi * r**2
    m_rect, m_discs = MASS * a_rect / (a_rect + a_discs), MASS * a_discs / (a_rect + a_discs)
    inertia = m_rect * ((2 * h) ** 2 + (2 * r) ** 2) / 12 + m_discs * (h**2 + 8 * h * r / (3 * np.pi) + r**2 / 2)
    return {"half_length": h, "radius": r, "inertia": float(inertia)}


#: shape -> its [object] keys from the two drawn sizes (the shape's mass is MASS)
BUILDERS = {"ellipse": _ellipse, "circle": _circle, "polygon": _polygon, "capsule": _capsule}
#: generator version -> the shapes it draws from, equally likely. A version's draws never change:
#: a new shape is a new version, so that a seed names the same problems for good
VERSIONS = {1: ("ellipse", "circle", "polygon"), 2: ("ellipse", "circle", "polygon", "capsule")}
#: the version ``compare --random`` and :func:`random_problems` draw from unless asked otherwise
LATEST = max(VERSIONS)
#: targets are at least this far from J1 [m]: 1 cm beyond the default arm's reach (1.165 m)
TARGET_MIN_DISTANCE = 1.175


def build_throw(hx, hy_frac, t_hit, vx, vy, shape, size1, size2, angle, omega, dx, dy, e,
                impact="rigid", energy="rigid", name="") -> Problem:
    """The problem whose object is at (hx, hy) with velocity (vx, vy) at t_hit (see module)."""
    hy = hy_frac * float(np.sqrt(0.8**2 - hx**2))
    # the drag-free flight through (hx, hy) with (vx, vy) at t_hit; the angle is the one at t = 0
    free = FreeFlight.through((hx, hy, vx, vy, 0.0, 0.0), t_hit, GRAVITY)
    obj = {"shape": shape, "mass": MASS, **BUILDERS[shape](size1, size2)}
    # a target within the bat's reach is not a batting problem (bat_opt.problem): move it out
    # radially to just beyond the reach of the default arm, so that the other draws stay as they are
    reach = TARGET_MIN_DISTANCE
    dist = float(np.hypot(dx, dy))
    if dist <= reach:
        dx, dy = dx * reach / dist, dy * reach / dist
    data = {
        "object": obj,
        "throw": {"position": list(free.position), "velocity": list(free.velocity), "angle": angle,
                  "angular_velocity": omega},
        "task": {"target": [dx, dy], "restitution": e},
        "model": {"impact": impact, "energy": energy, "gravity": GRAVITY},
    }
    return problem_from_dict(data, name=name)


def random_problems(n: int, seed: int = 0, impact: str = "rigid", energy: str = "rigid", version: int = LATEST):
    """n problems from the generator's ``version`` (:data:`VERSIONS`), reproducible for a seed and
    a version; named 'random-<seed>-<k>' (version 1's, as they always were) or
    'random-v<version>-<seed>-<k>'."""
    if version not in VERSIONS:
        raise InvalidArgument(f"random problem generator version {version!r}: expected one of "
                              f"{', '.join(map(str, VERSIONS))}")
    shapes = VERSIONS[version]
    prefix = "random" if version == 1 else f"random-v{version}"
    rng = np.random.default_rng(seed)
    u = rng.uniform
    out = []
    for k in range(n):
        out.append(build_throw(u(0.1, 0.7), u(-1, 1), u(0.25, 0.6), u(-5, -2), u(-2, 3),
                               shapes[rng.integers(len(shapes))], u(0.03, 0.08), u(0.03, 0.08), u(0, 2 * np.pi),
                               u(-15, 15), u(1, 3), u(-0.5, 1.5), u(0.3, 1.0), impact, energy,
                               name=f"{prefix}-{seed}-{k}"))
    return out
