"""The result of every planner: one :class:`Plan` type with a :class:`Status` saying why.

"No feasible hit" is a normal answer (a status and a reason), not an exception. The discretised
planner and every NLP formulation return this type; a plan is a value:
:func:`bat_opt.verify.verify_plan` returns a new plan with the re-simulated fields filled in, or
demoted if it fails a check.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np


class Status(enum.Enum):
    """A plan's outcome: OK, or why it has no (valid) hit."""

    #: a feasible hit was found (and passed its checks)
    OK = "ok"
    #: the object never comes within reach of the bat (or is out of reach at the hit time)
    OUT_OF_REACH = "out_of_reach"
    #: the hit time leaves no time for the swing (hit_time <= tau_p), (30)
    NO_TIME = "no_time"
    #: no contact with n_x > 0 satisfies the reachability condition (19)
    UNREACHABLE = "unreachable"
    #: no reachable contact satisfies the task conditions (13), (14) with positive flight time
    TASK_CONDITION = "task_condition"
    #: no contact has an arm pose inside Theta_1, Theta_2 with the contact on the bat, (18)
    JOINT_RANGE = "joint_range"
    #: feasible poses exist, but no theta1_dot satisfies (26), (31) and Omega
    NO_FEASIBLE_VELOCITY = "no_feasible_velocity"
    #: with the follow-through constraint: no hit leaves the arm room to brake inside Theta
    FOLLOW_THROUGH = "follow_through"
    #: a numerical solver failed (NLP formulations)
    SOLVER_FAILED = "solver_failed"
    #: the plan failed its re-simulation or constraint check (see Plan.violations)
    CHECK_FAILED = "check_failed"

    @property
    def ok(self) -> bool:
        """Whether this is Status.OK."""
        return self is Status.OK


def json_value(v):
    """``v`` for JSON: non-finite floats become None (null), numpy scalars Python numbers,
    tuples lists, recursively through lists, tuples and dicts."""
    if isinstance(v, (np.floating, np.integer)):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, (list, tuple)):
        return [json_value(x) for x in v]
    if isinstance(v, dict):
        return {k: json_value(x) for k, x in v.items()}
    return v


@dataclass(frozen=True)
class Plan:
    """A planner's answer: the hit state x = (theta1, theta2, theta1_dot, theta2_dot) at t_hit
    with its swing timing, contact and predicted outcome, or a status and a reason (SI units)."""

    status: Status
    planner: str                #: the registered name of the planner that made it
    impact_model: str           #: "rigid" or "paper" (bat_opt.model.impact.IMPACT_MODELS)
    energy_model: str           #: "rigid" or "paper" (bat_opt.model.arm.ENERGY_MODELS)
    friction: float = 0.0       #: the Coulomb coefficient mu the plan was made for [-]
    reason: str = ""            #: why there is no hit (empty when ok)
    t_hit: float = math.nan     #: hit time tau_max after planning starts [s]
    theta: tuple[float, float] = (math.nan, math.nan)          #: joint angles at the hit [rad]
    theta_dot: tuple[float, float] = (math.nan, math.nan)      #: joint rates at the hit [rad/s]
    tau: float = math.nan       #: swing duration [s], (27)
    tau1: float = math.nan      #: joint 1 acceleration time [s]
    tau2: float = math.nan      #: joint 2 acceleration time [s]
    energy: float = math.nan    #: E at the hit [J], Sec. III-E
    contact_point: tuple[float, float] = (math.nan, math.nan)   #: p [m]
    contact_normal: tuple[float, float] = (math.nan, math.nan)  #: n, inward to the object
    v_bn: float = math.nan      #: normal batting velocity v_bn^- [m/s]
    object_velocity_after: tuple[float, float] = (math.nan, math.nan)  #: V_o^+ [m/s]
    object_angular_velocity_after: float = math.nan                    #: omega_o^+ [rad/s]
    flight_time: float = math.nan   #: hit to closest approach to the target [s]
    target_error: float = math.nan  #: re-simulated miss distance of the centre [m]
    #: the re-simulated impact's mode sequence (bat_opt.model.friction.MODES), "frictionless" at mu = 0
    impact_mode: str = ""
    eta: tuple[float, float] = (math.nan, math.nan)  #: [eta_a, eta_b] holding theta1_dot
    solve_time_s: float = math.nan   #: wall time of the solve [s]
    eliminated: dict = field(default_factory=dict)   #: condition -> candidates it removed
    feasible_states: int = 0        #: states with a feasible theta1_dot at t_hit
    hit_times_scanned: int = 0      #: hit times tried by the scan
    solver_status: str = ""         #: the numerical solver's own status (NLPs)
    solver: str = ""                #: the numerical solver whose point this is: "sqpmethod" | "Ipopt" (NLPs)
    iterations: int = 0             #: solver iterations of the chosen start (NLPs)
    starts: int = 0                 #: multi-start: solves run (NLPs)
    #: NLPs: "refined" (the solver's point won) or "start kept" (a verified start was lower in energy
    #: than every verified solver point, or the solver failed): an NLP never returns less than its
    #: best start
    refinement: str = ""
    violations: dict = field(default_factory=dict)   #: check -> amount by which it failed
    #: how the hit state was chosen among the feasible ones: "min-energy" | "robust" (docs/model.md, sec. 13)
    selection: str = "min-energy"
    #: predicted spread at the target: sqrt(J Sigma J^T), the RMS closest-approach distance to first
    #: order under the problem's Uncertainty [m] (bat_opt.model.spread)
    spread: float = math.nan
    #: the solver's primal and dual solution, for warm-starting a neighbouring solve (NLPs)
    solver_state: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, problem, planner: str, status: Status = Status.OK, **fields) -> "Plan":
        """A plan of ``planner`` for ``problem`` (a bat_opt.problem.Problem): the problem's impact
        and energy models, friction and selection filled in, the rest from ``fields``. The one way
        the planners build a plan, so that no field of the problem is forgotten on one path."""
        return cls(status, planner, problem.model.impact, problem.model.energy, problem.task.friction,
                   **{"selection": problem.planner.selection, **fields})

    @classmethod
    def failed(cls, problem, planner: str, status: Status, reason: str, **fields) -> "Plan":
        """A plan without a hit: ``status`` (not OK) and why (``reason``), as :meth:`of`."""
        if status.ok:
            raise ValueError("Plan.failed needs a failure status, not OK")
        return cls.of(problem, planner, status, reason=reason, **fields)

    @property
    def ok(self) -> bool:
        """Whether the plan has a feasible hit (status OK)."""
        return self.status.ok

    def to_dict(self) -> dict:
        """The JSON form (docs/cli.md, ``solve --json``)."""
        f = json_value
        vec = lambda v: [f(float(x)) for x in v]
        d = {
            "status": "ok" if self.ok else "infeasible",
            "planner": self.planner,
            "model": {"impact": self.impact_model, "energy": self.energy_model, "friction": f(self.friction)},
            "t_hit": f(self.t_hit),
            "theta": vec(self.theta),
            "theta_dot": vec(self.theta_dot),
            "tau": f(self.tau), "tau1": f(self.tau1), "tau2": f(self.tau2),
            "energy": f(self.energy),
            "contact": {"point": vec(self.contact_point), "normal": vec(self.contact_normal)},
            "v_bn": f(self.v_bn),
            "object_after": {"velocity": vec(self.object_velocity_after),
                             "angular_velocity": f(self.object_angular_velocity_after)},
            "flight_time": f(self.flight_time),
            "target_error": f(self.target_error),
            "selection": self.selection,
            "spread": f(self.spread),
            "impact_mode": self.impact_mode or None,
            "eta": vec(self.eta),
            "feasible_states": self.feasible_states,
            "hit_times_scanned": self.hit_times_scanned,
            "solve_time_s": f(self.solve_time_s),
            "eliminated": dict(self.eliminated),
        }
        if self.solver_status:
            d["solver_status"] = self.solver_status
            d["solver"] = self.solver
            d["iterations"] = self.iterations
            d["starts"] = self.starts
            d["refinement"] = self.refinement
        if not self.ok:
            d["reason"] = self.reason
            d["status_detail"] = self.status.value
        if self.violations:
            d["violations"] = {k: f(float(v)) for k, v in self.violations.items()}
        return d
