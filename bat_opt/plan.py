"""The result of every planner: one :class:`Plan` type with a :class:`Status` saying why.

"No feasible hit" is a normal answer (a status and a reason), not an exception. The discretised
planner and every NLP formulation return this type; a plan is a value:
:func:`bat_opt.verify.verify_plan` returns a new plan with the re-simulated fields filled in, or
demoted if it fails a check.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field, replace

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
class Prediction:
    """What a plan's hit is predicted to do: the independent re-simulation's outcome
    (:func:`bat_opt.verify.verify_plan` fills it in) and the planner's spread of the miss."""

    object_velocity_after: tuple[float, float] = (math.nan, math.nan)  #: V_o^+ [m/s]
    object_angular_velocity_after: float = math.nan                    #: omega_o^+ [rad/s]
    flight_time: float = math.nan   #: hit to closest approach to the target [s]
    target_error: float = math.nan  #: re-simulated miss distance of the centre [m]
    #: the re-simulated impact's mode sequence (bat_opt.model.friction.MODES), "frictionless" at mu = 0
    impact_mode: str = ""
    #: predicted spread at the target: sqrt(J Sigma J^T), the RMS closest-approach distance to first
    #: order under the problem's Uncertainty [m] (bat_opt.model.spread)
    spread: float = math.nan
    violations: dict = field(default_factory=dict)   #: check -> amount by which it failed


@dataclass(frozen=True)
class ScanReport:
    """What the discretised search over hit times and candidate states counted."""

    eliminated: dict = field(default_factory=dict)   #: condition -> candidates it removed
    feasible_states: int = 0        #: states with a feasible theta1_dot at t_hit
    hit_times_scanned: int = 0      #: hit times tried by the scan


@dataclass(frozen=True)
class SolverReport:
    """What a numerical solver (the NLPs) reported for the plan's point."""

    solver_status: str = ""         #: the numerical solver's own status
    solver: str = ""                #: the numerical solver whose point this is: "sqpmethod" | "Ipopt"
    iterations: int = 0             #: solver iterations of the chosen start
    starts: int = 0                 #: multi-start: solves run
    #: "refined" (the solver's point won) or "start kept" (a verified start was lower in energy
    #: than every verified solver point, or the solver failed): an NLP never returns less than its
    #: best start
    refinement: str = ""


#: the parts of a plan besides its core: the attribute that holds each, and its type
PARTS = {"prediction": Prediction, "scan": ScanReport, "solver_report": SolverReport}
_PART_OF = {f: part for part, cls in PARTS.items() for f in cls.__dataclass_fields__}


def _part_field(part: str, name: str):
    """A read-only attribute of the plan that is ``name`` of its part ``part``."""
    return property(lambda self: getattr(getattr(self, part), name),
                    doc=f"``{part}.{name}`` (read-only; change it with :meth:`Plan.replaced`)")


@dataclass(frozen=True)
class Plan:
    """A planner's answer: the hit state x = (theta1, theta2, theta1_dot, theta2_dot) at t_hit
    with its swing timing, contact and energy, or a status and a reason (SI units); and its parts:
    the :class:`Prediction` (re-simulated outcome, spread), the :class:`ScanReport` (the
    discretised search's counters), the :class:`SolverReport` (the NLPs') and ``warm``, an opaque
    warm start for a neighbouring solve.

    Build one with :meth:`of` or :meth:`failed` and change one with :meth:`replaced`, which take
    every field by its name, the parts' included (``target_error=...``); a part's fields can also
    be read on the plan itself (``plan.target_error`` is ``plan.prediction.target_error``).
    """

    status: Status
    planner: str                #: the registered name of the planner that made it
    impact_model: str           #: a registered impact model (bat_opt.model.impact_models.IMPACT_MODELS)
    energy_model: str           #: a registered energy model (bat_opt.model.arm.ENERGY_MODELS)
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
    eta: tuple[float, float] = (math.nan, math.nan)  #: [eta_a, eta_b] holding theta1_dot
    #: how the hit state was chosen among the feasible ones (bat_opt.model.selection.SELECTIONS)
    selection: str = "min-energy"
    solve_time_s: float = math.nan   #: wall time of the solve [s]
    prediction: Prediction = field(default_factory=Prediction)   #: the re-simulated outcome and the spread
    scan: ScanReport = field(default_factory=ScanReport)         #: the discretised search's counters
    solver_report: SolverReport = field(default_factory=SolverReport)   #: the NLP solver's report
    #: the solver's primal and dual solution, for warm-starting a neighbouring solve (NLPs); opaque
    warm: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(cls, problem, planner: str, status: Status = Status.OK, **fields) -> "Plan":
        """A plan of ``planner`` for ``problem`` (a bat_opt.problem.Problem): the problem's impact
        and energy models, friction and selection filled in, the rest from ``fields`` (by name,
        the parts' fields included, as :meth:`replaced`). The one way the planners build a plan,
        so that no field of the problem is forgotten on one path."""
        base = cls(status, planner, problem.model.impact, problem.model.energy, problem.task.friction,
                   selection=problem.planner.selection)
        return base.replaced(**fields)

    @classmethod
    def failed(cls, problem, planner: str, status: Status, reason: str, **fields) -> "Plan":
        """A plan without a hit: ``status`` (not OK) and why (``reason``), as :meth:`of`."""
        if status.ok:
            raise ValueError("Plan.failed needs a failure status, not OK")
        return cls.of(problem, planner, status, reason=reason, **fields)

    def replaced(self, **fields) -> "Plan":
        """A copy with ``fields`` changed, each by its name: a core field, a part's field
        (``target_error``, ``hit_times_scanned``, ``starts``, ...) or ``solver_state`` (the warm
        start); an unknown name is a TypeError."""
        core, parts = {}, {}
        for name, value in fields.items():
            if name == "solver_state":
                core["warm"] = value
            elif name in _PART_OF:
                parts.setdefault(_PART_OF[name], {})[name] = value
            else:
                core[name] = value
        for part, values in parts.items():
            core[part] = replace(getattr(self, part), **values)
        return replace(self, **core)

    object_velocity_after = _part_field("prediction", "object_velocity_after")
    object_angular_velocity_after = _part_field("prediction", "object_angular_velocity_after")
    flight_time = _part_field("prediction", "flight_time")
    target_error = _part_field("prediction", "target_error")
    impact_mode = _part_field("prediction", "impact_mode")
    spread = _part_field("prediction", "spread")
    violations = _part_field("prediction", "violations")
    eliminated = _part_field("scan", "eliminated")
    feasible_states = _part_field("scan", "feasible_states")
    hit_times_scanned = _part_field("scan", "hit_times_scanned")
    solver_status = _part_field("solver_report", "solver_status")
    solver = _part_field("solver_report", "solver")
    iterations = _part_field("solver_report", "iterations")
    starts = _part_field("solver_report", "starts")
    refinement = _part_field("solver_report", "refinement")

    @property
    def solver_state(self) -> dict:
        """The warm start (``warm``), read-only."""
        return self.warm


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
