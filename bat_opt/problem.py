"""Batting problems as values, read from TOML files (SI units throughout).

Frame: J1 at the origin, x towards the target, y up. A problem is a frozen :class:`Problem`;
:func:`load_problem` validates a file completely before anything is planned, and every error
names the key, the value and what is allowed (``object.mass = -1.0: must be > 0 kg``).
"""

from __future__ import annotations

import json
import math
import tomllib

from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

from bat_opt.errors import BatOptError
from bat_opt.model.arm import ENERGY_MODELS, Arm
from bat_opt.model.constants import GRAVITY
from bat_opt.model.flight import Flight, FreeFlight, reach_window
from bat_opt.model.impact_models import IMPACT_MODELS, contact_law, impact_model
#: how a planner chooses among the feasible hit states (docs/model.md, sec. 13): the registry
from bat_opt.model.selection import SELECTIONS
from bat_opt.model.shapes import SHAPES, Shape, ShapeError
from bat_opt.model.swing import swing_budget


class ProblemError(BatOptError, ValueError):
    """Invalid problem input; the message names the key, the value and what is allowed."""


POLICIES = ("earliest", "min-energy")
SWING_MODELS = ("paper", "jerk-limited")
BRANCHES = ("auto", "standard", "mirrored")


@dataclass(frozen=True)
class ObjectSpec:
    """The flying object: its outline and its inertia."""

    shape: Shape      #: the outline (a registered :class:`bat_opt.model.shapes.Shape`)
    mass: float       #: m_o [kg]
    inertia: float    #: sigma_o about the centre of mass [kg m^2]


@dataclass(frozen=True)
class Task:
    """What the hit must achieve, and when planning starts."""
    target: tuple[float, float]                    #: d [m]
    restitution: float = 0.8                       #: energetic coefficient e, Sec. II-B
    friction: float = 0.0                          #: Coulomb coefficient mu at the bat (0: frictionless, the paper)
    initial_pose: tuple[float, float] = (0.0, 3.0)  #: arm at rest here at t = 0 [rad]
    planning_latency: float = 0.005                #: tau_p [s], (30)
    hit_time: float | None = None                  #: plan for this hit time [s]; None: scan


@dataclass(frozen=True)
class Model:
    """Which model of the paper each part uses (docs/model.md, secs. 4-6)."""
    impact: str = "rigid"    #: "rigid" (exact J M^-1 J^T) | "paper" (the printed W)
    energy: str = "rigid"    #: "rigid" (1/2 qdot^T M qdot + U) | "paper" (the printed T_i)
    gravity: float = GRAVITY  #: [m/s^2]
    #: "paper": (29) as printed (the acceleration steps, unbounded jerk); "jerk-limited": (29)
    #: with the jerk ramps, tau_k >= |theta_k_dot| / delta_k + delta_k / j_k, so that a
    #: jerk-limited (Ruckig) swing always fits the plan's time budget
    swing: str = "paper"


@dataclass(frozen=True)
class PlannerSettings:
    """How the discretised planner samples and scans (Algorithm 1)."""
    #: contact samples on the n_x > 0 half of a smooth boundary. benchmarks/sampling_tradeoff.py
    #: measures energy ~ 49 J / N above the dense optimum and ~0.94 ms per hit time at 400, 1.1 ms
    #: at 800: 400 is the largest count inside the 1 ms per hit time budget (docs/measurements, "Speed")
    samples: int = 400
    vertex_normals: int = 11      #: polygon: normals per vertex (the paper's 11, Sec. V)
    time_step: float = 0.005      #: hit-time increment of the scan (Algorithm 1, line 18) [s]
    policy: str = "earliest"      #: "earliest" (Algorithm 1) | "min-energy" over the scan
    min_feasible: int = 1         #: "P reasonably large": feasible states needed at a hit time
    #: keep only hits after which the arm can brake to rest (jerk-limited, bat_opt.model.braking
    #: .braking_distance) without leaving Theta: the follow-through constraint
    brake: bool = False
    #: "min-energy": the paper's minimum-energy hit state; "robust": the least of
    #: E + w E[m^2], E[m^2] the expected squared miss at the target under :class:`Uncertainty`
    #: (docs/model.md, sec. 13)
    selection: str = "min-energy"


#: Default standard deviations of the object's state at the hit (x, y [m], vx, vy [m/s], angle
#: [rad], omega [rad/s]): the thresholds below which the closed loop's camera filter counts as
#: converged and plans (bat_opt.sim.estimation's position_std 2 mm, velocity_std 0.02 m/s,
#: angle_std 0.02 rad, omega_std 0.3 rad/s), i.e. the most uncertain state the loop plans on.
OBJECT_STD = (2e-3, 2e-3, 0.02, 0.02, 0.02, 0.3)
#: Default standard deviations of the arm's tracking error at the hit (theta1, theta2 [rad],
#: theta1_dot, theta2_dot [rad/s]): the MuJoCo arm's realistic truth in docs/truth.md (largest
#: joint-angle error 7.3 mrad median, 10.3 max; joint-rate error 35 mrad/s median, 114 max over
#: 21 plans): 7 mrad and 60 mrad/s per joint, uncorrelated.
ARM_STD = (7e-3, 7e-3, 0.06, 0.06)
#: Default weight w of the expected squared miss in the robust cost E + w E[m^2] [J/m^2]: one
#: joule of swing energy buys a cm^2 of expected squared miss (docs/model.md, sec. 13)
ROBUST_WEIGHT = 1e4


def _diag(std) -> tuple:
    return tuple(tuple(float(s) ** 2 if i == j else 0.0 for j in range(len(std))) for i, s in enumerate(std))


def _matrix(name: str, value, n: int) -> tuple:
    """``value`` as an n x n symmetric positive semi-definite matrix (nested tuples), else a
    ProblemError naming ``name``."""
    import numpy as np

    try:
        M = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ProblemError(f"{name}: must be a {n}x{n} matrix of numbers") from None
    if M.shape != (n, n):
        raise ProblemError(f"{name}: has shape {M.shape}, must be {n}x{n}")
    if not np.all(np.isfinite(M)):
        raise ProblemError(f"{name}: must be finite")
    if not np.allclose(M, M.T, rtol=1e-9, atol=1e-15):
        raise ProblemError(f"{name}: must be symmetric")
    M = 0.5 * (M + M.T)
    lo = float(np.linalg.eigvalsh(M).min()) if n else 0.0
    if lo < -1e-12 * max(1.0, float(np.abs(M).max())):
        raise ProblemError(f"{name}: must be positive semi-definite (smallest eigenvalue {lo:.3g})")
    return tuple(tuple(float(v) for v in row) for row in M)


@dataclass(frozen=True)
class Uncertainty:
    """What the robust selection is robust to (docs/model.md, sec. 13): the covariance of the
    object's state (x, y, vx, vy, angle, omega) [SI, squared] and of the arm's tracking error
    (theta1, theta2, theta1_dot, theta2_dot) at the hit, and the weight of the expected squared
    miss in the robust cost. Nested tuples, validated on construction.

    ``object_time``: None if ``object_cov`` is the covariance at the hit, whatever the hit time;
    a time t_c [s] (problem time: planning starts at 0) if it is the covariance at t_c, then
    carried to each hit time by the drag-free flight's transition, Phi Sigma Phi^T
    (bat_opt.model.spread.flight_transition): a filter's covariance "now" is ``object_time = 0``.
    """

    object_cov: tuple = _diag(OBJECT_STD)   #: 6 x 6 [m^2, m^2/s, m^2/s^2, rad^2, rad^2/s^2]
    arm_cov: tuple = _diag(ARM_STD)         #: 4 x 4 [rad^2, rad^2/s, rad^2/s^2]
    object_time: float | None = None        #: when object_cov holds [s]; None: at the hit
    weight: float = ROBUST_WEIGHT           #: w [J/m^2]

    def __post_init__(self):
        object.__setattr__(self, "object_cov", _matrix("uncertainty.object_cov", self.object_cov, 6))
        object.__setattr__(self, "arm_cov", _matrix("uncertainty.arm_cov", self.arm_cov, 4))
        if self.object_time is not None:
            if isinstance(self.object_time, bool) or not isinstance(self.object_time, (int, float)) \
                    or not math.isfinite(self.object_time):
                raise ProblemError(f"uncertainty.object_time = {self.object_time!r}: must be a finite time [s] or None")
            object.__setattr__(self, "object_time", float(self.object_time))
        if isinstance(self.weight, bool) or not isinstance(self.weight, (int, float)) \
                or not (math.isfinite(self.weight) and self.weight >= 0):
            raise ProblemError(f"uncertainty.weight = {self.weight!r}: must be a finite number >= 0 J/m^2")
        object.__setattr__(self, "weight", float(self.weight))

    def object_cov_at(self, t_hit):
        """The object's covariance at hit times ``t_hit`` [s], shape (..., 6, 6): ``object_cov``
        itself, or carried from ``object_time`` by the drag-free flight's transition."""
        import numpy as np

        from bat_opt.model.spread import flight_transition

        S = np.array(self.object_cov)
        t = np.asarray(t_hit, dtype=float)
        if self.object_time is None:
            return np.broadcast_to(S, t.shape + (6, 6))
        Phi = flight_transition(t - self.object_time)
        return Phi @ S @ np.swapaxes(Phi, -1, -2)


@dataclass(frozen=True)
class Wam:
    """How the planar joints map to the 4-DOF WAM (the mapping: bat_opt.trajectory.wam).

    WAM joint 2 = joint2_sign * theta1 + joint2_offset, WAM joint 4 = joint4_sign * theta2 +
    joint4_offset; joints 1 and 3 are held. The defaults reproduce Table I: Theta_1 =
    [-0.429, 3.571] is joint 2's +-2.0 rad shifted by pi/2, Theta_2 = [-0.9, 3.1] is joint 4's
    range. The mirrored Theta_2 branch is joint 3 turned by pi with joint 4's sign flipped
    (``mirrored_joint3``); pi is outside joint 3's +-2.8 rad, which the export check reports.
    """

    rate: float = 500.0                 #: control rate [Hz] (libbarrett's 2 ms loop)
    joint1: float = 0.0                 #: held [rad]
    joint3: float = 0.0                 #: held, standard branch [rad]
    mirrored_joint3: float = math.pi    #: held, mirrored branch [rad]
    joint2_offset: float = -math.pi / 2
    joint2_sign: float = 1.0
    joint4_offset: float = 0.0
    joint4_sign: float = 1.0
    #: mechanical ranges of WAM joints 1..4 [rad]
    ranges: tuple = ((-2.6, 2.6), (-2.0, 2.0), (-2.8, 2.8), (-0.9, 3.1))


#: the arm truths of the realistic simulation ([sim] arm): "ideal" is the commanded hit state plus
#: the actuation noise of Sec. V (bat_opt.sim.world.ActuationNoise); an arm simulated in a physics
#: engine registers its name here and in bat_opt.sim.truth.ARM_TRUTHS
SIM_ARMS = ("ideal", "mujoco")


@dataclass(frozen=True)
class Sim:
    """The error sources of ``bat-opt simulate --truth realistic`` (docs/truth.md): the truth the
    planner and the filter do not know. Each field is its source's size; 0 switches it off. The
    defaults are the realistic truth; ``--truth ideal`` (today's truth) ignores the table.
    """

    #: the arm's truth: "mujoco" (the WAM's joint controller in MuJoCo tracking the command stream,
    #: docs/truth.md) or "ideal" (the commanded hit state plus Sec. V's actuation noise)
    arm: str = "mujoco"
    #: per-throw drag coefficient C_d (1 + u), u uniform in [-drag_spread, drag_spread] [-]
    drag_spread: float = 0.2
    #: Magnus lift of a ball, C_L = magnus * S with the spin parameter S = r |omega| / |v| [-]
    magnus: float = 1.0
    #: camera latency the loop does not know: a frame shows the object this many frames earlier [frames]
    camera_latency: float = 1.0
    #: per-run calibration offset of the camera, one sigma per axis [m]
    calibration_offset: float = 0.002
    #: per-run calibration rotation of the camera about J1, one sigma [rad]
    calibration_rotation: float = 0.002
    #: frame-time jitter, one sigma: a frame is exposed this far off its time stamp [s]
    frame_jitter: float = 0.0002
    #: probability that a camera frame is dropped [-]
    drop: float = 0.02
    #: Coulomb coefficient of the truth's impact at the bat [-] (the planner assumes task.friction)
    mu: float = 0.0


@dataclass(frozen=True)
class Problem:
    """A batting problem: the object and its incoming flight, the task, the arm and the models.

    ``flight`` is the object's flight from t = 0, when planning starts: the drag-free flight of
    the problem file's ``[throw]`` table, or any :class:`bat_opt.model.flight.Flight` (the
    closed loop plans on its filter's prediction with drag, :meth:`with_flight`).
    """

    object: ObjectSpec
    flight: Flight
    task: Task
    arm: Arm = field(default_factory=Arm)
    model: Model = field(default_factory=Model)
    planner: PlannerSettings = field(default_factory=PlannerSettings)
    name: str = ""
    wam: Wam = field(default_factory=Wam)
    #: the "table.key" names the problem file set explicitly (the rest are defaults), so that a
    #: command that picks a setting for the user knows not to override one the user chose
    given: frozenset = field(default=frozenset(), compare=False, repr=False)
    #: the realistic simulation's error sources ([sim]; bat-opt simulate --truth realistic)
    sim: Sim = field(default_factory=Sim)
    #: what the robust selection is robust to (not read from the problem file: the closed loop
    #: sets it every frame with :meth:`with_uncertainty`; the defaults are documented on
    #: :class:`Uncertainty`)
    uncertainty: Uncertainty = field(default_factory=Uncertainty)

    def with_uncertainty(self, object_cov=None, arm_cov=None, object_time=None, weight=None) -> "Problem":
        """The same problem with the covariances the robust selection uses: ``object_cov`` (6 x 6)
        of the object's state (x, y, vx, vy, angle, omega), at the hit if ``object_time`` is None,
        else at that time [s] (e.g. the filter's covariance at the frame: 0); ``arm_cov`` (4 x 4)
        of the arm's (theta, theta_dot) at the hit; ``weight`` w [J/m^2]. None keeps the current
        value (object_time excepted: None means "at the hit")."""
        u = self.uncertainty
        return replace(self, uncertainty=Uncertainty(
            u.object_cov if object_cov is None else object_cov, u.arm_cov if arm_cov is None else arm_cov,
            object_time, u.weight if weight is None else weight))

    def with_flight(self, flight: Flight) -> "Problem":
        """The same problem with another incoming flight."""
        return replace(self, flight=flight)

    def swing_budget(self, t_hit):
        """tau_max - tau_p: the longest swing (30) allows for a hit at ``t_hit`` [s]."""
        return swing_budget(t_hit, self.task.planning_latency)

    @property
    def reach_radius(self) -> float:
        """Largest distance from J1 at which the object's centre can touch the bat [m]."""
        return self.arm.reach + self.object.shape.bounding_radius

    def reach_window(self):
        """(t_in, t_out): when the flight is within :attr:`reach_radius` of J1, or None."""
        return reach_window(self.flight, self.reach_radius)

    @property
    def contact_samples(self) -> int:
        """The planner setting that sets the object's contact samples (``samples`` or
        ``vertex_normals``, as its shape's ``sampling`` says)."""
        return getattr(self.planner, self.object.shape.sampling)

    @property
    def branch(self) -> str:
        """The Theta_2 branch the swing runs in (fixed by WAM joint 3)."""
        return self.arm.branch_for(self.task.initial_pose[1])

    @property
    def theta2_limits(self) -> tuple[float, float]:
        """Theta_2 of the swing's branch [rad]."""
        return self.arm.theta2_limits(self.branch)

    @property
    def swing_eps(self) -> tuple[float, float]:
        """delta_k / j_k added to (29) by the jerk-limited swing model, else zeros."""
        if self.model.swing == "jerk-limited":
            return tuple(d / j for d, j in zip(self.arm.phi, self.arm.jerk))
        return (0.0, 0.0)

    def with_settings(self, **changes) -> "Problem":
        """A copy with planner settings changed (validated like the file's)."""
        data = {f.name: getattr(self.planner, f.name) for f in fields(PlannerSettings)}
        data.update(changes)
        return replace(self, planner=_build(PlannerSettings, data, "planner", _PLANNER))

    def with_model(self, **changes) -> "Problem":
        """A copy with model choices changed (validated like the file's)."""
        data = {f.name: getattr(self.model, f.name) for f in fields(Model)}
        data.update(changes)
        return replace(self, model=_build(Model, data, "model", _MODEL))

    def with_task(self, **changes) -> "Problem":
        """A copy with task fields changed (validated like the file's)."""
        data = {f.name: getattr(self.task, f.name) for f in fields(Task)}
        data.update(changes)
        return replace(self, task=_check_task(_build(Task, data, "task", _TASK)))


# --- schema ----------------------------------------------------------------------------------
# key -> (kind, check, required). kinds: "float", "int", "str", "vec2", "range", "vertices".

#: Magnitudes beyond which a number does not describe a batting problem [SI]. Every number of a
#: problem is held to one of them, so that no value the model computes overflows a float; the
#: problem-file reference (docs/problem-files.md) lists them.
MAX_DISTANCE = 100.0        #: throw position, target [m]
MAX_SPEED = 50.0            #: throw speed [m/s] (the fastest thrown balls reach about 45 m/s)
MAX_SPIN = 1000.0           #: throw angular velocity [rad/s]
MAX_ANGLE = 1000.0          #: throw angle [rad]
MAX_SIZE = 10.0             #: object dimensions, arm lengths [m]
MAX_MASS = 1000.0           #: masses [kg]
MAX_INERTIA = 1000.0        #: inertias [kg m^2]
MAX_TIME = 60.0             #: hit time [s]
MAX_LATENCY = 10.0          #: planning latency tau_p [s]
MAX_GRAVITY = 100.0         #: [m/s^2]
MAX_JOINT_ANGLE = 100.0     #: joint ranges, initial pose, WAM offsets [rad]
MAX_JOINT_RATE = 1000.0     #: Omega [rad/s]
MAX_JOINT_ACCELERATION = 1e5   #: Phi [rad/s^2]
MAX_JERK = 1e8              #: [rad/s^3]
MAX_TORQUE = 1e5            #: [N m]
MAX_FRICTION = 10.0         #: Coulomb coefficient at the bat [-] (rubber on rubber is about 1-2)
MAX_DRAG_SPREAD = 0.9       #: [sim] drag_spread: C_d stays positive [-]
MAX_LIFT_SLOPE = 10.0       #: [sim] magnus: ten times the documented lift [-]
MAX_CAMERA_LATENCY = 10.0   #: [sim] camera_latency [frames]
MAX_CALIBRATION_OFFSET = 0.1   #: [sim] calibration_offset [m]
MAX_CALIBRATION_ROTATION = 0.1  #: [sim] calibration_rotation [rad]
MAX_FRAME_JITTER = 0.005    #: [sim] frame_jitter [s] (less than a frame at 150 fps)


def _g(v) -> str:
    return f"{v:g}"


def _pos(unit, hi=None):
    if hi is None:
        return (lambda v: v > 0, f"must be > 0 {unit}".strip())
    return (lambda v: 0 < v <= hi,
            lambda v: f"must be > 0 {unit}".strip() if not v > 0 else f"must be at most {_g(hi)} {unit}".strip())


def _nonneg(unit, hi=None):
    if hi is None:
        return (lambda v: v >= 0, f"must be >= 0 {unit}".strip())
    return (lambda v: 0 <= v <= hi,
            lambda v: f"must be >= 0 {unit}".strip() if not v >= 0 else f"must be at most {_g(hi)} {unit}".strip())


def _abs_upto(hi, unit):
    return (lambda v: abs(v) <= hi, f"must be in [-{_g(hi)}, {_g(hi)}] {unit}".strip())


def _each_upto(hi, unit):
    """Both components of a pair (a vector, a range) at most hi in magnitude."""
    return (lambda v: max(abs(v[0]), abs(v[1])) <= hi, f"must have both components in [-{_g(hi)}, {_g(hi)}] {unit}")


def _both_pos(what, hi, unit):
    return (lambda v: 0 < v[0] <= hi and 0 < v[1] <= hi, f"both {what} must be in (0, {_g(hi)}] {unit}")


def _choice(options):
    """A check that a value is one of ``options`` (a registry: the choices, and the message naming
    them, are read when the check runs, so a strategy registered after import is accepted)."""
    return (lambda v: v in options, lambda v: "must be one of " + ", ".join(f'"{o}"' for o in options))


_ANY = (lambda v: True, "")

_OBJECT = {
    "shape": ("str", _choice(tuple(SHAPES)), True),
    "mass": ("float", _pos("kg", MAX_MASS), True),
    "inertia": ("float", _pos("kg m^2", MAX_INERTIA), True),
}


def _size_ok(v) -> bool:
    flat = [v] if isinstance(v, float) else [x for p in v for x in (p if isinstance(p, tuple) else (p,))]
    return all(abs(x) <= MAX_SIZE for x in flat)


# every registered shape's parameters (a key shared by two shapes has one kind), at most
# MAX_SIZE in magnitude; the shape checks the rest
_SIZE = (_size_ok, f"must be at most {_g(MAX_SIZE)} m in magnitude (a larger object is not batted)")
_OBJECT.update({key: (kind, _SIZE, False) for cls in SHAPES.values() for key, kind in cls.keys.items()})
_THROW = {
    "position": ("vec2", _each_upto(MAX_DISTANCE, "m (a throw from farther away is not a batting problem)"), True),
    "velocity": ("vec2", (lambda v: math.hypot(*v) <= MAX_SPEED,
                          f"must be a speed <= {_g(MAX_SPEED)} m/s (faster is not a batting problem)"), True),
    "angle": ("float", _abs_upto(MAX_ANGLE, "rad"), False),
    "angular_velocity": ("float", _abs_upto(MAX_SPIN, "rad/s"), False),
}
_TASK = {
    "target": ("vec2", _each_upto(MAX_DISTANCE, "m"), True),
    "restitution": ("float", (lambda v: 0 <= v <= 1, "must be in [0, 1]"), False),
    "friction": ("float", (lambda v: 0 <= v <= MAX_FRICTION, f"must be in [0, {_g(MAX_FRICTION)}]"), False),
    "initial_pose": ("vec2", _each_upto(MAX_JOINT_ANGLE, "rad"), False),
    "planning_latency": ("float", _nonneg("s", MAX_LATENCY), False),
    "hit_time": ("float", _pos("s", MAX_TIME), False),
}
_MODEL = {
    "impact": ("str", _choice(IMPACT_MODELS), False),
    "energy": ("str", _choice(ENERGY_MODELS), False),
    "gravity": ("float", _pos("m/s^2", MAX_GRAVITY), False),
    "swing": ("str", _choice(SWING_MODELS), False),
}
_PLANNER = {
    "samples": ("int", (lambda v: 2 <= v <= 100_000, "must be an integer in [2, 100000]"), False),
    "vertex_normals": ("int", (lambda v: 1 <= v <= 1000, "must be an integer in [1, 1000]"), False),
    "time_step": ("float", (lambda v: 1e-4 <= v <= 1.0, "must be in [1e-4, 1] s"), False),
    "policy": ("str", _choice(POLICIES), False),
    "min_feasible": ("int", (lambda v: v >= 1, "must be an integer >= 1"), False),
    "brake": ("bool", _ANY, False),
    "selection": ("str", _choice(SELECTIONS), False),
}
_ARM = {name: ("float", _pos("m", MAX_SIZE), False) for name in ("l1", "l2", "lb", "d1", "d2", "db")}
_ARM.update({name: ("float", _pos("kg", MAX_MASS), False) for name in ("m1", "m2", "mb")})
_ARM.update({name: ("float", _pos("kg m^2", MAX_INERTIA), False) for name in ("sigma1", "sigma2", "sigmab")})
_ARM.update({
    "theta1_range": ("range", _each_upto(MAX_JOINT_ANGLE, "rad"), False),
    "theta2_range": ("range", _each_upto(MAX_JOINT_ANGLE, "rad"), False),
    "theta2_branch": ("str", _choice(BRANCHES), False),
    "omega": ("vec2", _both_pos("limits", MAX_JOINT_RATE, "rad/s"), False),
    "phi": ("vec2", _both_pos("limits", MAX_JOINT_ACCELERATION, "rad/s^2"), False),
    "jerk": ("vec2", _both_pos("limits", MAX_JERK, "rad/s^3"), False),
    "torque": ("vec2", _both_pos("limits", MAX_TORQUE, "N m"), False),
})
def _sign(v):
    return v in (-1.0, 1.0)


_WAM = {
    "rate": ("float", (lambda v: 10 <= v <= 10_000, "must be in [10, 10000] Hz"), False),
    "joint1": ("float", _abs_upto(MAX_JOINT_ANGLE, "rad"), False),
    "joint3": ("float", _abs_upto(MAX_JOINT_ANGLE, "rad"), False),
    "mirrored_joint3": ("float", _abs_upto(MAX_JOINT_ANGLE, "rad"), False),
    "joint2_offset": ("float", _abs_upto(MAX_JOINT_ANGLE, "rad"), False),
    "joint2_sign": ("float", (_sign, "must be 1 or -1"), False),
    "joint4_offset": ("float", _abs_upto(MAX_JOINT_ANGLE, "rad"), False),
    "joint4_sign": ("float", (_sign, "must be 1 or -1"), False),
}
_SIM = {
    "arm": ("str", _choice(SIM_ARMS), False),
    "drag_spread": ("float", _nonneg("", MAX_DRAG_SPREAD), False),
    "magnus": ("float", _nonneg("", MAX_LIFT_SLOPE), False),
    "camera_latency": ("float", _nonneg("frames", MAX_CAMERA_LATENCY), False),
    "calibration_offset": ("float", _nonneg("m", MAX_CALIBRATION_OFFSET), False),
    "calibration_rotation": ("float", _nonneg("rad", MAX_CALIBRATION_ROTATION), False),
    "frame_jitter": ("float", _nonneg("s", MAX_FRAME_JITTER), False),
    "drop": ("float", (lambda v: 0 <= v < 1, "must be in [0, 1)"), False),
    "mu": ("float", _nonneg("", MAX_FRICTION), False),
}
_TABLES = {"object": _OBJECT, "throw": _THROW, "task": _TASK, "arm": _ARM, "model": _MODEL, "planner": _PLANNER,
           "wam": _WAM, "sim": _SIM}
_REQUIRED_TABLES = ("object", "throw", "task")


_BARE_KEY = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")


def toml_value(v) -> str:
    """``v`` written as TOML writes it (``true``, ``"rigid"``, ``[1.5, 0.1]``, ``nan``,
    ``{a = 1}``): errors echo a problem file's value in the language the user wrote it in, not as
    Python prints it (``True``, ``'rigid'``)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        # a TOML basic string: JSON's escapes (\" \\ \n \t \uXXXX) are TOML's
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        key = lambda k: k if k and set(k) <= _BARE_KEY else toml_value(str(k))
        return "{" + ", ".join(f"{key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    if hasattr(v, "isoformat"):   # TOML's dates and times (tomllib: datetime, date, time)
        return v.isoformat()
    return str(v)


def _number(key, v, integer=False):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or (integer and not isinstance(v, int)):
        want = "an integer" if integer else "a number"
        raise ProblemError(f"{key} = {toml_value(v)}: must be {want}")
    if not math.isfinite(v):
        raise ProblemError(f"{key} = {toml_value(v)}: must be finite")
    return int(v) if integer else float(v)


def _coerce(key, kind, v):
    if kind == "float":
        return _number(key, v)
    if kind == "int":
        return _number(key, v, integer=True)
    if kind == "bool":
        if not isinstance(v, bool):
            raise ProblemError(f"{key} = {toml_value(v)}: must be true or false")
        return v
    if kind == "str":
        if not isinstance(v, str):
            raise ProblemError(f"{key} = {toml_value(v)}: must be a string")
        return v
    if kind in ("vec2", "range"):
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise ProblemError(f"{key} = {toml_value(v)}: must be a list of 2 numbers")
        out = tuple(_number(f"{key}[{i}]", x) for i, x in enumerate(v))
        if kind == "range" and not out[0] < out[1]:
            raise ProblemError(f"{key} = {toml_value(v)}: must be [low, high] with low < high")
        return out
    if kind == "vertices":
        if not isinstance(v, (list, tuple)) or len(v) < 3:
            raise ProblemError(f"{key} = {toml_value(v)}: must be a list of at least 3 [x, y] pairs")
        return tuple(_coerce(f"{key}[{i}]", "vec2", p) for i, p in enumerate(v))
    raise AssertionError(kind)


def _values(data, table: str, schema: dict) -> dict:
    """The validated values of one table: unknown keys, missing required keys, kinds and checks
    are errors that name the key, the value and what is allowed."""
    if not isinstance(data, dict):
        raise ProblemError(f"{table} = {toml_value(data)}: must be a table")
    unknown = sorted(set(data) - set(schema))
    if unknown:
        raise ProblemError(f"{table}.{unknown[0]}: unknown key; allowed keys are {', '.join(schema)}")
    out = {}
    for key, (kind, (check, msg), required) in schema.items():
        if key not in data or data[key] is None:
            if required:
                raise ProblemError(f"{table}.{key}: missing; it has no default")
            continue
        v = _coerce(f"{table}.{key}", kind, data[key])
        if not check(v):
            raise ProblemError(f"{table}.{key} = {toml_value(data[key])}: {msg(v) if callable(msg) else msg}")
        out[key] = v
    return out


def _build(cls, data: dict, table: str, schema: dict):
    return cls(**_values(data, table, schema))


def _check_task(task: Task) -> Task:
    if task.hit_time is not None and task.hit_time <= task.planning_latency:
        raise ProblemError(f"task.hit_time = {task.hit_time}: must be > task.planning_latency = "
                           f"{task.planning_latency} s (no time left to swing, (30))")
    return task


def _object(data) -> ObjectSpec:
    """[object]: the shape named by ``shape``, built from its own keys (the registry's)."""
    values = _values(data, "object", _OBJECT)
    cls = SHAPES[values["shape"]]
    takes = ", ".join(f"object.{k}" for k in cls.keys)
    for key in cls.keys:
        if key not in values:
            raise ProblemError(f"object.{key}: missing; required for shape = \"{cls.kind}\"")
    for key in values:
        if key not in _OBJECT_COMMON and key not in cls.keys:
            raise ProblemError(f"object.{key}: not used by shape = \"{cls.kind}\" (it takes {takes})")
    try:
        shape = cls.from_keys(**{k: values[k] for k in cls.keys})
    except ShapeError as e:
        raise ProblemError(f"object.{e.key} = {toml_value(data[e.key])}: {e.why}") from None
    for key, kind in cls.keys.items():
        if kind == "vertices":
            _check_centre_inside(key, data[key], values[key])
    return ObjectSpec(shape, values["mass"], values["inertia"])


def _check_centre_inside(key, given, vertices) -> None:
    """The vertices are measured from the object's centre of mass, which must lie strictly inside
    the polygon: sigma_o is its inertia about that point, the impact's lever arms r_o run from it
    to the contact, and the bounding radius (the reach test) is measured from it. (Convex and
    counter-clockwise: the centre is inside iff it is on the left of every edge.)"""
    v = [tuple(p) for p in vertices]
    n = len(v)
    left = [(v[(i + 1) % n][0] - v[i][0]) * (0.0 - v[i][1]) - (v[(i + 1) % n][1] - v[i][1]) * (0.0 - v[i][0])
            for i in range(n)]
    if min(left) > 0:
        return
    # the area centroid: where a uniform plate's centre of mass is, the shift that fixes the usual
    # mistake (vertices measured from a corner)
    a = cx = cy = 0.0
    for i in range(n):
        (x0, y0), (x1, y1) = v[i], v[(i + 1) % n]
        c = x0 * y1 - x1 * y0
        a, cx, cy = a + c, cx + (x0 + x1) * c, cy + (y0 + y1) * c
    cx, cy = cx / (3 * a), cy / (3 * a)
    where = "on its boundary" if min(left) == 0 else "outside it"
    raise ProblemError(f"object.{key} = {toml_value(given)}: must be measured from the object's centre of mass, which "
                       f"must lie inside the polygon; the origin [0, 0] is {where} (a uniform plate's centre of "
                       f"mass is its centroid [{cx:.6g}, {cy:.6g}]: subtract it from every vertex)")


_OBJECT_COMMON = ("shape", "mass", "inertia")


def check_friction(problem: Problem) -> Problem:
    """Refuse the combinations the problem's contact law does not support: a frictional law needs
    an impact model with tangential terms (the printed W of the ``paper`` model has none), and the
    follow-through check (``brake``) takes a normal impulse only (bat_opt.model.impact_models)."""
    mu = problem.task.friction
    law, model = contact_law(mu), impact_model(problem.model.impact)
    if law.frictional and not model.frictional:
        frictional = ", ".join(f'"{m.name}"' for m in IMPACT_MODELS.values() if m.frictional)
        raise ProblemError(f"task.friction = {toml_value(mu)}: the \"{model.name}\" impact model is frictionless; "
                           f"use model.impact = {frictional} with friction, or friction = 0")
    if not law.brakes and problem.planner.brake:
        raise ProblemError(f"task.friction = {toml_value(mu)}: planner.brake (the follow-through check) is not "
                           f"available with friction yet; use friction = 0 or brake = false")
    return problem


def problem_from_dict(data: dict, name: str = "") -> Problem:
    """Validate a parsed problem (the TOML's tables) into a :class:`Problem`."""
    if not isinstance(data, dict):
        raise ProblemError("problem: must be a table of tables")
    unknown = sorted(set(data) - set(_TABLES))
    if unknown:
        raise ProblemError(f"{unknown[0]}: unknown table; allowed tables are {', '.join(_TABLES)}")
    for t in _REQUIRED_TABLES:
        if t not in data:
            raise ProblemError(f"[{t}]: missing table; it has no default")
    obj = _object(data["object"])
    throw = _build(FreeFlight, data["throw"], "throw", _THROW)
    task = _check_task(_build(Task, data["task"], "task", _TASK))
    arm = _build(Arm, data.get("arm", {}), "arm", _ARM)
    model = _build(Model, data.get("model", {}), "model", _MODEL)
    flight = replace(throw, g=model.gravity)
    planner = _build(PlannerSettings, data.get("planner", {}), "planner", _PLANNER)
    wam = _build(Wam, data.get("wam", {}), "wam", _WAM)
    sim = _build(Sim, data.get("sim", {}), "sim", _SIM)
    given = frozenset(f"{t}.{k}" for t, table in data.items() if isinstance(table, dict) for k in table)
    problem = Problem(obj, flight, task, arm, model, planner, name, wam, given, sim)
    t1, t2 = task.initial_pose
    lo, hi = arm.theta1_range
    if not lo <= t1 <= hi:
        raise ProblemError(f"task.initial_pose[0] = {t1}: must be inside arm.theta1_range [{lo}, {hi}] rad")
    if problem.branch is None:
        a, b = arm.theta2_limits("standard")
        raise ProblemError(f"task.initial_pose[1] = {t2}: must be inside arm.theta2_range [{a}, {b}] rad "
                           f"or its mirror [{-b}, {-a}] rad")
    check_friction(problem)
    d = math.hypot(*task.target)
    if d <= arm.reach:
        raise ProblemError(f"task.target = {toml_value(task.target)}: must be farther from J1 than the bat reaches "
                           f"({arm.reach:.3f} m; it is {d:.3f} m): the object would fly back through the arm's "
                           f"workspace, and the planner does not model collisions with the arm")
    a, b = problem.theta2_limits
    if not a <= t2 <= b:
        raise ProblemError(f"task.initial_pose[1] = {t2}: must be inside [{a}, {b}] rad "
                           f"(arm.theta2_branch = \"{arm.theta2_branch}\")")
    return problem


def problem_data(path=None) -> dict:
    """The tables of a problem file (TOML), or of the built-in default with ``path`` None, as
    parsed dicts (not yet validated: :func:`problem_from_dict` does that)."""
    if path is None:
        text = resources.files("bat_opt").joinpath("data", DEFAULT_PROBLEM).read_text(encoding="utf-8")
        return tomllib.loads(text)
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise ProblemError(f"{path}: cannot read ({e.strerror})") from None
    except UnicodeDecodeError:
        raise ProblemError(f"{path}: not a UTF-8 text file") from None
    # a byte-order mark (some Windows editors write one) is no part of the TOML: tomllib would
    # call it an invalid statement at line 1, column 1
    text = text.removeprefix("\ufeff")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ProblemError(f"{path}: malformed TOML: {e}") from None


def load_problem(path) -> Problem:
    """Read and validate a problem file (TOML); an error names the file (a command may read
    several: compare)."""
    data = problem_data(path)
    try:
        return problem_from_dict(data, name=Path(path).stem)
    except ProblemError as e:
        raise ProblemError(f"{path}: {e}") from None


DEFAULT_PROBLEM = "default.toml"
#: the built-in default problem's name
DEFAULT_NAME = "default (Figs. 5-6 ellipse)"


def default_problem() -> Problem:
    """The built-in default: the paper's ellipse throw of Figs. 5-6, target (1.5, 0.1)."""
    return problem_from_dict(problem_data(None), name=DEFAULT_NAME)
