"""How the example problem files were derived from the paper's printed numbers.

Run:  MPLBACKEND=Agg python examples/construct_throws.py

The paper prints the state at impact for Fig. 7 but not at t = 0, and it prints no throw at all
for the experiments of Fig. 8. This script derives every number that the example files
``fig7_polygon.toml``, ``fig8a_pingpong.toml`` and ``fig8b_hexagon.toml`` need but the paper
does not print, and checks each one:

* Fig. 7: the t = 0 velocity backed out of the printed state at t = 0.45 (g = 9.81), and the
  polygon's frame (its vertices about the centre of mass, counter-clockwise).
* Fig. 8a/8b: a throw for which the *printed* arm state sends the object to the *printed*
  target. The object is placed touching the bat at the printed pose, an incoming horizontal
  velocity is chosen, and the one scalar equation "the outgoing flight passes through d" is
  solved for the incoming vertical velocity with scipy.optimize.brentq (rigid impact model,
  bat_opt.model.impact). The state is then flown back to t = 0 and checked with
  bat_opt.verify.resimulate.

It prints the values the TOML files hold (to the digits written there) and the checks.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.optimize import brentq

import bat_opt
from bat_opt.model.flight import FreeFlight
from bat_opt.model.arm import Arm, bat_point, contact_jacobian_n, link_dirs
from bat_opt.model.impact import contact_point_velocity, impulse, nWn_arm, object_after

HERE = Path(__file__).resolve().parent
G = 9.81
ARM = Arm()  # Table I


# --- Fig. 7: the polygon ---------------------------------------------------------------------

#: footnote 6, in the printed order, "about the origin" of the polygon's reference frame
FOOTNOTE6 = np.array([(-0.07, 0.0), (-0.05, 0.06), (0.0, 0.08), (0.06, 0.02), (0.03, -0.04), (-0.01, 0.0)])


def polygon_area_centroid_inertia(v, mass):
    """Signed area (> 0 counter-clockwise), area centroid, and the polar moment of a uniform
    plate about its centroid, for the simple polygon v (shoelace formulas)."""
    x, y = v.T
    x2, y2 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y2 - x2 * y
    A = cr.sum() / 2
    cx, cy = ((x + x2) * cr).sum() / (6 * A), ((y + y2) * cr).sum() / (6 * A)
    j_origin = ((x * x + x * x2 + x2 * x2 + y * y + y * y2 + y2 * y2) * cr).sum() / 12
    j_centroid = j_origin - A * (cx * cx + cy * cy)
    return A, np.array([cx, cy]), mass * j_centroid / A, mass * j_origin / A


def turns(v):
    """Cross products of consecutive edges (all > 0: convex counter-clockwise)."""
    e = np.roll(v, -1, axis=0) - v
    en = np.roll(e, -1, axis=0)
    return e[:, 0] * en[:, 1] - e[:, 1] * en[:, 0]


def fig7():
    print("== Fig. 7: the 6-sided polygon ==")
    m, sigma = 0.0175, 0.0000267
    A, c, j_c, j_o = polygon_area_centroid_inertia(FOOTNOTE6, m)
    t = turns(FOOTNOTE6)
    print(f"Footnote 6 as printed: signed area {A:.6f} m^2, so the order is "
          f"{'clockwise' if A < 0 else 'counter-clockwise'}.")
    reflex = [tuple(float(c) for c in FOOTNOTE6[(i + 1) % 6]) for i in range(6) if np.sign(t[i]) != np.sign(A)]
    print(f"Edge turns {np.round(t, 4).tolist()}: at vertex {reflex[0]} the boundary turns the other way, so the printed "
          f"hexagon is NOT convex; it is a dent in the bottom edge.")
    print(f"Its area centroid is ({c[0]:.6f}, {c[1]:.6f}) in the footnote's frame, so the footnote's "
          f"origin is not the centroid ({np.hypot(*c) * 1000:.1f} mm away).")
    print(f"Uniform-plate inertia with m = {m}: about the centroid {j_c:.4e}, about the origin {j_o:.4e}; "
          f"the paper prints {sigma:.4e}. It matches the centroid to the printed 3 digits.")
    hull = FOOTNOTE6[[0, 1, 2, 3, 4]]  # drop the reflex vertex: a straight bat cannot touch it
    A_h, c_h, j_h, _ = polygon_area_centroid_inertia(hull, m)
    print(f"(The convex hull alone, without the dent, has centroid ({c_h[0]:.4f}, {c_h[1]:.4f}) and "
          f"inertia {j_h:.4e}: 3.5 % off the printed value, so the paper used the dented polygon.)")

    # the t = 0 state from the printed state at t = 0.45
    t_hit = 0.45
    pos, vel, rot, omega = (0.550, 0.582), (-3.0, -2.91), 4.5, 10.0
    vy0_from_v = vel[1] + G * t_hit
    vx0 = (1.9 - pos[0]) / t_hit
    print(f"\nBack-out to t = 0 (g = {G}): vx0 = (1.9 - 0.550) / 0.45 = {vx0:.4f}; from the printed "
          f"vy(0.45) = -2.91, vy0 = {vy0_from_v:.4f}; rotation at t = 0: 4.5 - 10 * 0.45 = {rot - omega * t_hit:.3f}.")
    # which vy0 reproduce the printed (rounded) y and vy at 0.45?
    y_lo = (pos[1] - 0.0005 - 0.9 + 0.5 * G * t_hit**2) / t_hit
    y_hi = (pos[1] + 0.0005 - 0.9 + 0.5 * G * t_hit**2) / t_hit
    v_lo, v_hi = vel[1] - 0.005 + G * t_hit, vel[1] + 0.005 + G * t_hit
    print(f"vy0 consistent with the printed y = 0.582: [{y_lo:.4f}, {y_hi:.4f}]; with vy = -2.91: "
          f"[{v_lo:.4f}, {v_hi:.4f}]. vy0 = 1.5 lies in both, so the file uses (-3.0, 1.5).")
    f98 = FreeFlight((1.9, 0.9), (-3.0, 1.5), 0.0, 10.0, 9.8).at(t_hit)
    print(f"(With g = 9.8 instead, vy0 = 1.5 gives y(0.45) = {float(f98[1]):.5f} -> {float(f98[1]):.3f} and "
          f"vy(0.45) = {float(f98[3]):.4f}: the velocity exactly, the height one unit off.)")
    flight = FreeFlight((1.9, 0.9), (-3.0, 1.5), 0.0, 10.0, G)
    x, y, vx, vy, phi, w = (float(v) for v in flight.at(t_hit))
    print(f"Check: the file's throw at t = 0.45 gives position ({x:.4f}, {y:.4f}) -> ({x:.3f}, {y:.3f}), "
          f"velocity ({vx:.4f}, {vy:.4f}) -> ({vx:.1f}, {vy:.2f}), rotation {phi:.3f}, angular velocity "
          f"{w:.0f}; printed (0.550, 0.582), (-3.0, -2.91), 4.5, 10.")

    # where does the printed contact sit on the polygon?
    r = np.array([0.479, 0.564]) - np.array(pos)
    cphi, sphi = np.cos(rot), np.sin(rot)
    r_body = np.array([cphi * r[0] + sphi * r[1], -sphi * r[0] + cphi * r[1]])
    print(f"\nThe printed contact (0.479, 0.564) sits at {np.round(r_body, 4).tolist()} from the centre in "
          f"the body frame; vertex (0.03, -0.04) minus the centroid is {np.round(FOOTNOTE6[4] - c, 4).tolist()} "
          f"(the origin-as-centre reading would need (0.03, -0.04) itself, {np.hypot(*(r_body - FOOTNOTE6[4])) * 1000:.0f} mm off).")
    ccw = (hull - c)[::-1]
    print(f"File vertices: the convex hull of footnote 6, minus the centroid, reversed to counter-clockwise:")
    print("  vertices = [" + ", ".join(f"[{vx:.6f}, {vy:.6f}]" for vx, vy in ccw) + "]")
    print(f"  turns {np.round(turns(ccw), 5).tolist()} (all > 0: convex, counter-clockwise)")

    P = bat_opt.load_problem(HERE / "fig7_polygon.toml")
    for label, verts in (("centroid as centre (the file)", P.object.shape.vertices),
                         ("origin as centre (alternative)", tuple(map(tuple, FOOTNOTE6[[0, 1, 2, 3, 4]][::-1])))):
        Q = bat_opt.problem_from_dict({
            "object": {"shape": "polygon", "mass": m, "inertia": sigma, "vertices": [list(v) for v in verts]},
            "throw": {"position": [1.9, 0.9], "velocity": [-3.0, 1.5], "angle": 0.0, "angular_velocity": 10.0},
            "task": {"target": [1.5, 0.1], "restitution": 0.8, "initial_pose": [0.0, 3.0]}})
        s = bat_opt.resimulate(Q, 0.45, (0.219, 1.479), (0.525, -4.884))
        print(f"Re-simulating the printed x = (0.219, 1.479, 0.525, -4.884) at 0.45, {label}: contact "
              f"({s.contact_point[0]:.4f}, {s.contact_point[1]:.4f}), gap {s.gap * 1000:+.2f} mm, "
              f"V+ = ({s.velocity_after[0]:.3f}, {s.velocity_after[1]:.3f}), omega+ = {s.angular_velocity_after:.1f}, "
              f"miss {s.target_error * 1000:.1f} mm")
    print("Printed: contact (0.479, 0.564), V+ = (5.493, -1.821), omega+ = 52.455, reaches the target at 0.623.")


# --- Fig. 8: throws for the printed arm states -----------------------------------------------

def bat_normal(theta):
    """The bat line's normal with n_x > 0: the inward normal of an object the bat pushes right."""
    (_, _), (c12, s12) = link_dirs(*theta)
    n = np.array([s12, -c12])  # -l2_perp, the text's choice in Sec. III-D
    return n if n[0] > 0 else -n


def make_throw(theta, theta_dot, a, r_o, m_o, sigma_o, e, target, Vx, omega, root):
    """Centre of mass at the hit and the incoming velocity (Vx, Vy) whose rigid impact with the
    arm state (theta, theta_dot), touching at distance a from J2 with the object's contact
    offset r_o, sends the centre through ``target``. ``root`` picks the steeper ("steep") or the
    flatter ("flat") of the two incoming Vy that do."""
    n = bat_normal(theta)
    p = np.array(bat_point(ARM, *theta, a))
    o = p - r_o
    g1, g2 = contact_jacobian_n(ARM, *theta, a, *n)
    v_bn = g1 * theta_dot[0] + g2 * theta_dot[1]
    nWn = nWn_arm(ARM, *theta, a, *n, m_o, sigma_o, *r_o, "rigid")

    def after(Vy):
        v_on = n @ np.array(contact_point_velocity(Vx, Vy, omega, *r_o))
        I = impulse(v_on - v_bn, nWn, e)
        return object_after(Vx, Vy, omega, *r_o, *n, I, m_o, sigma_o)

    def height_at_target(Vy):  # signed: centre height minus d_y when it passes x = d_x
        Vx2, Vy2, _ = after(Vy)
        t = (target[0] - o[0]) / Vx2
        return o[1] + Vy2 * t - 0.5 * G * t * t - target[1]

    grid = np.linspace(-12.0, 5.0, 341)
    f = np.array([height_at_target(v) for v in grid])
    roots = [brentq(height_at_target, grid[i], grid[i + 1], xtol=1e-15, rtol=1e-15)
             for i in range(len(grid) - 1) if np.sign(f[i]) != np.sign(f[i + 1])]
    Vy = min(roots) if root == "steep" else max(roots)
    return o, n, p, v_bn, Vy, roots, after(Vy)


def back_to_zero(o, V, t_hit):
    """Free flight from the hit back to t = 0."""
    vy0 = V[1] + G * t_hit
    return (o[0] - V[0] * t_hit, o[1] - vy0 * t_hit + 0.5 * G * t_hit**2), (V[0], vy0)


def describe_flight(x0, y0, vx0, vy0, first_frame):
    def at(t):
        return x0 + vx0 * t, y0 + vy0 * t - 0.5 * G * t * t
    t32 = (3.2 - x0) / vx0
    t_apex = vy0 / G
    xf, yf = at(first_frame)
    print(f"  The flight passes x = 3.2 m at t = {t32:.3f} s at height {at(t32)[1]:.2f} m (relative to J1), "
          f"peaks {at(t_apex)[1]:.2f} m above J1 at t = {t_apex:.3f} s, and is at ({xf:.2f}, {yf:.2f}) in the "
          f"first camera frame (t = {first_frame} s).")


def fig8(name, title, theta, theta_dot, a, shape, m_o, sigma_o, e, target, t_hit, Vx, root, first_frame,
         omega=0.0, hexagon_R=None):
    print(f"\n== {title} ==")
    n = bat_normal(theta)
    if shape == "circle":
        R = 0.02
        r_o = -R * n  # contact = centre - R n: the centre sits R along +n from the bat
        angle_hit = 0.0
    else:
        R = hexagon_R
        # a regular hexagon with a vertex on the body x axis; put a vertex on the line through
        # the centre along -n (the middle of its normal cone, which the planner's 11 normals
        # per vertex also sample), reached from rotation 0 in the first frame at omega
        r_o = -R * n
        angle_hit = omega * (t_hit - first_frame)
    o, n, p, v_bn, Vy, roots, (Vx2, Vy2, w2) = make_throw(theta, theta_dot, a, r_o, m_o, sigma_o, e, target,
                                                          Vx, omega, root)
    print(f"Printed arm state x = {theta + theta_dot}; bat normal n = ({n[0]:.4f}, {n[1]:.4f}); contact at "
          f"a = {a} m from J2: p = ({p[0]:.5f}, {p[1]:.5f}); centre o = p + {R:.5f} n = ({o[0]:.5f}, {o[1]:.5f}).")
    print(f"Normal bat velocity v_bn = {v_bn:.4f} m/s. With incoming Vx = {Vx}, the incoming Vy that reach "
          f"d = {target} are {np.round(roots, 4).tolist()}; the file uses the {root} one, Vy = {Vy:.6f}.")
    print(f"  Outgoing velocity ({Vx2:.3f}, {Vy2:.3f}) m/s, angular velocity {w2:.3f} rad/s.")
    (x0, y0), (vx0, vy0) = back_to_zero(o, (Vx, Vy), t_hit)
    angle0 = angle_hit - omega * t_hit
    print(f"  Throw at t = 0: position [{x0:.9f}, {y0:.9f}], velocity [{vx0:.9f}, {vy0:.9f}]"
          + (f", angle {angle0:.9f}, angular_velocity {omega:.9f}" if shape != "circle" else ""))
    describe_flight(x0, y0, vx0, vy0, first_frame)
    P = bat_opt.load_problem(HERE / f"{name}.toml")
    s = bat_opt.resimulate(P, t_hit, theta, theta_dot)
    print(f"  Check with the file ({name}.toml): resimulate(printed x at t = {t_hit}) touches at a = {s.a:.4f} "
          f"(gap {s.gap * 1e6:+.2f} um), V+ = ({s.velocity_after[0]:.3f}, {s.velocity_after[1]:.3f}), misses "
          f"d by {s.target_error * 1000:.1e} mm ({'within' if s.target_error < 1e-3 else 'NOT within'} 1 mm).")
    return P


def main():
    fig7()
    # Fig. 8a: ping-pong ball, 2/3 m r^2 (thin spherical shell); 33 frames = 0.214 s before t = 0
    fig8("fig8a_pingpong", "Fig. 8a: ping-pong ball", (0.038, 2.262), (0.086, -3.276), 0.4825, "circle",
         0.0027, 2.0 / 3.0 * 0.0027 * 0.02**2, 0.777, (2.553, 1.016), 0.45, Vx=-3.0, root="steep",
         first_frame=-0.214)
    # Fig. 8b: cork hexagon; the first frame is 0.449 s before t = 0 and shows rotation 0
    m, sigma = 0.086, 0.0000969
    R_exact = float(np.sqrt(12.0 * sigma / (5.0 * m)))
    R = 0.052  # the file's circumradius: 5/12 m R^2 = 9.689e-5, the printed 9.69e-5 to 0.01 %
    theta = (-0.052, 2.163)
    n = bat_normal(theta)
    # omega such that vertex k = 2 (body angle 2 pi / 3) points along -n at the hit
    angle_hit = np.mod(np.arctan2(-n[1], -n[0]) - 2.0 * np.pi / 3.0, 2.0 * np.pi)
    omega = angle_hit / (0.3 + 0.449)
    print(f"\nFig. 8b hexagon: R = sqrt(12 sigma / (5 m)) = {R_exact:.6f} m, used as R = {R} "
          f"(5/12 m R^2 = {5 / 12 * m * R**2:.4e}); vertices R (cos k pi/3, sin k pi/3), k = 0..5:")
    print("  vertices = [" + ", ".join(f"[{R * np.cos(k * np.pi / 3):.9f}, {R * np.sin(k * np.pi / 3):.9f}]"
                                      for k in range(6)) + "]")
    print(f"Vertex 2 points along -n at rotation "
          f"{angle_hit:.6f} at the hit, reached from 0 in the first frame (t = -0.449) at omega = {omega:.9f}.")
    fig8("fig8b_hexagon", "Fig. 8b: cork hexagon", theta, (-0.352, -4.769), 0.4825, "hexagon", m, sigma, 0.39,
         (2.286, -0.495), 0.3, Vx=-3.5, root="steep", first_frame=-0.449, omega=omega, hexagon_R=R)


if __name__ == "__main__":
    main()
