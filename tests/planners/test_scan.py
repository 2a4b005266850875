"""The discretised scan's choice of hit time, against brute force over the hit-time grid.

The grid is built here, not by bat_opt.candidates.scan_times (which it checks): every multiple k dt
of the time step from the first one at or after tau_p + dt (Algorithm 1 starts one step after
planning ends) at which the object's centre is within the problem's reach radius of J1, the
distance evaluated at each multiple. Every grid time is planned on its own
(bat_opt.planners.discretised.plan(P, hit_time=t), one hit time, min_feasible = 1, which reports
how many feasible states that hit time has). From those per-time plans, written out here:

* policy "earliest" (Algorithm 1) must hit at the first grid time whose plan exists with at
  least P.planner.min_feasible feasible states, with that time's plan;
* policy "min-energy" must return the lowest energy of those per-time plans, at its hit time.
"""

import numpy as np
import pytest

from bat_opt import default_problem, load_problem
from bat_opt.candidates import scan_times
from bat_opt.plan import Status
from bat_opt.planners import discretised

from conftest import EXAMPLES

PROBLEMS = {
    "default": default_problem(),
    "fig8b_hexagon": load_problem(EXAMPLES / "fig8b_hexagon.toml").with_task(hit_time=None),
    "capsule": load_problem(EXAMPLES / "capsule.toml").with_task(hit_time=None),
}
MIN_FEASIBLE = (1, 2, 3)


def grid_times(P, horizon=3.0):
    """The hit-time grid of the scan, by brute force: the multiples k dt [s] with k dt >= tau_p + dt
    at which the centre of P's flight is within P.reach_radius of J1 (each multiple tested; no
    bisection, no window)."""
    dt = P.planner.time_step
    t = dt * np.arange(int(horizon / dt) + 1)
    x, y = (np.asarray(v) for v in P.flight.at(t)[:2])
    keep = (t >= P.task.planning_latency + dt - 1e-12) & (np.hypot(x, y) <= P.reach_radius)
    return t[keep]


def _in_reach_from_the_start():
    """The default problem with its throw started where it is at 0.35 s (inside the bat's reach at
    t = 0, so the scan's start is set by tau_p, not by the reach window)."""
    from bat_opt.model.flight import FreeFlight

    P = default_problem()
    return P.with_flight(FreeFlight.through(P.flight.at(0.35), 0.0, P.model.gravity))


GRID_PROBLEMS = {**PROBLEMS, "in reach at t = 0": _in_reach_from_the_start()}


@pytest.mark.parametrize("name", GRID_PROBLEMS)
def test_scan_times_are_the_brute_force_grid(name):
    """Bug caught: the scan dropping its last hit time (an off-by-one in the count of grid times),
    starting one step late or early, or leaving the whole-step grid. scan_times against the grid
    of every multiple of the time step inside the reach disc (grid_times), and the grid is one
    interval of consecutive multiples (so a window is the right description of it). One throw is
    inside reach from t = 0, where the first hit time is tau_p + dt (Algorithm 1), not tau_p."""
    P = GRID_PROBLEMS[name]
    want = grid_times(P)
    got, window = scan_times(P)
    assert window is not None and len(want) > 10
    assert len(got) == len(want), (got[[0, -1]], want[[0, -1]])
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.diff(want), P.planner.time_step, rtol=1e-9)


@pytest.fixture(scope="module")
def per_time():
    """name -> (grid times, per-time plans with min_feasible = 1), on the brute-force grid."""
    out = {}
    for name, P in PROBLEMS.items():
        times = grid_times(P)
        assert len(times) > 10
        one = P.with_settings(min_feasible=1)
        plans = [discretised.plan(one, hit_time=float(t)) for t in times]
        assert not any(p.status is Status.CHECK_FAILED for p in plans), name
        out[name] = (times, plans)
    return out


@pytest.mark.parametrize("m", MIN_FEASIBLE)
@pytest.mark.parametrize("name", PROBLEMS)
def test_earliest_and_min_energy_scans_against_brute_force(per_time, name, m):
    """Bug caught: the feasible-count test of the scan written with '>' for '>=' (a hit time with
    exactly min_feasible feasible states skipped), or an off-by-one in the first usable hit time,
    or a min-energy scan that keeps a chunk's optimum instead of the scan's.

    The scan uses min_feasible = m; the brute force keeps the grid times whose own plan exists
    and reports at least m feasible states."""
    P = PROBLEMS[name].with_settings(min_feasible=m)
    times, plans = per_time[name]
    usable = [k for k, p in enumerate(plans) if p.ok and p.feasible_states >= m]
    early = discretised.plan(P, policy="earliest")
    low = discretised.plan(P, policy="min-energy")
    if not usable:
        # (fig8b_hexagon has at most 2 feasible states at any hit time): no plan, and not a
        # plan that failed its checks
        for plan in (early, low):
            assert not plan.ok and plan.status is not Status.CHECK_FAILED, plan.status
        return

    first = usable[0]
    assert early.ok
    assert early.t_hit == pytest.approx(float(times[first]), abs=1e-12), (early.t_hit, times[first])
    assert early.feasible_states == plans[first].feasible_states
    assert early.energy == pytest.approx(plans[first].energy, rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(early.theta, plans[first].theta, atol=1e-12)
    np.testing.assert_allclose(early.theta_dot, plans[first].theta_dot, atol=1e-12)
    assert early.hit_times_scanned == first + 1

    energies = np.array([plans[k].energy for k in usable])
    best = usable[int(np.argmin(energies))]
    assert low.ok
    assert low.energy == pytest.approx(energies.min(), rel=1e-9, abs=1e-12)
    assert low.t_hit == pytest.approx(float(times[best]), abs=1e-12)
    assert low.feasible_states == plans[best].feasible_states >= m


def test_the_grid_exercises_the_threshold(per_time):
    """Bug caught: the feasible-count test written with '>' (then no hit time reports exactly one
    feasible state). Guard for the test above (it can only tell '>' from '>=' where a usable hit time has
    exactly min_feasible feasible states): for each min_feasible the first usable hit time of at
    least one of the problems has exactly that many, and some hit times have fewer (so the
    threshold moves the earliest hit time)."""
    for m in MIN_FEASIBLE:
        exact = []
        for name, (times, plans) in per_time.items():
            usable = [k for k, p in enumerate(plans) if p.ok and p.feasible_states >= m]
            exact.append(bool(usable) and plans[usable[0]].feasible_states == m)
        assert any(exact), m
    counts = [p.feasible_states for _, plans in per_time.values() for p in plans if p.ok]
    assert min(counts) == 1


def test_each_elimination_count_is_the_condition_it_names():
    """Bug caught: the scan's counts for "(18) bat length" and "Theta_2" swapped (in the IK's
    codes or in the mapping of codes to names): every elimination count of a failed plan's reason
    would name the wrong condition. Over the default problem's scan both remove configurations;
    with a bat from J2 on that reaches 3 m (l2 = 0, lb = 3: every point of link 2's line within the
    arm's reach is on the bat) "(18) bat length" removes none, and with Theta_2 = [-3.2, 3.2] (longer
    than 2 pi: every elbow angle has a representative) "Theta_2" removes none; the conditions
    before them are unchanged."""
    from dataclasses import replace

    from bat_opt.candidates import evaluate

    P = default_problem()
    times, _ = scan_times(P)

    def counts(Q):
        return {k: int(np.sum(v)) for k, v in evaluate(Q, times, velocities=False).removed.items()}

    base = counts(P)
    assert base["(18) bat length"] > 100 and base["Theta_2"] > 100, base
    long_bat = counts(replace(P, arm=replace(P.arm, l2=0.0, lb=3.0)))
    wide = counts(replace(P, arm=replace(P.arm, theta2_range=(-3.2, 3.2))))
    assert long_bat["(18) bat length"] == 0 and long_bat["Theta_2"] > 0, long_bat
    assert wide["Theta_2"] == 0 and wide["(18) bat length"] == base["(18) bat length"], wide
    for name in ("(19) reachability", "(14) v_bn > v_on, flight time > 0", "Theta_1"):
        assert long_bat[name] == wide[name] == base[name], name


@pytest.mark.parametrize("name", GRID_PROBLEMS)
def test_the_reach_window_is_where_the_centre_crosses_the_reach_circle(name):
    """Bug caught: a reach window whose ends are off by up to a sampling step (the exit bisected
    between two samples inside the disc, the entry one step late), which moves the scan's last hit
    time whenever the time step is not a multiple of the sampling step, and the "leaves reach at"
    time of a failed plan. Reference: the times where |c(t)| - R changes sign on a 1e-4 s grid of
    the flight, each refined by brentq to 1e-13 s; the window must be the first and last of them
    (or t = 0 when the flight starts inside) to 1e-9 s."""
    from scipy.optimize import brentq

    P = GRID_PROBLEMS[name]
    R = P.reach_radius
    f = lambda t: float(np.hypot(*(np.asarray(v) for v in P.flight.at(t)[:2]))) - R
    t = np.arange(0.0, 3.0, 1e-4)
    d = np.hypot(*(np.asarray(v) for v in P.flight.at(t)[:2])) - R
    k = np.flatnonzero(np.sign(d[:-1]) != np.sign(d[1:]))
    roots = [brentq(f, t[i], t[i + 1], xtol=1e-13) for i in k]
    want_in = 0.0 if d[0] <= 0 else roots[0]
    want_out = roots[-1]
    t_in, t_out = P.reach_window()
    assert t_in == pytest.approx(want_in, abs=1e-9) and t_out == pytest.approx(want_out, abs=1e-9)


def _frictionless_problems():
    from bat_opt.model.flight import FreeFlight

    P = default_problem()
    out = dict(PROBLEMS)
    out.update({n: load_problem(EXAMPLES / f"{n}.toml").with_task(hit_time=None) for n in ("fig7_polygon", "fig8a_pingpong")})
    # thrown away from the robot, past it: many roots of (12) ask the bat to pull (c < 0)
    for v in ((2.0, 3.0), (4.0, 2.0)):
        out[f"outgoing {v}"] = P.with_flight(FreeFlight((-0.4, 0.3), v, 0.0, 5.0, P.model.gravity))
    return out


ACCOUNTED = _frictionless_problems()


@pytest.mark.parametrize("name", ACCOUNTED)
def test_every_contact_and_configuration_is_accounted_for_once(name):
    """Bug caught: a removal counted under two conditions (the (19) count taken over every contact,
    n_x failures included) or under none: the counts of the contact conditions and the contacts
    that pass (14) add up to every contact sample, and the configuration counts and the poses
    that exist add up to two configurations (20) per passing contact. Problems where n_x > 0
    removes contacts (the polygons' vertex normals) and where it removes none."""
    from bat_opt.candidates import evaluate

    P = ACCOUNTED[name]
    times, _ = scan_times(P)
    st = evaluate(P, times, velocities=False)
    r = {k: int(np.sum(v)) for k, v in st.removed.items()}
    passing = st.contacts * len(times) - sum(r[k] for k in ("n_x > 0", "(19) reachability", "(13) real root of (12)",
                                                          "(14) v_bn > v_on, flight time > 0"))
    poses = len({(int(a), float(b), float(c), float(d), float(e), int(f)) for a, b, c, d, e, f in
                 zip(st.ti, st.px, st.py, st.nx, st.ny, st.config)})
    assert passing > 0 and poses > 0
    assert r["Theta_1"] + r["(18) bat length"] + r["Theta_2"] + poses == 2 * passing, (r, poses, passing)


@pytest.mark.parametrize("name", [n for n in ACCOUNTED if n.startswith("outgoing")])
def test_no_state_asks_the_bat_to_pull(name):
    """Bug caught: condition (14) dropped from the roots of (12) (c > 0, i.e. v_bn > v_on): a root
    with c < 0 and a positive flight time is an impulse that pulls the object, which a bat cannot
    give. On throws moving away from the robot many roots are such (counted here on the hand
    quadratic of (12)); every state the scan keeps has c > 0 and v_bn - v_on > 0 with v_on =
    n . (V + omega r_perp) from the throw, and the plan, if any, verifies."""
    from bat_opt.candidates import evaluate

    P = ACCOUNTED[name]
    times, _ = scan_times(P)
    st = evaluate(P, times)
    assert len(st.theta1) > 0
    t = times[st.ti]
    (x0, y0), (vx0, vy0), w, g = P.flight.position, P.flight.velocity, P.flight.angular_velocity, P.model.gravity
    Vx, Vy = vx0 + 0 * t, vy0 - g * t
    v_on = st.nx * (Vx - w * st.ry) + st.ny * (Vy + w * st.rx)
    assert np.all(st.c > 0) and np.all(st.v_bn - v_on > 0)
    # the guard: this throw offers pulling roots. (12) along n, A c^2 + B c + C = 0, written out
    # for every sampled contact within (19)
    t = times[:, None]
    x, y, phi = x0 + vx0 * t, y0 + vy0 * t - 0.5 * g * t * t, P.flight.angle + w * t
    rx, ry, nx, ny, _ = P.object.shape.contacts(phi[:, 0], P.planner.samples, P.planner.vertex_normals)
    Vx, Vy = vx0 + 0 * t, vy0 - g * t
    qx, qy = P.task.target[0] - x, P.task.target[1] - y
    nq, Vq = nx * qy - ny * qx, Vx * qy - Vy * qx
    A, B, C = nx * nq, nx * Vq + Vx * nq, Vx * Vq + 0.5 * g * qx * qx
    D = B * B - 4 * A * C
    reach = (nx > 0) & (np.abs(nx * (x + rx) + ny * (y + ry)) <= P.arm.l1) & (D >= 0)
    pulls = 0
    for sign in (1.0, -1.0):
        c = (-B + sign * np.sqrt(np.where(reach, D, 0.0))) / (2 * A)
        pulls += int(np.sum(reach & (c < 0) & (qx / (Vx + c * nx) > 0)))
    assert pulls > 100, pulls
    plan = discretised.plan(P)
    assert plan.status is not Status.CHECK_FAILED, plan.reason
