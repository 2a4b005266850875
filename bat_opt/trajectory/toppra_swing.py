"""The ``toppra`` swing generator: time-optimal along a joint-space path (TOPP-RA).

Not in the paper, whose swing (Sec. III-D, (27)) is a fixed acceleration profile: this one
reaches the same hit state within the same budget (30), under torque limits as well.

The swing goes from rest at the initial pose q0 to the plan's hit state (theta, theta_dot). The
*path* is a cubic q(s), s in [0, T] (s has the units of time: for a good T the swing runs at
about s_dot = 1), with

    q(0) = q0,  q''(0) = 0 (natural start: the start tangent is free),  q(T) = theta,
    q'(T) = theta_dot,

so that s_dot = 1 at the end gives exactly the hit velocity. TOPP-RA (``toppra``, docs/model.md, sec. 9)
then finds the fastest s(t) from s_dot = 0 to s_dot = 1 (``compute_trajectory(sd_start=0,
sd_end=1)``: this is what imposes the final joint velocity) under

- joint velocity limits |q_k_dot| <= Omega_k,
- joint acceleration limits |q_k_ddot| <= Phi_k,
- joint torque limits |tau_k| <= tau_max_k, tau = the rigid two-link inverse dynamics of
  :func:`bat_opt.model.arm.inverse_dynamics` (the model of the impact), through
  :class:`toppra.constraint.JointTorqueConstraint` with the interpolation discretisation;

and ``ParametrizeConstAccel`` turns it into a trajectory whose path acceleration s_ddot is
constant between grid points (so the joint acceleration is piecewise smooth with steps at the grid
points: TOPP-RA has no jerk limit, ``jerk_limited = False``).

The geometric path depends on T (the start tangent is (3 (theta - q0) / T - theta_dot) / 2 and
the end curvature 3 (theta_dot T - (theta - q0)) / T^2): a small T bends the path hard just
before the hit (with s_dot = 1 imposed there, the end acceleration can become infeasible:
``FailUncontrollable``), a large one makes it wind back first (slow). T is therefore chosen from
a few multiples of the 1-D time-optimal swing of the slowest joint (:func:`joint_time_bound`, a
lower bound on any swing under the velocity and acceleration limits): the fastest of them wins.

TOPP-RA enforces the constraints at the grid points only (both ends of every grid interval with
the interpolation scheme); between them the sampled values can exceed a limit slightly, most
just before the hit, where the path bends most, and less on a finer grid. All three limits are
therefore tightened by :data:`MARGIN`, the velocity limit never below the hit speed (which must
be reached), so that the swing sampled at any rate stays within the true limits; only a hit
speed within about MARGIN of Omega can show the overshoot (the tests hold it there).
:data:`GRID_POINTS` trades the time of a TOPP-RA call against the accuracy of the duration and
the size of the between-grid overshoot (tests/trajectory/test_toppra_swing.py holds the
overshoot inside MARGIN).

The result is a :class:`bat_opt.trajectory.base.SwingResult`; a planning failure (hit speed beyond
Omega, TOPP-RA's return code, a swing longer than the budget t_hit - tau_p) is a result with
``ok=False`` and a message, never an exception.
"""

from __future__ import annotations

import functools
import logging
import math
import time

import numpy as np

from bat_opt.model import arm as A
from bat_opt.trajectory.base import LIMIT_RTOL, Segment, SwingResult, register_generator

#: TOPP-RA grid intervals on [0, T]: fine enough that the duration is close to a much finer
#: grid's and the between-grid overshoot stays inside MARGIN; a finer grid costs time per call
GRID_POINTS = 100
#: the velocity (not below the hit speed), acceleration and torque limits given to TOPP-RA are
#: this fraction below the true ones: room for the between-grid overshoot
MARGIN = 1e-3
#: path time scales T tried in this order, as multiples of the slowest joint's 1-D time-optimal
#: swing (the scales that usually win come first, so that NEAR_OPTIMAL stops the search early)
TIME_SCALE_FACTORS = (0.7, 1.0, 0.5, 0.35, 1.4)
#: stop trying time scales once a swing fits the budget and is this close to the lower bound
NEAR_OPTIMAL = 5e-3
#: the end state of the returned trajectory must match the hit state this closely
END_TOL = 1e-6

_log = logging.getLogger("toppra")


def joint_time_bound(d, v, vmax, amax) -> float:
    """Shortest time [s] for one joint from rest to displacement d [rad] at rate v [rad/s],
    |rate| <= vmax [rad/s] and |acceleration| <= amax [rad/s^2] (no jerk limit, nothing else);
    inf if |v| > vmax."""
    d, v, vmax, amax = float(d), float(v), float(vmax), float(amax)
    if abs(v) > vmax:
        return math.inf
    if v < 0 or (v == 0 and d < 0):
        d, v = -d, -v

    def rest_to_rest(x):
        return 2.0 * math.sqrt(x / amax) if math.sqrt(x * amax) <= vmax else x / vmax + vmax / amax

    if d >= v * v / (2.0 * amax):
        # accelerate to a peak w, decelerate to v (or cruise at vmax in between)
        w = math.sqrt((2.0 * amax * d + v * v) / 2.0)
        if w <= vmax:
            return w / amax + (w - v) / amax
        return (2.0 * vmax - v) / amax + (d - (2.0 * vmax**2 - v * v) / (2.0 * amax)) / vmax
    # overshoots otherwise: wind back to d - v^2 / 2a, stop, then accelerate to v
    return rest_to_rest(v * v / (2.0 * amax) - d) + v / amax


class ToppraSegment(Segment):
    """The TOPP-RA swing started at planning time ``start``: the path q(s) and TOPP-RA's path
    velocities s_dot_i at the grid points s_i, with s_ddot constant in between (toppra's
    ``ParametrizeConstAccel``, evaluated here for all sample times at once; ``trajectory`` is
    toppra's own object for the same parametrisation)."""

    name = "toppra"
    jerk_limited = False

    def __init__(self, start, path, gridpoints, sd, time_scale: float = math.nan, lower_bound: float = math.nan,
                 trajectory=None):
        self.path, self.trajectory = path, trajectory
        self.ss, self.sd = np.asarray(gridpoints, float), np.asarray(sd, float)
        ds = np.diff(self.ss)
        self.ts = np.concatenate(([0.0], np.cumsum(2.0 * ds / (self.sd[:-1] + self.sd[1:]))))
        self.us = (self.sd[1:] ** 2 - self.sd[:-1] ** 2) / (2.0 * ds)
        super().__init__(start, float(self.ts[-1]))
        #: the path's time scale T and grid intervals
        self.time_scale, self.grid_points = float(time_scale), len(ds)
        #: the slowest joint's 1-D time-optimal swing (no swing can be shorter) [s]
        self.lower_bound = float(lower_bound)

    def path_state(self, t):
        """(s [s], s_dot [-], s_ddot [1/s]) at planning times t [s] (clipped to the segment), each
        of shape (len(t),)."""
        tau = np.clip(np.asarray(t, float).reshape(-1) - self.start, 0.0, self.duration)
        i = np.clip(np.searchsorted(self.ts, tau, side="right") - 1, 0, len(self.us) - 1)
        dt, u = tau - self.ts[i], self.us[i]
        return self.ss[i] + dt * self.sd[i] + 0.5 * dt * dt * u, self.sd[i] + dt * u, u

    def sample(self, t):
        """(q [rad], dq [rad/s], ddq [rad/s^2]), each (len(t), 2), at planning times t [s]: the
        path q(s) at :meth:`path_state`'s s(t) by the chain rule, dq = q' s_dot and
        ddq = q'' s_dot^2 + q' s_ddot (vectorised; toppra's own trajectory is not evaluated)."""
        s, sd, u = self.path_state(t)
        if len(s) == 0:
            z = np.zeros((0, 2))
            return z, z.copy(), z.copy()
        p1 = self.path(s, 1)
        return self.path(s, 0), p1 * sd[:, None], self.path(s, 2) * (sd * sd)[:, None] + p1 * u[:, None]


def hit_path(q0, theta, theta_dot, T):
    """The cubic path on [0, T] (T [s]), a toppra SplineInterpolator: q(0) = q0, q''(0) = 0,
    q(T) = theta [rad], q'(T) = theta_dot [rad/s]."""
    import toppra as ta

    return ta.SplineInterpolator([0.0, float(T)], np.array([q0, theta], float),
                                 bc_type=((2, np.zeros(2)), (1, np.asarray(theta_dot, float))))


@functools.lru_cache(maxsize=None)
def _torque_constraint_class():
    import toppra.constraint as tc

    class RigidArmTorqueConstraint(tc.JointTorqueConstraint):
        """:class:`toppra.constraint.JointTorqueConstraint` for the rigid two-link arm.

        ``inv_dyn(q, qd, qdd) -> tau`` (arrays of shape (2,)) is toppra's convention; the
        coefficients a(s) = inv_dyn(q, 0, q') - c, b(s) = inv_dyn(q, q', q'') - c,
        c(s) = inv_dyn(q, 0, 0) (tau = a s_ddot + b s_dot^2 + c) are computed here for all grid
        points in one numpy call instead of toppra's loop of 3 (N + 1) calls: the same numbers
        (the model is quadratic in the rates and has no friction)."""

        def __init__(self, arm, gravity, tau_lim, discretization_scheme):
            self.arm, self.gravity = arm, float(gravity)
            super().__init__(self.inv_dyn, tau_lim, np.zeros(len(tau_lim)), discretization_scheme=discretization_scheme)

        def inv_dyn(self, q, qd, qdd):
            """Torques [N m] of :func:`bat_opt.model.arm.inverse_dynamics` for q [rad], qd [rad/s],
            qdd [rad/s^2] with the joints on the last axis (any leading shape)."""
            q, qd, qdd = (np.asarray(x, float) for x in (q, qd, qdd))
            return np.stack(A.inverse_dynamics(self.arm, q[..., 0], q[..., 1], qd[..., 0], qd[..., 1],
                                               qdd[..., 0], qdd[..., 1], self.gravity), axis=-1)

        def compute_constraint_params(self, path, gridpoints):
            """toppra's (a, b, c, F, g, None, None) at ``gridpoints``, with a, b, c from three
            vectorised :meth:`inv_dyn` calls and F, g bounding tau by tau_lim; converted to the
            interpolation scheme unless the constraint uses collocation."""
            from toppra.constraint.linear_constraint import canlinear_colloc_to_interpolate

            if path.dof != self.get_dof():
                raise ValueError(f"Wrong dimension: constraint dof ({self.get_dof()}) not equal to path dof ({path.dof})")
            gridpoints = np.asarray(gridpoints, float)
            p, ps, pss = path(gridpoints, 0), path(gridpoints, 1), path(gridpoints, 2)
            zero = np.zeros_like(p)
            c = self.inv_dyn(p, zero, zero)
            a = self.inv_dyn(p, zero, ps) - c
            b = self.inv_dyn(p, ps, pss) - c
            c = c + self.fs_coef * np.sign(ps)
            dof = self.dof
            F = np.vstack((np.eye(dof), -np.eye(dof)))
            g = np.concatenate((self.tau_lim[:, 1], -self.tau_lim[:, 0]))
            if self.discretization_type == tc.DiscretizationType.Collocation:
                return a, b, c, F, g, None, None
            return canlinear_colloc_to_interpolate(a, b, c, F, g, None, None, gridpoints, identical=True)

    return RigidArmTorqueConstraint


def swing_constraints(problem, limits, theta_dot, margin: float = MARGIN):
    """TOPP-RA constraints: velocity [rad/s], acceleration [rad/s^2] and torque [N m] limits,
    tightened by the fraction ``margin`` (the velocity limits not below |theta_dot|), each built
    from (dof, 2) [lower, upper] arrays; a list of three toppra constraints."""
    import toppra.constraint as tc

    interp = tc.DiscretizationType.Interpolation
    # the hit speed itself must stay feasible at s_dot = 1 (1e-12: the spline's end tangent is
    # theta_dot only to round-off)
    v = np.maximum(np.asarray(limits.velocity, float) * (1.0 - margin),
                   np.abs(np.asarray(theta_dot, float)) * (1.0 + 1e-12))
    a = np.asarray(limits.acceleration, float) * (1.0 - margin)
    tq = np.asarray(limits.torque, float) * (1.0 - margin)
    return [tc.JointVelocityConstraint(np.c_[-v, v]),
            tc.JointAccelerationConstraint(np.c_[-a, a], discretization_scheme=interp),
            _torque_constraint_class()(problem.arm, problem.model.gravity, np.c_[-tq, tq], interp)]


def parametrize(path, constraints, grid_points: int = GRID_POINTS):
    """TOPP-RA on ``path`` from s_dot = 0 to s_dot = 1 on a uniform grid of ``grid_points``
    intervals: (toppra's trajectory or None, its ParameterizationData: return_code, gridpoints,
    sd_vec)."""
    import toppra.algorithm as algo

    T = float(path.path_interval[1])
    inst = algo.TOPPRA(constraints, path, gridpoints=np.linspace(0.0, T, int(grid_points) + 1),
                       parametrizer="ParametrizeConstAccel", solver_wrapper="seidel")
    level = _log.level
    _log.setLevel(logging.ERROR)   # toppra logs a warning for every infeasible instance
    try:
        traj = inst.compute_trajectory(sd_start=0.0, sd_end=1.0)
    finally:
        _log.setLevel(level)
    return traj, inst.problem_data


@register_generator("toppra")
def toppra_swing(problem, plan, limits, *, grid_points: int = GRID_POINTS, margin: float = MARGIN,
                 time_scales=None) -> SwingResult:
    """The time-optimal swing along :func:`hit_path` from rest at the initial pose to the hit
    state, started at t_hit - D so that it ends at the hit (rest before).

    ``time_scales``: the path time scales T to try (default: :data:`TIME_SCALE_FACTORS` times
    the slowest joint's :func:`joint_time_bound`); the shortest swing wins. Returns a failed
    SwingResult (never raises) if the hit speed is beyond Omega, if TOPP-RA finds no swing for
    any T, if the trajectory misses the hit state, or if D exceeds the budget t_hit - tau_p.
    """
    q0 = np.asarray(problem.task.initial_pose, float)
    budget = float(problem.swing_budget(plan.t_hit))

    def fail(message, D=math.nan):
        return SwingResult(False, "toppra", message, time_optimal=D, budget=budget)

    if not plan.ok:
        return fail(f"the plan has no hit: {plan.reason}")
    theta, theta_dot = np.asarray(plan.theta, float), np.asarray(plan.theta_dot, float)
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(theta_dot)) and math.isfinite(budget)):
        return fail("the plan's hit state or hit time is not finite")
    vlim = np.asarray(limits.velocity, float)
    for k in range(2):
        if abs(theta_dot[k]) > vlim[k] * (1.0 + LIMIT_RTOL):
            return fail(f"the hit rate of joint {k + 1}, {theta_dot[k]:.4f} rad/s, is beyond its velocity limit "
                        f"{vlim[k]} rad/s: no swing can reach it")
    if budget <= 0.0:
        return fail(f"no time to swing: the budget t_hit - tau_p = {budget:.4f} s")
    if not np.any(theta_dot) and np.allclose(theta, q0, rtol=0.0, atol=1e-12):
        return fail("the hit state is the initial pose at rest: there is no path to parametrise")

    try:
        import toppra.algorithm  # noqa: F401  (the first import is slow: not timed below)
        import toppra.constraint  # noqa: F401
    except ImportError as e:   # pragma: no cover - toppra is a dependency of this generator
        return fail(f"toppra is not installed: {e}")
    t_start = time.perf_counter()

    bound = max(joint_time_bound(theta[k] - q0[k], theta_dot[k], vlim[k] * (1.0 + LIMIT_RTOL),
                                 limits.acceleration[k]) for k in range(2))
    if time_scales is None:
        scale = bound if math.isfinite(bound) and bound > 1e-3 else max(budget, 1e-3)
        time_scales = [f * scale for f in TIME_SCALE_FACTORS]
    constraints = swing_constraints(problem, limits, theta_dot, margin)
    best, codes, calls = None, [], 0
    for T in time_scales:
        calls += 1
        try:
            path = hit_path(q0, theta, theta_dot, T)
            traj, data = parametrize(path, constraints, grid_points)
            code = data.return_code
        except Exception as e:   # toppra raises on badly conditioned input: report, do not raise
            traj, code = None, f"{type(e).__name__}: {e}"
        if traj is None:
            codes.append((T, getattr(code, "name", str(code))))
            continue
        seg = ToppraSegment(0.0, path, data.gridpoints, data.sd_vec, T, bound, traj)
        seg.start = plan.t_hit - seg.duration      # the swing ends at the hit
        end = _end_error(seg, theta, theta_dot)
        if end is not None:
            codes.append((T, end))
            continue
        if best is None or seg.duration < best.duration:
            best = seg
        D = best.duration
        if D <= bound * (1.0 + NEAR_OPTIMAL) and (D <= budget or bound > budget):
            break   # within NEAR_OPTIMAL of the lower bound: another T cannot change the answer
    elapsed = time.perf_counter() - t_start
    if best is None:
        tried = ", ".join(f"T = {T:.3f} s: {c}" for T, c in codes)
        return fail(f"TOPP-RA found no swing from rest to the hit state under the velocity, acceleration and "
                    f"torque limits ({tried}). FailUncontrollable means the hit velocity cannot be reached "
                    f"at s_dot = 1 along that path (e.g. the acceleration needed at the hit is beyond the limits)")
    seg = best
    T, D = seg.time_scale, seg.duration
    if D > budget + 1e-12:
        return fail(f"the time-optimal TOPP-RA swing (path time scale T = {T:.3f} s, {grid_points} grid intervals) "
                    f"takes {D:.4f} s, longer than the {budget:.4f} s the hit time leaves (t_hit - tau_p); no swing "
                    f"under the velocity and acceleration limits can take less than {bound:.4f} s", D)
    return SwingResult(True, "toppra", f"time-optimal along a cubic joint path (T = {T:.3f} s, {grid_points} grid "
                       f"intervals, limits tightened by {margin:.1%}; {calls} TOPP-RA call(s), {elapsed * 1e3:.1f} ms): "
                       f"{D:.4f} s, {D / bound - 1.0 if bound > 0 else math.inf:.2%} above the slowest joint's 1-D bound "
                       f"{bound:.4f} s; "
                       f"jerk unbounded (piecewise-constant path acceleration)", seg, D, budget)


def _end_error(seg: ToppraSegment, theta, theta_dot):
    """None if the segment ends in the hit state within END_TOL (and agrees with toppra's own
    trajectory object there), else what is wrong."""
    D = seg.duration
    if not (math.isfinite(D) and D > 0.0):
        return f"duration {D}"
    q, dq, _ = seg.sample([seg.end])
    ends = [(q[0], dq[0])]
    if seg.trajectory is not None:
        ends.append((np.asarray(seg.trajectory(D, 0), float), np.asarray(seg.trajectory(D, 1), float)))
    for q_end, v_end in ends:
        ep, ev = float(np.max(np.abs(q_end - theta))), float(np.max(np.abs(v_end - theta_dot)))
        if not (ep <= END_TOL and ev <= END_TOL):
            return f"ends {ep:.2e} rad / {ev:.2e} rad/s from the hit state"
    return None
