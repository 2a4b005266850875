"""The ``ruckig`` swing generator: jerk-limited, arriving exactly at the hit time (Ruckig).

From rest at the initial pose to the hit state (theta, theta_dot, zero acceleration) under the
arm's velocity, acceleration and jerk limits. Ruckig's time-optimal duration D must fit the
budget t_hit - tau_p; Ruckig is then asked for exactly the budget (the gentlest swing that
arrives on time: it starts the moment planning ends) and its returned duration is checked,
because it can silently return another (docs/model.md, sec. 9). The same module brakes the
arm after the impact (:func:`ruckig_brake`) and re-targets a running swing
(:func:`ruckig_retarget`, the closed loop's re-planning). Not in the paper: its swing of
Sec. III-D, (27), steps the acceleration; the jerk-limited (29) of docs/model.md, sec. 6 leaves
room for this one.
"""

from __future__ import annotations

import numpy as np

from bat_opt.model.constants import CONSTRAINT_TOL
from bat_opt.plan import Plan
from bat_opt.trajectory.base import Limits, Segment, SwingResult, register_generator

#: Ruckig's returned duration must equal the requested one this closely [s]
DURATION_TOL = 1e-9


class RuckigSegment(Segment):
    """A Ruckig trajectory started at planning time ``start``."""

    def __init__(self, start, trajectory, name="ruckig"):
        super().__init__(start, trajectory.duration)
        self._traj, self.name = trajectory, name

    def sample(self, t):
        """(q [rad], dq [rad/s], ddq [rad/s^2]), each (len(t), 2), at planning times t [s], from
        Ruckig's ``Trajectory.at_time`` one time at a time (clipped to the segment)."""
        out = np.empty((3, len(t), 2))
        for k, tk in enumerate(np.clip(np.asarray(t) - self.start, 0.0, self.duration)):
            p, v, a = self._traj.at_time(float(tk))
            out[0, k], out[1, k], out[2, k] = p, v, a
        return out[0], out[1], out[2]


def ruckig_input(q0, v0, a0, limits: Limits, interface="position", target=None):
    """Ruckig's InputParameter for two joints from (q0 [rad], v0 [rad/s], a0 [rad/s^2]) under
    ``limits``: to ``target`` = (q [rad], v [rad/s]) at zero acceleration (position interface) or
    braking to rest (``interface="velocity"``)."""
    from ruckig import ControlInterface, InputParameter

    inp = InputParameter(2)
    inp.current_position, inp.current_velocity, inp.current_acceleration = list(q0), list(v0), list(a0)
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = list(limits.velocity), list(limits.acceleration), list(limits.jerk)
    if interface == "velocity":
        from ruckig import Synchronization

        inp.control_interface = ControlInterface.Velocity
        inp.target_velocity, inp.target_acceleration = [0.0, 0.0], [0.0, 0.0]
        # each joint brakes as fast as it can: time-synchronised braking would stretch the
        # faster joint's brake and carry it further than braking_distance says
        inp.synchronization = Synchronization.No
    else:
        (qt, vt) = target
        inp.target_position, inp.target_velocity, inp.target_acceleration = list(qt), list(vt), [0.0, 0.0]
    return inp


def ruckig_calculate(inp):
    """(trajectory, "") or (None, why): Ruckig's answer, its errors as a message."""
    from ruckig import Result, Ruckig, RuckigError, Trajectory

    traj = Trajectory(2)
    try:
        result = Ruckig(2).calculate(inp, traj)
    except RuckigError as e:
        return None, f"Ruckig rejected the input: {e}"
    if result not in (Result.Working, Result.Finished):
        return None, f"Ruckig: {result}"
    return traj, ""


# the time-optimal jerk-limited swing needs the jerk ramps in (29)
@register_generator("ruckig", follows="jerk-limited")
def ruckig_swing(problem, plan: Plan, limits: Limits) -> SwingResult:
    """From rest at the initial pose to (theta, theta_dot, zero acceleration), jerk-limited,
    arriving exactly at the hit time (see the module docstring)."""
    q0 = problem.task.initial_pose
    budget = problem.swing_budget(plan.t_hit)
    inp = ruckig_input(q0, (0.0, 0.0), (0.0, 0.0), limits, target=(plan.theta, plan.theta_dot))
    traj, why = ruckig_calculate(inp)
    if traj is None:
        return SwingResult(False, "ruckig", why, budget=budget)
    D = traj.duration
    # plans on the edge of (30) (every minimum-energy plan of an NLP) meet it to the solver's
    # tolerance, so a swing that is longer by less than CONSTRAINT_TOL seconds still fits
    if D > budget + CONSTRAINT_TOL:
        return SwingResult(False, "ruckig", f"the time-optimal jerk-limited swing takes {D:.6f} s, "
                           f"longer than the {budget:.6f} s the hit time leaves (t_hit - tau_p); plan with "
                           f"[model] swing = \"jerk-limited\" (or --swing-model jerk-limited) to leave room "
                           f"for the jerk ramps", time_optimal=D, budget=budget)
    want = max(budget, D)
    inp.minimum_duration = want
    traj2, why = ruckig_calculate(inp)
    if traj2 is None or abs(traj2.duration - want) > DURATION_TOL:
        # Ruckig returned another duration (it can, silently): fall back to the time-optimal
        # swing, started so that it ends at the hit
        return SwingResult(True, "ruckig", f"minimum_duration {want:.4f} s not honoured "
                           f"({why or traj2.duration}); time-optimal swing started late",
                           RuckigSegment(plan.t_hit - D, traj), D, budget)
    return SwingResult(True, "ruckig", "", RuckigSegment(plan.t_hit - want, traj2), D, budget)


def ruckig_brake(t_start: float, theta, theta_dot, limits: Limits):
    """Brake each joint to rest from (theta [rad], theta_dot [rad/s]) at planning time ``t_start``
    [s] and zero acceleration, time-optimally and
    without time synchronisation (:func:`bat_opt.model.braking.braking_distance` is its
    closed form): (RuckigSegment named "follow-through", "") or (None, why)."""
    inp = ruckig_input(theta, theta_dot, (0.0, 0.0), limits, interface="velocity")
    traj, why = ruckig_calculate(inp)
    if traj is None:
        return None, why
    return RuckigSegment(t_start, traj, name="follow-through"), ""


def ruckig_retarget(t_switch: float, state, target, t_hit: float, limits: Limits) -> RuckigSegment | None:
    """A swing from ``state`` = (q [rad], dq [rad/s], ddq [rad/s^2]) at planning time
    ``t_switch`` [s] that reaches ``target`` = (theta [rad], theta_dot [rad/s]) exactly at
    ``t_hit`` [s], or None when Ruckig cannot arrive on time."""
    q, dq, ddq = state
    inp = ruckig_input(q, dq, ddq, limits, target=target)
    inp.minimum_duration = t_hit - t_switch
    traj, _ = ruckig_calculate(inp)
    if traj is None or abs(traj.duration - (t_hit - t_switch)) > DURATION_TOL:
        return None
    return RuckigSegment(t_switch, traj)
